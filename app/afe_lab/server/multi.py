"""A classroom served by several processes: one full lab per process, one URL.

Each student's simulation, publisher share and viser messages cost Python time that
holds the process's one GIL (docs/architecture.md, "Where the lab server's time
goes"): measured here, one process with 30 students kept the simulations in real time
but refreshed the plots 14–18 times a second, while two processes with 15 students
each gave 21.8 refreshes a second and a p99 step lateness of 8 ms.

:class:`MultiLab` starts ``processes`` lab processes, each a complete lab
(:func:`~afe_lab.server.lab.start_server`) on a port of its own and with the same keys,
and a front (:mod:`.front`) on the lab's port that redirects every page load to the
process with the fewest students, counting the students it sent there in the last
seconds who have not connected yet, so that a class arriving at once is spread evenly.
After the redirect the browser talks to its lab process only.

A supervisor thread per process asks it for its count every half second:

* a process that **died** is logged and started again on the same port: its students'
  pages reconnect by themselves and are told that the lab restarted;
* a process that does not answer (**hung**) gets no new students, and is logged; after
  :data:`HUNG_RESTART_S` it is killed and started again.

Sessions are per student, so the processes share nothing; ``--shared`` (one simulation
for everyone) always runs in one process.
"""

from __future__ import annotations

import contextlib
import logging
import math
import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable
from typing import Any

from ._viser_compat import FastPaths
from .access import INSTRUCTOR, AccessPolicy, LabKeys, lab_hosts, needs_key
from .front import Choice, Front
from .lab import start_server
from .lessons import lesson_scenario
from .limits import LabLimits

log = logging.getLogger("afe_lab.server")

#: how long a redirected student counts for its process before it shows up there [s]
PENDING_SECONDS = 15.0
#: the supervisor's period, and how stale a count may be for a process to get students [s]
POLL_S, STALE_S = 0.5, 3.0
#: a process that has not answered for this long is killed and started again [s]
HUNG_RESTART_S = 60.0
#: how long a lab process may take to start [s] (the first run compiles the simulator)
START_S = 600.0


def _worker_main(conn: Any, lesson: str, robot: str | None, host: str, port: int,
                 options: dict[str, Any]) -> None:
    """A lab process: one lab, answering the supervisor's requests until told to stop.

    Requests are ``(seq, kind, payload)``; answers ``(seq, status, value)``."""
    import signal

    # Ctrl-C reaches the whole process group: the front stops the processes itself
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        lab = start_server(lesson, robot, host, port, shared=False, verbose=False,
                           **options)
    except Exception as exc:  # reported to the front, which refuses to start
        conn.send((0, "error", repr(exc)))
        return
    conn.send((0, "ready", (lab.port, lab.fast_paths)))
    try:
        while True:
            try:
                seq, kind, payload = conn.recv()
            except (EOFError, OSError):
                break  # the front is gone
            if kind == "stop":
                break
            if kind == "clients":
                assert lab.gate is not None
                conn.send((seq, "ok", (len(lab.sessions), lab.gate.is_full())))
            elif kind == "call":
                func, args = payload
                try:
                    conn.send((seq, "ok", func(lab, *args)))
                except Exception as exc:
                    conn.send((seq, "error", repr(exc)))
    finally:
        lab.stop()
        with contextlib.suppress(OSError):
            conn.send((0, "stopped", None))


class _Busy(TimeoutError):
    """Another request to the lab process is in flight (not a sign that it hangs)."""


class _Worker:
    """One lab process as the front sees it."""

    def __init__(self, index: int, port: int) -> None:
        self.index = index
        self.port = port
        self.process: Any = None
        self.conn: Any = None
        self.lock = threading.Lock()  # one request at a time on the pipe
        self.seq = 0
        self.state = "starting"  # starting | ready | hung | restarting | stopped
        self.count = 0  # students connected (from the last answer)
        self.full = False
        self.answered = 0.0  # monotonic time of the last answer
        self.sent: list[float] = []  # monotonic times of recent redirects here
        self.restarts = 0

    def ask(self, kind: str, payload: Any = None, timeout: float = 30.0,
            wait_lock: bool = True) -> Any:
        """Send a request and wait for its answer (older, late answers are dropped)."""
        if not self.lock.acquire(timeout=timeout if wait_lock else 0):
            raise _Busy(f"lab process on port {self.port} is busy")
        try:
            self.seq += 1
            seq = self.seq
            self.conn.send((seq, kind, payload))
            end = time.monotonic() + timeout
            while True:
                left = end - time.monotonic()
                if left <= 0 or not self.conn.poll(left):
                    raise TimeoutError(f"lab process on port {self.port} did not answer")
                got, status, value = self.conn.recv()
                if got != seq:
                    continue  # the answer to a request that timed out earlier
                self.answered = time.monotonic()
                if status != "ok":
                    raise RuntimeError(f"lab process on port {self.port}: {value}")
                return value
        finally:
            self.lock.release()


