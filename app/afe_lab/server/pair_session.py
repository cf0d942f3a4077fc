"""A lab session that runs a student's class beside the built-in law (``afe-lab serve
--controller FILE.py``): two simulations in lockstep on the same settings
(:class:`~afe_lab.exercises.pair.LockstepPair`), the student's file followed as it is saved.

No viser in here (it runs headless in the tests).  The pieces:

* :class:`StudentSource` — the student's ``FILE.py[:Class]`` for the whole lab: the file
  is read at most every :data:`POLL_PERIOD_S` (one reader for every tab), each version
  that loads is numbered, one that does not keeps its error (file and line);
* :class:`PairedSimulation` — what the session sees as ``session.sim``: the built-in
  law's :class:`~afe_lab.Simulation` for everything it reads (columns, scenario, pose,
  gains: the panel and the scene draw the built-in run), while ``step``, ``apply`` and
  ``reset`` drive both halves of the pair, so the sliders, Reset, uploads and the CPU
  budget of :class:`~.session.LabSession` apply to both;
* :class:`PairSession` — the session: builds the pair (within the lab's limits: the
  trace's bytes shared by both runs), reloads the student's class when the file changes
  (both runs restart from t = 0), posts an event for every reload and failure, and draws
  :class:`PairFrame` s: the built-in run's rows with the student's beside them, matched
  by time, under the column names :func:`yours` (``f_x_hat@yours``).

Both halves run in sampled mode (the student's class is a digital controller at 1/dt,
zero-order hold; the built-in law beside it is sampled too, so the two differ by the
law alone).  The student's code runs in the lab process, on the stepping thread: its
CPU time per step is measured (``PairFrame.student_us``) and counts against the
session's CPU budget, :data:`PAIR_CPU_BUDGET` of a core for both runs together.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..config.scenario import Scenario
from ..exercises.base import Controller, Observer
from ..exercises.loader import Reload, StudentCodeError, WatchedClass, split_spec
from ..exercises.pair import LockstepPair
from ..simulation import Simulation, StepStatus
from .frame import Frame, recent_rows
from .limits import LabLimits
from .session import LabSession

#: how often the student's file is read for changes [s of wall time]
POLL_PERIOD_S = 0.25
#: CPU one session with a student's class may use, both simulations together [cores].
#: The built-in law costs ~6 µs per 1 ms step, a whole AFE in numpy + pinocchio 75–85 µs
#: (docs/exercises.md): 9 % of a core in real time, 20 % on a loaded machine; at half a
#: core a class of up to ~450 µs per step keeps real time.  The lab that runs student
#: code serves this machine only (:mod:`.student_lab`), so one tab may take this much.
PAIR_CPU_BUDGET = 0.5
#: the suffix of the student's columns in a :class:`PairFrame`
YOURS = "@yours"


def yours(column: str) -> str:
    """The name of the student's run's ``column`` in a :class:`PairFrame`."""
    return f"{column}{YOURS}"


class StudentSource:
    """The student's ``FILE.py[:Class]`` as the lab follows it: one per lab, shared by
    every session (thread-safe).  The first version must load (raises
    :class:`StudentCodeError` with file and line); after that :meth:`poll` reloads it when
    its content changes, at most every ``period`` seconds."""

    def __init__(self, spec: str | Path, role: str = "controller",
                 period: float = POLL_PERIOD_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if role not in ("controller", "observer"):
            raise ValueError(f"role: {role!r} is not controller or observer")
        self.spec = str(spec)
        self.role = role
        self.kind: type = Controller if role == "controller" else Observer
        self.path, _ = split_spec(self.spec)
        self.period = float(period)
        self.clock = clock
        self._lock = threading.Lock()
        self._watch = WatchedClass(self.spec, self.kind)
        self._polled = clock()
        self.changes = 0
        """Saves seen since the start (each one that loaded, and each one that did not)."""
        self.error: StudentCodeError | None = None
        """Why the newest save did not load (None: it did)."""
        self._versions: dict[type, int] = {self._watch.cls: 1}

    @property
    def cls(self) -> type:
        """The newest version that loaded."""
        return self._watch.cls

    @property
    def name(self) -> str:
        """``file.py`` (the file's name, as the student knows it)."""
        return self.path.name

    def version_of(self, cls: type) -> int:
        """The number of a version of the class (1: the one the lab started with; 0: a
        class this source did not load)."""
        return self._versions.get(cls, 0)

    def poll(self) -> int:
        """Read the file if ``period`` has passed; returns :attr:`changes`."""
        now = self.clock()
        with self._lock:
            if now - self._polled < self.period:
                return self.changes
            self._polled = now
            result = self._watch.poll()
            if result.changed:
                self.changes += 1
                self.error = result.error
                if result.loaded:
                    self._versions[self._watch.cls] = self._watch.version
            return self.changes


class _SessionWatch:
    """What :meth:`LockstepPair.poll` asks of a watch (``poll()`` → Reload, ``cls``), for
    one session, over the lab's :class:`StudentSource`: each save is seen once."""

    def __init__(self, source: StudentSource, cls: type) -> None:
        self.source = source
        self.cls = cls
        self.seen = source.changes

    def poll(self) -> Reload:
        changes = self.source.poll()
        if changes == self.seen:
            return Reload(False, False, None)
        self.seen = changes
        error = self.source.error
        if error is not None:
            return Reload(True, False, error)
        self.cls = self.source.cls
        return Reload(True, True, None)


class PairedSimulation:
    """``session.sim`` of a :class:`PairSession`: reads go to the built-in law's
    simulation (``reference``); :meth:`step`, :meth:`apply` and :meth:`reset` drive both.

    The run stops (``finished``) when either diverges — the message says which — so
    that its last state stays on the plots; a student's class that raises does not stop
    it (the last good version takes over, or the built-in law goes on alone while the
    file is fixed).
    """

    def __init__(self, pair: LockstepPair, label: str) -> None:
        self.pair = pair
        self.label = label
        """How the student's half is named in a message ("your controller (mine.py: …)")."""
        self.swaps = 0
        """How often the student's half restarted on another version while stepping."""

    @property
    def reference(self) -> Simulation:
        return self.pair.reference

    @property
    def student(self) -> Any:
        return self.pair.student

    def __getattr__(self, name: str) -> Any:  # everything else: the built-in run's
        if name == "pair":  # not set yet (copy, pickle): no recursion
            raise AttributeError(name)
        return getattr(self.pair.reference, name)

    @property
    def state(self) -> StepStatus:
        ref = self.pair.reference.state
        mine = self.pair.student.state
        if ref.status != "diverged" and mine.status == "diverged":
            return StepStatus("diverged", f"{self.label}: {mine.message}", mine.t_diverged,
                              mine.cause)
        return ref

    @property
    def finished(self) -> bool:
        return self.pair.reference.finished or self.pair.student.state.status == "diverged"

    def step(self, n_steps: int = 1) -> str:
        """Both halves ``n_steps`` further (see :meth:`LockstepPair.step`)."""
        if self.finished:
            return self.state.status
        running = self.pair.cls
        ref, _ = self.pair.step(n_steps)
        if self.pair.cls is not running:
            self.swaps += 1
        return "diverged" if self.finished else ref

    def apply(self, overrides: Mapping[str, Any]) -> str:
        return self.pair.apply(overrides)

    def reset(self) -> None:
        self.pair.reset()


@dataclass
class PairFrame(Frame):
    """A :class:`~.frame.Frame` of both runs: ``rows``, ``last`` and ``columns`` hold
    the built-in run's columns, then the student's under :func:`yours` names (NaN where
    the student's run has no row at that time); and the student's state."""

    student_label: str = ""  # "mine.py: MyAFE"
    student_role: str = "controller"
    student_version: int = 0  # the version running (0: not one the lab loaded)
    latest_version: int = 0  # the newest version that loaded
    student_status: str = ""  # running | error | diverged | ...
    student_message: str = ""
    error: str = ""  # the last failure to show (file:line: message), "" if none
    error_is_load: bool = False  # the newest save did not load (the version before runs)
    student_us: float = 0.0  # CPU per step of the student's run [µs] (its class + plant)
    reference_us: float = 0.0  # CPU per step of the built-in run [µs]


class PairSession(LabSession):
    """A :class:`~.session.LabSession` whose simulation is a :class:`PairedSimulation`
    of the built-in law and the class of ``source`` (see the module docstring).  The
    other arguments are :class:`~.session.LabSession`'s; its CPU budget is at least
    :data:`PAIR_CPU_BUDGET`."""

    def __init__(self, scenario: Scenario | str, source: StudentSource, **options: Any
                 ) -> None:
        self.source = source
        self._cls = source.cls
        self._good: tuple[type | None, type | None] = (None, None)
        self._shown: StudentCodeError | None = None
        self._cost = {"reference": 0.0, "student": 0.0}
        self._cost_mark = (0.0, 0.0, 0, 0)
        self._combos: dict[int, tuple[dict[str, int], list[str]]] = {}
        limits = options.pop("limits", None) or LabLimits()
        if limits.cpu_budget > 0:
            limits = replace(limits, cpu_budget=max(limits.cpu_budget, PAIR_CPU_BUDGET))
        super().__init__(scenario, limits=limits, **options)

    # ------------------------------------------------------------ building
    @property
    def pair(self) -> LockstepPair:
        return self.sim.pair  # type: ignore[attr-defined, no-any-return]

    def _build(self, scenario: Scenario) -> Any:
        """The pair for a scenario, within the lab's limits (those of
        :meth:`LabSession._build`; the trace's bytes shared by both runs); the student's
        class is the one running now, with its good versions."""
        live, row_s = self._live_scenario(scenario)
        old = getattr(self, "sim", None)
        if old is not None:
            self._cls = old.pair.cls
            self._good = (old.pair.good, old.pair.previous_good)
        pair = LockstepPair(live, self._cls, ring_capacity=1000)
        pair.watch = _SessionWatch(self.source, self._cls)  # type: ignore[assignment]
        pair.good, pair.previous_good = self._good
        columns = len(pair.reference.columns) + len(pair.student.columns)
        rows = self.limits.ring_rows(self.ring_seconds, row_s, columns)
        if rows != pair.reference.ring_capacity:
            pair.reference.ring_capacity = pair.student.ring_capacity = rows
            pair.reset()
        self._keep_lesson_timing(scenario)
        sim = PairedSimulation(pair, self._label(pair.cls))
        self._init_edits(sim)  # type: ignore[arg-type]
        return sim

    def _label(self, cls: type) -> str:
        return f"your {self.source.role} ({self.source.name}: {cls.__name__})"

    # ----------------------------------------------------------- following
    def advance(self, now: float | None = None) -> int:
        """Reload the student's class if its file was saved, then
        :meth:`LabSession.advance`."""
        if not self.closed:
            self._poll()
        return super().advance(now)

    def _poll(self) -> None:
        with self.lock:
            pair = self.pair
            before = (pair.cls, self.signature)
            result = pair.poll()
            if result.loaded:  # both runs restarted (on it, or on the last good version)
                self._restarted(before[1])
                self.sim.label = self._label(pair.cls)
                if pair.error is None:
                    version = self.source.version_of(pair.cls)
                    self.post("info", f"Reloaded {self.source.name}", f"version {version}: "
                              "both simulations restarted from t = 0.")
                self.set_playing(True)
            self._report_error()

    def _restarted(self, signature: tuple[Any, ...]) -> None:
        """Both runs went back to t = 0 behind LabSession's back: its clock, trails and
        plot window follow."""
        self._after_reset(signature, "")
        self._frame = None

    def _report_error(self) -> None:
        """Post the pair's newest failure once (a notification; the status line keeps
        showing it)."""
        error = self.pair.error
        if error is None or error is self._shown:
            return
        self._shown = error
        load = error is self.source.error
        if load:
            what = f"Your file {self.source.name} did not load"
            then = "the version before keeps running; fix it and save."
        elif self.pair.cls is self.pair.good and self.pair.student.state.status != "error":
            what = f"Your {self.source.role} failed"
            then = (f"version {self.source.version_of(self.pair.cls)}, the last good one, "
                    "took over from t = 0.")
        else:
            what = f"Your {self.source.role} failed"
            then = "the built-in law goes on alone; fix it and save."
        text = str(error).replace(str(self.source.path), self.source.name)
        self.post("error", what, f"{text} — {then}")

    # ------------------------------------------------------------ stepping
    def _step(self, now: float | None) -> int:
        sim = self.sim
        swaps = sim.swaps
        signature = self.signature
        steps = super()._step(now)
        if sim.swaps != swaps:  # the last good version took over from t = 0
            self._restarted(signature)
            sim.label = self._label(sim.pair.cls)
        self._report_error()
        self._measure()
        return steps

    def _measure(self) -> None:
        """The CPU per step of each half, averaged over the last half second or so."""
        pair = self.pair
        cpu, steps = pair.cpu_seconds, pair.steps_timed
        mark = (cpu["reference"], cpu["student"], steps["reference"], steps["student"])
        old = self._cost_mark
        if mark[2] < old[2] or mark[3] < old[3]:  # another pair: start again
            self._cost_mark = mark
            return
        if mark[2] - old[2] < 500 and mark[3] - old[3] < 500:
            return
        for k, (name, n) in enumerate((("reference", 2), ("student", 3))):
            done = mark[n] - old[n]
            if done > 0:
                per_step = (mark[k] - old[k]) / done
                prev = self._cost[name]
                self._cost[name] = per_step if prev <= 0 else 0.5 * prev + 0.5 * per_step
        self._cost_mark = mark

    # ------------------------------------------------- the publisher's side
    def _combo(self, pair: LockstepPair) -> tuple[dict[str, int], list[str]]:
        """The frame's column index (the built-in run's, then the student's under
        :func:`yours` names) and the student's columns, one per pair."""
        key = id(pair.student.trace)
        combo = self._combos.get(key)
        if combo is None:
            ref = pair.reference.trace
            mine = [c for c in pair.student.trace.columns if c != "t"]
            index = dict(ref.index)
            index.update({yours(c): len(ref.columns) + j for j, c in enumerate(mine)})
            combo = (index, mine)
            self._combos = {key: combo}
        return combo

    def _make_frame(self, rows: np.ndarray | None = None) -> Frame:
        sim = self.sim
        pair = sim.pair
        index, mine = self._combo(pair)
        st = pair.student.trace
        cols = [st.index[c] for c in mine]
        t_col = pair.reference.trace.index["t"]
        if rows is None:
            base = super()._make_frame()
            n_rows = self.window_rows()
            theirs = recent_rows(st, n_rows, max(1, n_rows // self.points))
            rows = np.hstack([base.rows, _matched(base.rows[:, t_col], theirs, cols,
                                                  st.index["t"])])
        else:
            base = super()._make_frame(rows)
        n_ref = len(pair.reference.columns)
        last = np.concatenate([base.last[:n_ref], _matched(base.last[t_col : t_col + 1],
                                                           recent_rows(st, 1, 1), cols,
                                                           st.index["t"])[0]])
        student = pair.student
        error = pair.error
        return PairFrame(
            **{**vars(base), "rows": rows, "last": last, "columns": index},
            student_label=f"{self.source.name}: {pair.cls.__name__}",
            student_role=self.source.role, student_version=self.source.version_of(pair.cls),
            latest_version=self.source.version_of(self.source.cls),
            student_status=student.state.status, student_message=student.state.message,
            error="" if error is None else str(error),
            error_is_load=error is not None and error is self.source.error,
            student_us=1e6 * self._cost["student"], reference_us=1e6 * self._cost["reference"])


def _matched(t: np.ndarray, theirs: np.ndarray, cols: list[int], t_col: int) -> np.ndarray:
    """The columns ``cols`` of the rows ``theirs`` (time in column ``t_col``) at the times
    ``t``, NaN where ``theirs`` has no row at that time."""
    out = np.full((len(t), len(cols)), np.nan)
    if not len(t) or not len(theirs):
        return out
    ts = theirs[:, t_col]
    if len(ts) == len(t) and np.array_equal(ts, t):  # in lockstep: the same rows
        out[:] = theirs[:, cols]
        return out
    pos = np.clip(np.searchsorted(ts, t), 0, len(ts) - 1)
    tol = 1e-9 * max(1.0, float(np.max(np.abs(t))))
    near = np.abs(ts[pos] - t) <= tol
    out[near] = theirs[pos[near]][:, cols]
    return out
