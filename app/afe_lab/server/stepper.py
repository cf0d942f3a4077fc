"""The stepping loop: one thread steps every session in turn, on a fixed tick.

Measured on this stack (DESIGN.md): a thread per session gave a p99 lateness of 466 ms
with 30 clients, one loop for all of them 4.8 ms.  Each tick the loop visits every
session once; a session steps as many 1 ms steps as its clock is owed (wall time ×
speed since it last started), so a late tick is caught up at the next one and a
session never runs ahead of real time.  Slider storms never reach the loop: a session
coalesces its pending changes and applies them once per tick.

``workers`` > 1 runs that many such loops, each over its own share of the sessions.
That only helps when the compiled step releases the GIL (see :mod:`._kernel`); with the
GIL held it would be the thread-per-session problem again, so the default is one loop.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from typing import Any

from .session import LabSession

log = logging.getLogger("afe_lab.server")


class _Worker:
    def __init__(self, stepper: Stepper, index: int) -> None:
        self.stepper = stepper
        self.index = index
        self.sessions: list[LabSession] = []
        self.busy = 0.0  # seconds spent stepping
        self.ticks = 0
        self.overruns = 0  # ticks that took longer than the period
        self.tick_started: float | None = None  # monotonic start of the tick in progress
        self.thread = threading.Thread(target=self.run, name=f"afe-lab-stepper-{index}",
                                       daemon=True)

    def _tick(self) -> None:
        # a method of its own: no loop variable outlives the tick and keeps a closed
        # session alive
        with self.stepper._lock:
            sessions = list(self.sessions)
        for s in sessions:
            if s.closed:
                continue
            try:
                s.advance()
            except Exception as exc:  # a bug must not stop every other session
                s.set_playing(False)
                s.post("error", "Internal error", f"the simulation stopped: {exc!r}")
                log.warning("session %s stopped by an internal error: %r", s.id, exc)

    def run(self) -> None:
        st = self.stepper
        if st.nice:
            # optionally below the publisher and viser's event loop.  Off by default:
            # measured on a shared machine, nice 5 let every other process starve the
            # simulations (and the plots, which show what the simulations produce)
            with contextlib.suppress(AttributeError, OSError):
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), st.nice)
        period = st.tick
        next_t = time.monotonic()
        while not st._stop.is_set():
            t0 = time.monotonic()
            self.tick_started = t0
            self._tick()
            self.tick_started = None
            t1 = time.monotonic()
            self.busy += t1 - t0
            self.ticks += 1
            next_t += period
            delay = next_t - time.monotonic()
            if delay < 0:
                self.overruns += 1
                next_t = time.monotonic()
                delay = 0.0
            st._stop.wait(delay)


class Stepper:
    """Steps all sessions in real time.

    Args:
        tick: Period of the loop [s] (20 ms: 20 steps per session per tick at 1×; a
            call of Simulation.step costs ~40 µs besides its steps, so fewer, longer
            calls are cheaper, and 20 ms is still below one 22 Hz frame).
        workers: Number of loops (threads); sessions are spread evenly over them.
        nice: Scheduling niceness of the loops' threads (Linux; 0: unchanged).
    """

    def __init__(self, tick: float = 0.02, workers: int = 1, nice: int = 0) -> None:
        self.tick = float(tick)
        self.nice = int(nice)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._workers = [_Worker(self, i) for i in range(max(1, int(workers)))]
        self._started = False

    @property
    def workers(self) -> int:
        return len(self._workers)

    def add(self, session: LabSession) -> None:
        with self._lock:
            worker = min(self._workers, key=lambda w: len(w.sessions))
            worker.sessions.append(session)

    def remove(self, session: LabSession) -> None:
        with self._lock:
            for w in self._workers:
                if session in w.sessions:
                    w.sessions.remove(session)

    @property
    def sessions(self) -> list[LabSession]:
        with self._lock:
            return [s for w in self._workers for s in w.sessions]

    def start(self) -> None:
        if self._started:
            return
        self._started = True
        for w in self._workers:
            w.thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        for w in self._workers:
            if w.thread.is_alive():
                w.thread.join(timeout)

    @property
    def running(self) -> bool:
        return any(w.thread.is_alive() for w in self._workers)

    def ticks_in_progress(self) -> list[tuple[threading.Thread, float, list[LabSession]]]:
        """(thread, start [monotonic s], its sessions) of every loop inside a tick now."""
        out = []
        with self._lock:
            for w in self._workers:
                started = w.tick_started
                if started is not None:
                    out.append((w.thread, started, list(w.sessions)))
        return out

    def stats(self) -> dict[str, Any]:
        return {
            "workers": len(self._workers),
            "busy": [w.busy for w in self._workers],
            "ticks": [w.ticks for w in self._workers],
            "overruns": [w.overruns for w in self._workers],
        }
