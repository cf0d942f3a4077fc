"""A student's progress through a lesson in the lab, without viser (headless, tested
over a websocket and directly): the live status of each task's checks, the
predict–observe–explain attempts, and the runs a worksheet is made of.

* **Live checks** (issue 16, item 3): the lesson's ``[[checks]]`` evaluated with
  :func:`afe_lab.analysis.checks.evaluate_checks` on the run so far (rows from t = 0 up
  to the lesson's ``sim.duration``, the run a check is written for), about once a second
  of wall time, off the stepping loop (:class:`CourseWorker`).  A check on a metric of
  ``metrics.extra`` (a bandwidth fit can cost seconds) is evaluated once, when the run
  reaches the lesson's end; before that it reads "at the end of the run".
* **Predictions** (item 2): :meth:`LessonProgress.start_attempt` takes a student's
  prediction (untrusted: :func:`afe_lab.course.prediction.parse_answer` and the lab's own
  range), restarts the run the task is about (the lesson's settings, or the task's preset)
  from t = 0 and stops it at the lesson's ``sim.duration``.  When that run has ended with
  no setting changed on the way, the worker grades the prediction against the run's own
  summary (:func:`afe_lab.course.grading.grade_task`, the same grading as ``afe-lab run
  --worksheet``); the observed value and the answer are shown only then.  While an attempt
  runs, the live checks are hidden (they would give the result away).  A graded
  prediction is final.
* **Worksheet** (item 5): :meth:`LessonProgress.worksheet` — the graded runs (or the live
  run) through :func:`afe_lab.course.worksheet.worksheet_html`.

Nothing here refers to the session (a tab's session is freed by reference counting when
it closes): the worker's jobs hold it weakly.
"""

from __future__ import annotations

import math
import threading
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import numpy as np

from ..analysis.checks import evaluate_checks
from ..analysis.metrics import compute_metrics
from ..analysis.summary import summarize
from ..config.scenario import flat_settings
from ..course.grading import grade_task
from ..course.lesson import Lesson, Task
from ..course.prediction import parse_answer
from ..errors import ConfigError
from ..trace import Trace

#: wall-clock seconds between two live evaluations of one session's checks
CHECK_PERIOD_S = 1.0
#: a number prediction must lie within ± this (the lab's range for a typed number)
PREDICTION_LIMIT = 1e9


@dataclass
class Attempt:
    """A prediction being tested: the run it is about was restarted for it."""

    task: str
    prediction: float | str
    target: dict[str, Any]  # the flattened scenario the run must have (sim.duration = D)
    values: int  # session.values before the restart
    applied: int  # session.applied before the restart
    duration: float  # the run's sim.duration [s] (the lesson's, or its preset's)
    started: float = field(default_factory=time.monotonic)


@dataclass
class LiveChecks:
    """The lesson's checks on the run so far: ``results`` as evaluate_checks gives them
    (None for a check measured at the end only), ``t`` the run's time, ``final`` whether
    the run has reached the lesson's end (every check evaluated)."""

    results: list[dict[str, Any] | None]
    t: float
    final: bool
    key: tuple[Any, ...] = ()


def run_settings(scenario: Any) -> dict[str, Any]:
    """What decides a run: every key but ``sim.log_every`` (which the lab raises) and
    ``sim.duration`` (compared through the run's end instead)."""
    d = flat_settings(scenario.data)
    d.pop("sim.log_every", None)
    d.pop("sim.duration", None)
    return d


