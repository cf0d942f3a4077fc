"""One student's lab: a live :class:`~afe_lab.Simulation` and the state around it.

No viser in here, so that all of it runs headless in the tests.  A session is driven
from three sides, each on its own thread:

* the GUI (viser's callback pool) calls :meth:`LabSession.request` and friends; these
  only record what was asked (a dict of pending changes, coalesced: a slider storm of
  fifty messages becomes one ``sim.apply``) and never wait for the simulation;
* the stepper (:mod:`afe_lab.server.stepper`) calls :meth:`LabSession.advance`, which
  applies the pending changes and steps the simulation up to the wall clock × speed;
* the publisher (:mod:`afe_lab.server.view`) calls :meth:`LabSession.frame`, a copy of
  what is needed to draw one frame, and drains :meth:`LabSession.take_events`.

All three hold ``session.lock`` only briefly.  Errors from a change (``ConfigError``, or
any value Python cannot handle: :func:`refusal`) become events with a one-line message,
and the simulation stays as it was; a diverged run stops, keeps its last good state, and
posts an event "diverged at t = … s: cause".

The limits of :mod:`.limits` apply here: the step floor when a simulation is built, the
trace's bytes and rows, the steps per second (the speed), and the CPU budget of each
stepping pass, each with its reason posted to the student once.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from ..config.scenario import Scenario, load_scenario
from ..errors import ConfigError, shorten
from ..simulation import Simulation
from .controls import SPEED_MAX, SPEED_MIN, build_signal, signal_fields
from .frame import Event, Frame, recent_rows
from .limits import CpuBudget, LabLimits

__all__ = ["LIVE_DURATION", "Event", "Frame", "LabSession", "recent_rows", "refusal"]

#: Duration of a live run: "forever" (the schema's maximum).
LIVE_DURATION = 1e5
#: a session held to its CPU budget this long [s] is told why it runs slower
_LIMITED_NOTICE_S = 1.0
_ids = itertools.count(1)


def refusal(exc: BaseException) -> str:
    """One line for a change the simulation refused: a ConfigError's message, or the kind
    of value Python could not handle (a structure too deep, a number too large...)."""
    if isinstance(exc, ConfigError):
        return str(exc)
    if isinstance(exc, RecursionError | MemoryError):
        return "the setting is too large or nested too deeply"
    return shorten(f"the value cannot be used ({type(exc).__name__}: {exc})", 200)


#: what a bad value may raise on its way into the simulation besides ConfigError
REFUSED = (ValueError, TypeError, OverflowError, RecursionError, MemoryError, KeyError)


class LabSession:
    """A live simulation with its play state, pending changes, events and timing.

    Args:
        scenario: a scenario name (a lesson) or a :class:`~afe_lab.Scenario`.
        ring_seconds: Simulated seconds kept in the trace (CSV export, plots) [s].
        window: Length of the plot window [s].
        points: Points per plot series (decimation of the window).
        clock: Wall clock [s] (monotonic); replaceable in tests.
        limits: The lab's limits (:class:`~.limits.LabLimits`).
        dt_floor: The smallest sim.dt this session runs [s] (None: the limits' floor).
        cpu_clock: CPU time of the stepping thread [s]; replaceable in tests.
    """

    def __init__(self, scenario: Scenario | str, *, ring_seconds: float = 60.0,
                 window: float = 10.0, points: int = 250, playing: bool = True,
                 speed: float = 1.0, clock: Callable[[], float] = time.monotonic,
                 session_id: int | None = None, limits: LabLimits | None = None,
                 dt_floor: float | None = None,
                 cpu_clock: Callable[[], float] = time.thread_time) -> None:
        self.id = session_id if session_id is not None else next(_ids)
        self.lock = threading.RLock()
        self.clock = clock
        self.limits = limits or LabLimits()
        self.dt_floor = self.limits.dt_floor if dt_floor is None else float(dt_floor)
        self.cpu_clock = cpu_clock
        self.budget = CpuBudget(self.limits.cpu_budget, clock=clock, cpu_clock=cpu_clock) \
            if self.limits.cpu_budget > 0 else None
        self._limited_since: float | None = None
        self._limited_told = False
        self.limited_passes = 0
        self.requested_speed = 1.0
        self.ring_seconds = float(ring_seconds)
        self.window = float(window)
        self.points = int(points)
        self.closed = False
        self._pending: dict[str, Any] = {}
        self._pending_lock = threading.Lock()
        self._reset_requested = False
        self._replacement: Scenario | None = None
        self._events: deque[Event] = deque(maxlen=64)
        self.layout = 0
        self.values = 0
        self.resets = 0
        self.playing = bool(playing)
        self.speed = 1.0
        self._anchor: tuple[float, float] | None = None  # (wall, sim t)
        # timing statistics (read by the bench)
        self.lateness: deque[float] = deque(maxlen=20000)
        self.steps_done = 0
        self.step_cpu_s = 0.0  # CPU time of this thread inside sim.step [s]
        self.lock_skips = 0  # stepping passes that found a reader holding the session
        self.slips = 0
        #: the largest lag found at the start of a stepping pass [s of wall time]: how
        #: far behind the wall clock the session had fallen while it waited its turn
        self.max_lag = 0.0
        self.applied = 0
        self._rtf_mark: tuple[float, float] | None = None
        self.rtf = 0.0
        self.pending_reset: set[str] = set()
        #: the student's progress through each lesson opened in this session, by lesson
        #: name (:mod:`.course_progress`: predictions, graded runs; kept across switches)
        self.course: dict[str, Any] = {}
        self._frame: Frame | None = None
        self._frame_at = -1.0
        self._frame_stale = False  # stepped since the frame was made
        #: a frame asked for after a tick that stepped has the pose, arrows and readouts
        #: of now, and a new plot window only when this long has passed since the last
        #: one [s]: at the publisher's 22 Hz every frame, with 20 ms ticks at most every
        #: other tick (:meth:`latest_frame`)
        self.rows_period = 0.03
        self.sim = self._build(scenario if isinstance(scenario, Scenario)
                               else load_scenario(scenario))
        self.set_speed(speed)

    # ------------------------------------------------------------ building
    def _build(self, scenario: Scenario) -> Simulation:
        """A live Simulation for a scenario (the run never ends; its own end time and
        log_every are kept for the TOML download), within the lab's limits: sim.dt at
        least the floor, a row logged at most every ``limits.log_interval``, and the
        trace's ring within ``limits.trace_bytes``."""
        live, row_s = self._live_scenario(scenario)
        sim = Simulation(live, ring_capacity=1000)
        rows = self.limits.ring_rows(self.ring_seconds, row_s, len(sim.columns))
        if rows != sim.ring_capacity:  # the columns are known once it is built
            sim.ring_capacity = rows
            sim.reset()
        self._keep_lesson_timing(scenario)
        self._init_edits(sim)
        return sim

    def _live_scenario(self, scenario: Scenario) -> tuple[Scenario, float]:
        """(the scenario a live run steps: it never ends and logs a row at most every
        ``limits.log_interval``; the time between its rows [s]), once ``sim.dt`` has
        passed the lab's floor."""
        limits = self.limits
        dt = float(scenario.get("sim.dt"))
        limits.check_dt(dt, self.dt_floor)
        live_every = limits.live_log_every(dt, int(scenario.get("sim.log_every")))
        return scenario.with_overrides({"sim.duration": LIVE_DURATION,
                                        "sim.log_every": live_every}), dt * live_every

    def _keep_lesson_timing(self, scenario: Scenario) -> None:
        """The lesson's own end time and log interval, for the TOML download."""
        self.lesson_duration = float(scenario.get("sim.duration"))
        self.lesson_log_every = int(scenario.get("sim.log_every"))

    def _init_edits(self, sim: Simulation) -> None:
        """The GUI's working copies of compound settings (signals, tables, axis lists):
        two quick changes to one signal must both survive the coalescing."""
        sc = sim.scenario
        self.signal_specs: dict[str, dict[str, Any]] = {}
        self.signal_fields: dict[str, dict[str, float]] = {}
        for group in ("force", "position"):
            for axis, spec in sc.get(f"signals.{group}").items():
                key = f"signals.{group}.{axis}"
                self.signal_specs[key] = dict(spec)
                self.signal_fields[key] = signal_fields(spec)
        self.tables: dict[str, dict[str, float]] = {"initial.phi_hat": dict(
            sc.get("initial.phi_hat"))}
        est = sc.get("controller.estimate_axes")
        self.axis_lists: dict[str, list[str]] = {
            "controller.estimate_axes": list(sim.task_axes) if est == "all" else list(est)}

    @property
    def signature(self) -> tuple[Any, ...]:
        return (self.sim.definition.name, tuple(self.sim.columns))

    # ----------------------------------------------------- requests (GUI side)
    def request(self, overrides: Mapping[str, Any]) -> None:
        """Ask for settings by dotted key; applied by the stepper at its next tick
        (later values of a key replace earlier ones)."""
        with self._pending_lock:
            self._pending.update(overrides)

    def request_signal(self, key: str, name: str, value: Any) -> None:
        """Change one field (type, offset, amplitude, omega) of a signal table."""
        with self._pending_lock:
            base = self.signal_specs.get(key, {"type": "constant", "value": 0.0})
            fields = self.signal_fields.setdefault(key, signal_fields(base))
            kind = base.get("type", "constant")
            if name == "type":
                kind = str(value)
                if kind == "step":
                    fields["t0"] = round(self.sim.t + 0.5, 3)
            else:
                fields[name] = float(value)
            spec = build_signal(kind, fields, base)
            self.signal_specs[key] = spec
            self._pending[key] = spec

    def request_table(self, key: str, name: str, value: float) -> None:
        with self._pending_lock:
            table = self.tables.setdefault(key, {})
            table[name] = float(value)
            self._pending[key] = dict(table)

    def request_axis(self, key: str, axis: str, on: bool) -> None:
        with self._pending_lock:
            axes = self.axis_lists.setdefault(key, [])
            if on and axis not in axes:
                axes.append(axis)
            if not on and axis in axes:
                axes.remove(axis)
            order = list(self.sim.task_axes)
            axes.sort(key=lambda a: order.index(a) if a in order else 99)
            self._pending[key] = list(axes)

    def request_reset(self) -> None:
        with self._pending_lock:
            self._reset_requested = True

    def replace_scenario(self, scenario: Scenario) -> None:
        """Restart with another scenario (an uploaded TOML, another robot)."""
        with self._pending_lock:
            self._replacement = scenario
            self._pending.clear()

    def set_playing(self, playing: bool) -> None:
        with self.lock:
            self.playing = bool(playing)
            self._anchor = None

    def set_speed(self, speed: float) -> None:
        """Ask for a speed [× real time]: clamped to the slider's range and to the lab's
        steps per second at this step (the student is told once why)."""
        s = float(speed)
        if not math.isfinite(s):
            return
        with self.lock:
            self.requested_speed = min(max(s, SPEED_MIN), SPEED_MAX)
            self._apply_speed(tell=True)

    def _apply_speed(self, tell: bool) -> None:
        dt = self.sim.dt
        top = max(self.limits.max_speed(dt, SPEED_MAX), SPEED_MIN)
        self.speed = min(self.requested_speed, top)
        self._anchor = None
        if tell and self.requested_speed > top * (1 + 1e-9):
            self.post("info", f"Speed limited to {top:.1f}×", f"at sim.dt = {dt:g} s the lab "
                      f"runs at most {self.limits.steps_per_second:,.0f} steps per second "
                      "for each student (a larger sim.dt runs faster).")

    def post(self, kind: str, title: str, body: str = "") -> None:
        self._events.append(Event(kind, title, body, self.sim.t))

    def take_events(self) -> list[Event]:
        out = []
        while self._events:
            try:
                out.append(self._events.popleft())
            except IndexError:  # pragma: no cover - raced with another drain
                break
        return out

    # --------------------------------------------------- the stepper's side
    def _take_pending(self) -> tuple[dict[str, Any], bool, Scenario | None]:
        with self._pending_lock:
            pending, self._pending = self._pending, {}
            reset, self._reset_requested = self._reset_requested, False
            replacement, self._replacement = self._replacement, None
        return pending, reset, replacement

    def apply_now(self, overrides: Mapping[str, Any]) -> str:
        """Apply settings at once (the stepper's path; raises ConfigError)."""
        with self.lock:
            before = self.signature
            mode = self.sim.apply(dict(overrides))
            self.applied += 1
            if mode == "reset":
                self._after_reset(before, "")
            elif mode == "next-reset":
                self.pending_reset.update(k for k in overrides if k.startswith("initial."))
            return mode

    def _after_reset(self, before: tuple[Any, ...], why: str) -> None:
        self.resets += 1
        self.pending_reset.clear()
        self._anchor = None
        if self.signature != before:
            self.layout += 1
        if why:
            self.post("info", "Restarted", why)

    def _apply_pending(self, pending: dict[str, Any]) -> None:
        try:
            mode = self.apply_now(pending)
        except REFUSED as exc:
            if len(pending) == 1:
                self.post("error", "Setting refused", refusal(exc))
                return
            for key, value in pending.items():  # find the bad one, keep the good ones
                try:
                    mode = self.apply_now({key: value})
                except REFUSED as exc1:
                    self.post("error", "Setting refused", refusal(exc1))
                else:
                    self._announce(mode, [key])
            return
        self._announce(mode, list(pending))

    def _announce(self, mode: str, keys: list[str]) -> None:
        if mode == "reset":
            self.post("info", "Restarted", f"{', '.join(keys)} changes the structure of the "
                      "simulation: it restarted from t = 0.")

    def reset(self) -> None:
        with self.lock:
            before = self.signature
            self.sim.reset()
            self._after_reset(before, "")

    def _replace(self, scenario: Scenario) -> None:
        before = self.signature
        try:
            sim = self._build(scenario)
        except REFUSED as exc:
            self.post("error", "Scenario refused", refusal(exc))
            self._init_edits(self.sim)
            return
        with self.lock:
            self.sim = sim
            self.values += 1
            self._after_reset(before, "")
            self._apply_speed(tell=True)
            if self.budget is not None:
                self.budget.reset_cost()
            self._limited_since, self._limited_told = None, False
            self.post("info", "Scenario loaded", f"{scenario.name}: "
                      f"{scenario.get('title') or 'restarted from t = 0.'}")

    def advance(self, now: float | None = None) -> int:
        """Apply pending changes, then step to the wall clock × speed.  Returns the steps
        taken.  Called by the stepper; never raises ConfigError."""
        if self.closed:
            return 0
        if not self.lock.acquire(blocking=False):
            # a reader holds the session (the checks' or the indicator's copy of the
            # trace, an export): step it at the next tick, owing the steps, rather than
            # make every session after it in this pass wait (measured: such waits of
            # 30 ms made whole passes slip)
            self.lock_skips += 1
            return 0
        try:
            pending, reset, replacement = self._take_pending()
            if replacement is not None:  # builds a Simulation: not under the lock
                self.lock.release()
                try:
                    self._replace(replacement)
                finally:
                    self.lock.acquire()
            changed = bool(pending or reset or replacement is not None)
            if pending:
                self._apply_pending(pending)
            if reset:
                self.reset()
            steps = self._step(now)
            if changed or self._frame is None or self._frame.status != self.sim.state.status:
                self._remake_frame(new_rows=True)
            elif steps:  # the reader makes the frame of now when it asks for it
                self._frame_stale = True
            return steps
        finally:
            self.lock.release()

    def _step(self, now: float | None) -> int:
        sim = self.sim
        now = self.clock() if now is None else now
        if not self.playing or sim.finished:
            self._anchor = None
            self._rtf_mark = None
            self.rtf = 0.0
            return 0
        if self._anchor is None:
            self._anchor = (now, sim.t)
            self._rtf_mark = (now, sim.t)
        wall0, t0 = self._anchor
        target = t0 + (now - wall0) * self.speed
        owed = int(math.floor((target - sim.t) / sim.dt + 1e-6))
        self.max_lag = max(self.max_lag, (target - sim.t) / self.speed)
        # at most 50 ms of simulated time per call: an overloaded server visits every
        # session often (smooth, slower motion) instead of each one rarely in big jumps
        cap = int(math.ceil(0.05 * self.speed / sim.dt))
        if owed > cap:
            owed = cap
            self.slips += 1
        budget = self.budget
        if owed > 0 and budget is not None:
            owed = budget.allowed(owed)
            self._note_limit(now, budget.limited)
        steps = 0
        if owed > 0:
            before = sim.steps
            cpu0 = self.cpu_clock()
            status = sim.step(owed)
            steps = sim.steps - before
            cpu = self.cpu_clock() - cpu0
            if budget is not None:
                budget.spend(cpu, steps)
            self.steps_done += steps
            self.step_cpu_s += cpu
            if status == "diverged":
                self.playing = False
                self._anchor = None
                self.post("diverged", "Simulation diverged",
                          f"{sim.state.message}. The last good state is shown; press "
                          "Reset to start again.")
            elif status == "completed":
                self.playing = False
                self._anchor = None
        done = self.clock()
        if self._anchor is not None:
            late = (done - wall0) - (sim.t - t0) / self.speed
            self.lateness.append(max(late, 0.0))
            if late > 0.5:  # hopelessly behind: drop the debt, restart the clock
                self._anchor = (done, sim.t)
        mark = self._rtf_mark
        if mark is not None and done - mark[0] >= 1.0:
            self.rtf = (sim.t - mark[1]) / (done - mark[0])
            self._rtf_mark = (done, sim.t)
        return steps

    def _note_limit(self, now: float, limited: bool) -> None:
        """Count passes cut short by the CPU budget; after a second of them, tell the
        student once (per scenario) what the setting costs and what runs in real time."""
        if not limited:
            self._limited_since = None
            return
        self.limited_passes += 1
        if self._limited_since is None:
            self._limited_since = now
        if self._limited_told or now - self._limited_since < _LIMITED_NOTICE_S:
            return
        self._limited_told = True
        assert self.budget is not None
        need = self.budget.cost * self.speed / self.sim.dt  # cores to run in real time
        share = self.limits.cpu_budget
        self.post("warning", "Slower than real time: CPU budget", (
            f"this setting needs about {100 * need:.0f} % of a processor core to run at "
            f"{self.speed:.1f}×; each student has {100 * share:.0f} %, so it runs at "
            f"about {min(1.0, share / need) * self.speed:.2f}× real time. A larger sim.dt "
            "or a lower speed runs in real time."))

    @property
    def limited(self) -> bool:
        """Whether the CPU budget holds the session back now."""
        return self._limited_since is not None

    # ------------------------------------------------- the publisher's side
    def frame(self) -> Frame:
        """A fresh frame (takes the lock: waits for a step in progress)."""
        with self.lock:
            self._frame = self._make_frame()
            self._frame_stale = False
            return self._frame

    def latest_frame(self, wait_s: float = 0.0) -> Frame:
        """The session now, with the play settings as they are now.  A step in progress
        is waited for ``wait_s`` at most (by default not at all); then the frame is the
        one of the last time it was asked, and :attr:`frame_behind` says so.

        Made here, by the reader, when the session has stepped since: the publisher asks
        22 times a second, the stepper steps 50 times, and a frame (the pose, the newest
        row, the tool) costs 15–25 µs, the plot window's rows a few more."""
        f = self._frame
        if f is None:
            return self.frame()
        if self._frame_stale and self.lock.acquire(timeout=max(0.0, wait_s)):
            try:
                if self._frame_stale:
                    f = self._remake_frame(
                        new_rows=self.clock() - self._frame_at >= self.rows_period)
            finally:
                self.lock.release()
        limit = "cpu" if self._limited_since is not None else ""
        if f.playing != self.playing or f.speed != self.speed or f.rtf != self.rtf or \
                f.limit != limit:
            f = replace(f, playing=self.playing, speed=self.speed, rtf=self.rtf, limit=limit)
        return f

    @property
    def frame_behind(self) -> bool:
        """Whether the session has stepped since its frame was made (the last
        :meth:`latest_frame` found it busy stepping, or a step came since)."""
        return self._frame_stale

    def _remake_frame(self, new_rows: bool) -> Frame:
        """The frame of now, kept (under the lock): a new plot window when ``new_rows``,
        else the last frame's window with the pose and readouts of now."""
        if new_rows or self._frame is None:
            self._frame = self._make_frame()
            self._frame_at = self.clock()
        else:
            self._frame = self._make_frame(self._frame.rows)
        self._frame_stale = False
        return self._frame

    def row_period(self) -> float:
        """Time between two logged rows of the trace [s] (dt × ``sim.log_every``)."""
        return self.sim.dt * int(self.sim.scenario.get("sim.log_every"))

    def window_rows(self) -> int:
        """Logged rows the plot window spans (its first and last included)."""
        return int(self.window / self.row_period()) + 1

    def _make_frame(self, rows: np.ndarray | None = None) -> Frame:
        """The session now; ``rows`` reuses a plot window instead of reading a new one."""
        sim = self.sim
        trace = sim.trace
        if rows is None:
            n_rows = self.window_rows()
            rows = recent_rows(trace, n_rows, max(1, n_rows // self.points))
            last = rows[-1].copy() if len(rows) else np.zeros(len(trace.columns))
        else:
            newest = recent_rows(trace, 1, 1)
            last = newest[-1] if len(newest) else np.zeros(len(trace.columns))
        q = sim.x[: sim.n].copy()
        tool = sim.nominal_model.tool_position_3d(q)
        contact_col = trace.index.get("contact")
        sc = sim.scenario
        wall = float(sc.get("environment.position")) if sc.get("environment.type") in (
            "wall", "spring") else None
        return Frame(
            t=sim.t, status=sim.state.status, message=sim.state.message,
            playing=self.playing, speed=self.speed, rtf=self.rtf, layout=self.layout,
            values=self.values, resets=self.resets, columns=trace.index,
            rows=rows, last=last, q=q, tool=np.asarray(tool, dtype=float),
            contact=bool(contact_col is not None and len(rows) and last[contact_col] > 0.5),
            scenario_id=id(sim.scenario), pending_reset=tuple(sorted(self.pending_reset)),
            wall=wall, limit="cpu" if self._limited_since is not None else "",
        )

    # ------------------------------------------------------------- exports
    def trace_copy(self) -> Any:
        """A copy of the kept trace (for CSV / HTML export outside the lock)."""
        from ..trace import Trace

        with self.lock:
            data = self.sim.trace.array().copy()
            columns = list(self.sim.trace.columns)
            meta = dict(self.sim.trace.meta)
            meta.update(status=self.sim.state.status, message=self.sim.state.message,
                        t_end=self.sim.t)
        copy = Trace(columns, max(len(data), 1))
        copy.extend(data)
        copy.meta.update(meta)
        return copy

    def scenario_toml(self) -> str:
        """The current setup as a scenario TOML (with the lesson's own end time)."""
        with self.lock:
            sc = self.sim.scenario
        return sc.with_overrides({"sim.duration": self.lesson_duration,
                                  "sim.log_every": self.lesson_log_every}).to_toml()

    def close(self) -> None:
        self.closed = True
        self.playing = False

    def lateness_percentile(self, q: float = 99.0) -> float:
        data = list(self.lateness)
        return float(np.percentile(data, q)) if data else 0.0