class MultiLab:
    """``processes`` labs behind one URL (see the module docstring).

    Args:
        lesson, robot, host, port: as for ``afe-lab serve``; ``port`` is the front's
            (the next free one if taken), the processes take the next free ports after it.
        processes: Number of lab processes (>= 1).
        keys: the launch's keys, the same in every process (None: new ones).
        max_students: students of the whole class (None: the limits' per process ×
            processes); shared out evenly.
        options: Passed to every process's :class:`~afe_lab.server.lab.LabServer`.
    """

    def __init__(self, lesson: str = "paper-sim1", robot: str | None = None,
                 host: str = "127.0.0.1", port: int = 8080, processes: int = 2,
                 keys: LabKeys | None = None, max_students: int | None = None,
                 **options: Any) -> None:
        if int(processes) < 1:
            raise ValueError(f"processes: must be >= 1, got {processes}")
        self.lesson = lesson
        self.robot = robot
        self.host = host
        self.requested_port = int(port)
        self.processes = int(processes)
        self.keys = keys or LabKeys.generate()
        #: the front's answer while no process is ready (:class:`~.front.Front`)
        self.starting_page = options.pop("starting_page", None)
        limits: LabLimits = options.pop("limits", None) or LabLimits()
        if max_students is not None:
            per = max(1, math.ceil(int(max_students) / self.processes))
            limits = LabLimits(**{**limits.__dict__, "max_students": per})
        self.limits = limits
        # the machine's cores are shared out between the processes: with two processes
        # on two cores, one stepping loop each (measured with 30 students: p99 lateness
        # 6 ms and 0–15 slips, against 10 ms and 7–58 with two loops each)
        options.setdefault("workers", max(1, (os.cpu_count() or 1) // self.processes))
        self.options = {**options, "keys": self.keys, "limits": limits}
        require_key = options.get("require_key")
        if require_key is None:
            require_key = needs_key(host, options.get("public_url"))
        # the links (each lab process checks its own requests), and a bad option
        # refused here, before any process starts
        self.policy = AccessPolicy(self.keys, bool(require_key), lab_hosts(host),
                                   allowed_origins=frozenset(options.get("allow_origins", ())),
                                   public_url=options.get("public_url"))
        self.workers: list[_Worker] = []
        self.front: Front | None = None
        self._lock = threading.Lock()  # the workers' counts, never held across IO
        self._stop = threading.Event()
        self._watchers: list[threading.Thread] = []
        self._ctx = mp.get_context("spawn")
        self.port = -1
        self.scenario: Any = None
        #: the fast paths of the first lab process (every process runs the same viser)
        self.fast_paths: FastPaths | None = None

    @property
    def capacity(self) -> int:
        """Students the whole class may have: per process × processes."""
        return self.limits.max_students * self.processes

    # ------------------------------------------------------------- life cycle
    def start(self) -> MultiLab:
        # refuse a bad lesson (and compile the simulator once) before any process starts
        self.scenario = lesson_scenario(self.lesson, self.robot)
        self.front = Front(self.host, self.requested_port, self.pick,
                           f"The lab is full: all {self.capacity}"
                           " places of this class are taken; ask the instructor, or reload "
                           "this page in a minute.", starting_page=self.starting_page).start()
        self.port = self.front.port
        try:
            self.workers = [_Worker(i, self.port + 1 + i) for i in range(self.processes)]
            for w in self.workers:  # all at once: each takes a few seconds
                self._spawn(w, restarted_at=None)
            for w in self.workers:
                self._await_ready(w)
        except BaseException:
            self.stop()
            raise
        for w in self.workers:
            th = threading.Thread(target=self._watch, args=(w,), daemon=True,
                                  name=f"afe-lab-supervisor-{w.index}")
            th.start()
            self._watchers.append(th)
        return self

    def _spawn(self, w: _Worker, restarted_at: float | None) -> None:
        parent, child = self._ctx.Pipe()
        options = dict(self.options)
        if restarted_at is not None:
            options["restarted_at"] = restarted_at
        w.process = self._ctx.Process(target=_worker_main, name=f"afe-lab-worker-{w.index}",
                                      daemon=True, args=(child, self.lesson, self.robot,
                                                         self.host, w.port, options))
        w.process.start()
        w.conn = parent
        w.state = "starting"

    def _await_ready(self, w: _Worker) -> None:
        if not w.conn.poll(START_S):
            raise RuntimeError("a lab process did not start within 10 minutes")
        _, status, value = w.conn.recv()
        if status != "ready":
            raise RuntimeError(f"a lab process failed to start: {value}")
        port, fast_paths = value
        if int(port) != w.port:
            log.warning("lab process %s took port %s (%s was taken)", w.index, port, w.port)
            w.port = int(port)
        if self.fast_paths is None:
            self.fast_paths = fast_paths
        with self._lock:
            w.state, w.answered, w.count = "ready", time.monotonic(), 0

    def stop(self, timeout: float = 10.0) -> None:
        self._stop.set()
        if self.front is not None:
            self.front.stop()
            self.front = None
        for w in self.workers:
            if w.process is not None and w.process.is_alive():
                with contextlib.suppress(Exception):
                    w.ask("stop", timeout=1.0)
        for w in self.workers:
            if w.process is None:
                continue
            w.process.join(timeout)
            if w.process.is_alive():  # a hung process
                w.process.kill()
                w.process.join(timeout)
            w.state = "stopped"
        for th in self._watchers:
            th.join(2.0)
        self.workers = []

    # ------------------------------------------------------------ supervision
    def _watch(self, w: _Worker) -> None:
        """Poll one lab process: count its students, restart it if it died or hung."""
        while not self._stop.wait(POLL_S):
            if w.process is None or not w.process.is_alive():
                code = None if w.process is None else w.process.exitcode
                log.error("lab process %s (port %s) stopped (exit code %s); starting it "
                          "again: its students' pages reconnect to the new one", w.index,
                          w.port, code)
                self._restart(w)
                continue
            try:
                count, full = w.ask("clients", timeout=2.0, wait_lock=False)
            except _Busy:
                continue  # a long call (the bench's) holds the pipe: it answered that
            except TimeoutError:
                silent = time.monotonic() - w.answered
                if w.state == "ready" and silent > STALE_S:
                    log.warning("lab process %s (port %s) is not answering: new students "
                                "go to the others", w.index, w.port)
                    w.state = "hung"
                if silent > HUNG_RESTART_S:
                    log.error("lab process %s (port %s) has not answered for %.0f s: "
                              "starting it again", w.index, w.port, silent)
                    w.process.kill()
                    w.process.join(5.0)
                    self._restart(w)
                continue
            except (EOFError, OSError, RuntimeError):
                continue  # it is dying: the next poll restarts it
            with self._lock:
                if w.state == "hung":
                    log.info("lab process %s (port %s) is answering again", w.index, w.port)
                w.state, w.count, w.full, w.answered = "ready", int(count), bool(full), \
                    time.monotonic()

    def _restart(self, w: _Worker) -> None:
        if self._stop.is_set():
            return
        with self._lock:
            w.state = "restarting"
        w.restarts += 1
        with contextlib.suppress(Exception):
            w.conn.close()
        try:
            self._spawn(w, restarted_at=time.time())
            self._await_ready(w)
            log.info("lab process %s (port %s) started again", w.index, w.port)
        except Exception as exc:
            log.error("lab process %s could not be started again: %s", w.index, exc)
            with self._lock:
                w.state = "stopped"

    # ------------------------------------------------------------- balancing
    @property
    def url(self) -> str:
        """The students' link (the front's, with the key when one is needed)."""
        link = self.policy.link(self.base_url)
        return link.rstrip("/") if "?" not in link else link

    @property
    def instructor_url(self) -> str:
        return self.policy.link(self.base_url, INSTRUCTOR)

    @property
    def base_url(self) -> str:
        host = "localhost" if self.host in ("0.0.0.0", "", "::") else self.host
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    @property
    def ports(self) -> list[int]:
        return [w.port for w in self.workers]

    def client_counts(self) -> list[int]:
        """Students connected to each process now (asked, not cached)."""
        return [int(w.ask("clients", timeout=5.0)[0]) for w in self.workers]

    def pick(self) -> Choice:
        """Where the next page load goes: the ready process with the fewest students
        (connected + recently sent there), from the supervisor's counts: no request to
        a lab process, so a hung one delays nothing."""
        with self._lock:
            now = time.monotonic()
            best, best_load, any_ready = None, None, False
            for w in self.workers:
                if w.state != "ready" or now - w.answered > STALE_S or \
                        not w.process.is_alive():
                    continue
                any_ready = True
                w.sent = [t for t in w.sent if now - t < PENDING_SECONDS]
                load = max(w.count, len(w.sent))
                if w.full:
                    continue
                if best_load is None or load < best_load:
                    best, best_load = w, load
            if best is None:
                return Choice(full=any_ready)
            best.sent.append(now)
            return Choice(port=best.port)

    def call(self, func: Callable[..., Any], *args: Any) -> list[Any]:
        """``func(lab, *args)`` in every process (a module-level function: it is
        pickled); the results in process order."""
        return [w.ask("call", (func, args), timeout=120.0) for w in self.workers]