class LessonProgress:
    """One student's progress through one lesson (kept across panel rebuilds and
    lesson switches; the lab keeps one per lesson in :func:`progress_for`)."""

    def __init__(self, lesson: Lesson) -> None:
        self.lesson = lesson
        self.duration = float(lesson.scenario.get("sim.duration"))
        self.lock = threading.Lock()
        self.attempt: Attempt | None = None
        self.grades: dict[str, dict[str, Any]] = {}  # task name -> grade_task's dict
        self.runs: dict[str, Any] = {}  # "" or a preset task's name -> WorksheetRun
        self.live: LiveChecks | None = None
        self.notice = ""  # one line for the student (an attempt interrupted, …)
        self.revealed: set[str] = set()  # answers the instructor revealed
        self.version = 0  # bumps whenever anything shown changes
        self._last_eval = -math.inf
        self._full_for: tuple[Any, ...] | None = None
        self._standard: set[str] | None = None

    # --------------------------------------------------------------- tasks
    def task_scenario(self, task: Task) -> Any:
        return self.lesson.preset_scenario(task.name) if task.preset else self.lesson.scenario

    def check_names(self, task: Task) -> list[str]:
        """The checks a task names (a preset task: those its expected outcome names)."""
        names = task.checks or [*task.fails, *task.passes]
        known = {c["name"] for c in self.lesson.checks}
        return [n for n in names if n in known]

    def parse(self, task: Task, raw: Any) -> float | str:
        """A prediction from the browser (untrusted), or ConfigError with one line."""
        pred = task.predict
        if pred is None:
            raise ConfigError(task.name, "this task asks for no prediction")
        if pred.kind == "choice":
            labels = [o.label for o in pred.options]
            menu = [f"({pred.option_key(i)}) {label}" for i, label in enumerate(labels)]
            if raw not in menu:
                raise ConfigError(task.name, "choose one of the task's options")
            return labels[menu.index(raw)]
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ConfigError(task.name, f"must be a number, got {str(raw)[:40]!r}")
        value = parse_answer(pred, float(raw), task.name)
        if abs(float(value)) > PREDICTION_LIMIT:
            raise ConfigError(task.name, f"must lie within ±{PREDICTION_LIMIT:g} "
                              f"{pred.unit}".rstrip())
        return value

    def start_attempt(self, session: Any, task_name: Any, raw: Any) -> Task:
        """Record a prediction and restart the run it is about (ConfigError with a
        one-line reason for a task or value the lesson does not offer)."""
        task = next((t for t in self.lesson.predict_tasks if t.name == task_name), None)
        if task is None:
            raise ConfigError("task", "not a task of this lesson that asks for a prediction")
        if task.name in self.grades:
            raise ConfigError(task.name, "already graded: a prediction made after seeing "
                              "its run would not be a prediction")
        value = self.parse(task, raw)
        scenario = self.task_scenario(task)
        duration = float(scenario.get("sim.duration"))
        with session.lock:
            values, applied = session.values, session.applied
        with self.lock:
            self.attempt = Attempt(task.name, value, run_settings(scenario), values, applied,
                                   duration)
            self.notice = ""
            self.version += 1
        session.replace_scenario(scenario)
        # stop at the end: the run a prediction is about has the lesson's (preset's) length
        session.request({"sim.duration": duration})
        session.set_playing(True)
        return task

    # ----------------------------------------------------------- evaluation
    def due(self, now: float) -> bool:
        return now - self._last_eval >= CHECK_PERIOD_S

    def evaluate(self, session: Any) -> None:
        """One evaluation (the worker's job): grade a finished attempt, or the live
        checks of the run so far."""
        self._last_eval = time.monotonic()
        attempt = self.attempt
        if attempt is None and (not self.lesson.checks or self._settled(session)):
            return  # no checks, or the run's final status is shown already: no copy
        snap = snapshot(session, attempt.duration if attempt else self.duration)
        if snap is None:
            return
        if attempt is not None:
            self._follow_attempt(attempt, snap)
            return
        self._live_checks(snap)

    def _settled(self, session: Any) -> bool:
        """Whether the live checks shown are final for the session's run as it is."""
        live = self.live
        if live is None or not live.final:
            return False
        with session.lock:
            key = (session.values, session.resets, id(session.sim.scenario))
        return key == live.key

    def _follow_attempt(self, attempt: Attempt, snap: SimpleNamespace) -> None:
        if snap.values < attempt.values + 1 or snap.applied < attempt.applied + 1:
            return  # the restart (scenario, then its end time) is not applied yet
        clean = snap.values == attempt.values + 1 and snap.applied == attempt.applied + 1 \
            and run_settings(snap.sim.scenario) == attempt.target \
            and float(snap.sim.scenario.get("sim.duration")) == attempt.duration
        if not clean:
            with self.lock:
                self.attempt = None
                self.notice = ("The run for your prediction was interrupted (a setting or "
                               "the lesson changed): press “Predict and run” again.")
                self.version += 1
            return
        if not snap.finished:
            return
        from ..course.worksheet import WorksheetRun

        summary = summarize(snap.sim, snap.trace)
        task = self.lesson.task(attempt.task)
        grade = grade_task(task, summary, attempt.prediction, self.revealed)
        with self.lock:
            self.grades[task.name] = grade
            self.runs[task.name if task.preset else ""] = WorksheetRun(
                task.name if task.preset else "", snap.sim.scenario, snap.trace, summary)
            self.live = LiveChecks(_by_lesson(self.lesson, summary["checks"]), snap.t,
                                   True, snap.key)
            self._full_for = snap.key
            self.attempt = None
            self.version += 1

    def _live_checks(self, snap: SimpleNamespace) -> None:
        checks = self.lesson.checks
        if not checks:
            return
        if self.live is not None and self.live.key == snap.key and (
                self.live.final or self.live.t == snap.t):
            return  # nothing new
        sc = snap.sim.scenario
        window = float(sc.get("metrics.window"))
        final = snap.finished or snap.t >= self.duration - 1e-9
        if final and self._full_for != snap.key:
            self._full_for = snap.key
            metrics = compute_metrics(snap.trace, window, list(sc.get("metrics.extra")), sc)
            for i, peak in enumerate(snap.sim.peak_torque, start=1):
                metrics[f"peak_torque_{i}"] = float(peak)
            results: list[dict[str, Any] | None] = list(evaluate_checks(
                checks, snap.trace, metrics))
        else:
            metrics = compute_metrics(snap.trace, window, [], sc)
            for i, peak in enumerate(snap.sim.peak_torque, start=1):
                metrics[f"peak_torque_{i}"] = float(peak)
            results = [None if ("metric" in c and c["metric"] not in metrics) else r
                       for c, r in zip(checks, evaluate_checks(checks, snap.trace, metrics),
                                       strict=True)]
            final = final and all(r is not None for r in results)
        live = LiveChecks(results, snap.t, final, snap.key)
        with self.lock:
            self.live = live
            self.version += 1

    # ------------------------------------------------------------- worksheet
    def worksheet(self, session: Any, student: str) -> tuple[str, bytes]:
        """(file name, HTML) of the worksheet: the graded runs (the lesson's own run:
        its attempt's, else the live run as it is now) and the graded predictions."""
        from ..course.worksheet import (
            WorksheetRun,
            worksheet_filename,
            worksheet_html,
        )

        with self.lock:
            runs = dict(self.runs)
            predictions = {name: g["prediction"] for name, g in self.grades.items()}
            revealed = set(self.revealed)
        if "" not in runs:
            snap = snapshot(session, self.duration)
            if snap is not None:
                runs[""] = WorksheetRun("", snap.sim.scenario, snap.trace,
                                        summarize(snap.sim, snap.trace))
        ordered = sorted(runs.values(), key=lambda r: r.preset != "")
        text = worksheet_html(self.lesson, ordered, predictions, student, revealed)
        return worksheet_filename(student), text.encode("utf-8")


def _by_lesson(lesson: Lesson, results: list[dict[str, Any]]) -> list[dict[str, Any] | None]:
    by_name = {r["name"]: r for r in results}
    return [by_name.get(c["name"]) for c in lesson.checks]


def snapshot(session: Any, duration: float) -> SimpleNamespace | None:
    """What an evaluation needs from a session, copied under its lock (briefly): the run
    from t = 0 to min(t, ``duration``) as a Trace, and the simulation's summary inputs."""
    with session.lock:
        sim = session.sim
        trace = sim.trace
        if not len(trace):
            return None
        rows = trace.window(None, duration)  # a copy (boolean indexing)
        fake = SimpleNamespace(
            scenario=sim.scenario, peak_torque=np.array(sim.peak_torque, copy=True),
            state=SimpleNamespace(status=sim.state.status, message=sim.state.message),
            t=float(sim.t), definition=sim.definition, gains={
                k: np.array(v, copy=True) for k, v in sim.gains.items()},
            task_axes=list(sim.task_axes), force_axes=list(sim.force_axes))
        snap = SimpleNamespace(
            sim=fake, t=float(sim.t), finished=bool(sim.finished),
            values=session.values, applied=session.applied,
            key=(session.values, session.resets, id(sim.scenario)),
            first_t=float(trace.t[0]) if len(trace) else math.nan)
        columns = list(trace.columns)
        meta = dict(trace.meta)
    copy = Trace(columns, max(len(rows), 1))
    copy.extend(rows)
    copy.meta.update(meta, status=fake.state.status, message=fake.state.message,
                     t_end=fake.t)
    snap.trace = copy
    return snap


class CourseWorker:
    """One thread that runs the evaluations of every session in turn, at most one queued
    per key, and sleeps nine times as long as each job took: the checks and the PE
    indicator never use more than about a tenth of a core per lab process, and never the
    stepping loop's time.  With a few students each one's checks refresh every
    :data:`CHECK_PERIOD_S`; with a full lab process (30 students, ~6 ms of checks and
    indicator each per second) about every 2 s.  Measured (``afe-lab bench --clients
    30``): at a quarter of a core the worker's passes made the stepping loops late
    (187 slips in 15 s against 31 with the checks off); at a tenth, see
    docs/architecture.md."""

    def __init__(self, duty: float = 0.1) -> None:
        self.duty = float(duty)
        self._jobs: dict[Any, Callable[[], None]] = {}
        self._cond = threading.Condition()
        self._thread: threading.Thread | None = None
        self.busy_s = 0.0  # wall time in jobs [s]
        self.cpu_s = 0.0  # CPU time of this thread in jobs [s] (load-independent)
        self.jobs_done = 0
        self.errors = 0

    def submit(self, key: Any, job: Callable[[], None]) -> None:
        with self._cond:
            if key in self._jobs:
                return
            self._jobs[key] = job
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._run, name="afe-lab-course",
                                                daemon=True)
                self._thread.start()
            self._cond.notify()

    def pending(self, key: Any) -> bool:
        with self._cond:
            return key in self._jobs

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._jobs:
                    self._cond.wait()
                key = next(iter(self._jobs))
                job = self._jobs[key]
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                job()
            except Exception:  # a job that fails is reported by its own panel
                self.errors += 1
            finally:
                with self._cond:
                    self._jobs.pop(key, None)
            spent = time.perf_counter() - t0
            self.busy_s += spent
            self.cpu_s += time.thread_time() - c0
            self.jobs_done += 1
            time.sleep(spent * (1.0 - self.duty) / self.duty)


#: the lab process's one course worker
WORKER = CourseWorker()


def session_job(session: Any, fn: Callable[[Any], None]) -> Callable[[], None]:
    """A job that calls ``fn(session)`` if the session is still alive (held weakly)."""
    ref = weakref.ref(session)

    def job() -> None:
        s = ref()
        if s is not None and not s.closed:
            fn(s)

    return job


def progress_for(session: Any, lesson: Lesson) -> LessonProgress:
    """The session's progress through ``lesson`` (made on first use, kept per lesson
    name for the session's life)."""
    store = session.course
    progress = store.get(lesson.name)
    if progress is None:
        progress = store[lesson.name] = LessonProgress(lesson)
    return progress
