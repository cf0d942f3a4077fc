"""Grading a student's class on an exercise, in this process: the main case and the
held-out cases, each run on the true plant and judged by its checks.

A check may compare the student's run with the built-in law's on the same case: the
columns ``ref_<column>`` are the built-in controller's trace (sampled control, the same
settings), so ``abs(f_x_hat - ref_f_x_hat)`` is how far the student's F̂ is from the
paper's law.  With held-out gains, stiffnesses and waveforms, a hard-coded or tuned
answer fails there even where it looks good on the main case.

:func:`grade_class` is what both the notebooks (``grade("afe-update", MyAFE)``) and the
grading worker (one process per file, :mod:`.batch`) call.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..analysis.checks import evaluate_checks
from ..analysis.summary import summarize
from ..simulation import Simulation
from ..trace import Trace
from .base import Controller, Observer
from .exercise import Case, Exercise, load_exercise
from .loader import StudentCodeError
from .runner import ExternalSimulation

#: A graded file's status, best first.
STATUSES = ("passed", "failed", "error", "timeout", "crashed")


@dataclass
class CaseGrade:
    """One case of a grade: how the run ended and its checks."""

    name: str
    title: str
    status: str
    """The run's end: completed | diverged | error | not run."""
    message: str
    checks: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return self.status == "completed" and all(c["passed"] for c in self.checks)


@dataclass
class Grade:
    """A file's (or a class's) grade on an exercise."""

    exercise: str
    file: str
    status: str
    """passed | failed | error (the student's code raised, returned NaN or the wrong
    shape) | timeout | crashed (the process died: import crash, memory, a signal)."""
    message: str
    cases: list[CaseGrade] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return self.status == "passed"

    def check_cells(self, exercise: Exercise) -> dict[str, str]:
        """One cell per (case, check) of the exercise: "pass", "fail" or "" (not run)."""
        cells = {}
        graded = {c.name: c for c in self.cases}
        for case in exercise.all_cases:
            got = graded.get(case.name)
            results = {c["name"]: c for c in got.checks} if got else {}
            for check in case.checks:
                r = results.get(check["name"])
                cells[column_name(case, check)] = "" if r is None else (
                    "pass" if r["passed"] else "fail")
        return cells

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Grade:
        cases = [CaseGrade(**c) for c in data.get("cases", [])]
        return cls(data["exercise"], data["file"], data["status"], data["message"], cases)

    def table(self) -> str:
        """A plain-text table of the cases and checks (for a notebook or a terminal)."""
        lines = [f"{self.exercise}: {self.status.upper()} — {self.message}"]
        for case in self.cases:
            lines.append(f"  {case.name} ({case.title}): {case.status}")
            for c in case.checks:
                mark = "ok  " if c["passed"] else "FAIL"
                lines.append(f"    [{mark}] {c['name']}: {_value(c.get('value'))} "
                             f"(limit {c.get('limit')})")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        import html

        rows = []
        for case in self.cases:
            for c in case.checks or [{"name": "—", "passed": False, "value": None,
                                      "limit": None}]:
                cls = "color:#080" if c["passed"] else "color:#b00"
                rows.append(f"<tr><td>{html.escape(case.name)}</td><td>"
                            f"{html.escape(c['name'])}</td><td>{_value(c.get('value'))}</td>"
                            f"<td>{html.escape(str(c.get('limit')))}</td><td style='{cls}'>"
                            f"{'pass' if c['passed'] else 'FAIL'}</td></tr>")
        return (f"<p><b>{html.escape(self.exercise)}: {html.escape(self.status)}</b> — "
                f"{html.escape(self.message)}</p><table><tr><th>case</th><th>check</th>"
                f"<th>value</th><th>limit</th><th></th></tr>{''.join(rows)}</table>")


def column_name(case: Case, check: dict[str, Any]) -> str:
    """The grades.csv column of a check: its name (main case) or ``case: name``."""
    return check["name"] if case.name == "main" else f"{case.name}: {check['name']}"


def _value(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def with_reference(trace: Trace, reference: Trace) -> Trace:
    """The student's trace with the reference's columns beside it as ``ref_<column>``
    (the rows both have: both log at the same times)."""
    rows = min(len(trace), len(reference))
    columns = [*trace.columns, *(f"ref_{c}" for c in reference.columns)]
    merged = Trace(columns, max(rows, 1))
    if rows:
        merged.extend(np.hstack([trace.array()[:rows], reference.array()[:rows]]))
    return merged


def reference_run(scenario: Any) -> Trace:
    """The built-in law on a case's scenario (sampled control, like the student's)."""
    return Simulation(scenario).run()


def run_case(exercise: Exercise, cls: type, case: Case
             ) -> tuple[ExternalSimulation | None, Trace | None, CaseGrade]:
    """Run one case with the student's class and judge it (the simulation and its
    trace are returned too, for a report)."""
    scenario = exercise.scenario(case)
    role = "observer" if issubclass(cls, Observer) else "controller"
    try:
        sim = ExternalSimulation(scenario, **{role: cls}, exercise=exercise.name,
                                 withheld=exercise.withheld)
    except StudentCodeError as exc:
        return None, None, CaseGrade(case.name, case.title, "error", str(exc))
    trace = sim.run()
    if sim.state.status == "error":
        return sim, trace, CaseGrade(case.name, case.title, "error", sim.state.message)
    summary = judge(sim, trace)
    return sim, trace, CaseGrade(case.name, case.title, sim.state.status,
                                 sim.state.message, summary["checks"], summary)


def uses_reference(checks: list[dict[str, Any]]) -> bool:
    """Whether a check reads a ``ref_<column>``."""
    return any("ref_" in str(c.get("expr", "")) for c in checks)


def judge(sim: Any, trace: Trace) -> dict[str, Any]:
    """summary.json of a run, its checks evaluated with the built-in law's run on the same
    scenario beside it (``ref_<column>``) when a check asks for one."""
    summary = summarize(sim, trace)
    checks = sim.scenario.checks
    if uses_reference(checks):
        metrics = {k: (math.nan if v is None else v) for k, v in summary["metrics"].items()}
        merged = with_reference(trace, reference_run(sim.scenario))
        summary["checks"] = evaluate_checks(checks, merged, metrics)
    return summary


def grade_class(exercise: Exercise | str, cls: type, file: str = "",
                progress: Callable[[str], None] | None = None,
                keep: dict[str, Any] | None = None) -> Grade:
    """Grade a class on every case of an exercise, in this process.

    Stops at the first case where the student's code fails (an exception, a NaN, a
    wrong shape); a case whose checks fail does not stop the others.  ``keep``, a dict,
    receives the main case's simulation and trace (for the report).
    """
    if isinstance(exercise, str):
        exercise = load_exercise(exercise, render=False)
    want = Observer if exercise.kind == "observer" else Controller
    name = file or getattr(cls, "__name__", str(cls))
    if not (isinstance(cls, type) and issubclass(cls, want)):
        return Grade(exercise.name, name, "error", f"exercise {exercise.name!r} needs a "
                     f"subclass of afe_lab.exercises.{want.__name__}, got {cls!r}")
    cases: list[CaseGrade] = []
    for case in exercise.all_cases:
        if progress is not None:
            progress(case.name)
        sim, trace, result = run_case(exercise, cls, case)
        if keep is not None and case.name == "main":
            keep.update(simulation=sim, trace=trace, grade=result)
        cases.append(result)
        if result.status == "error":
            break
    for case in exercise.all_cases[len(cases):]:
        cases.append(CaseGrade(case.name, case.title, "not run",
                               "not run: the code failed in an earlier case"))
    return Grade(exercise.name, name, *_verdict(cases), cases)


def _verdict(cases: list[CaseGrade]) -> tuple[str, str]:
    """(status, message) of a grade from its cases."""
    for case in cases:
        if case.status == "error":
            return "error", f"{case.name}: {case.message}"
    failures = []
    for case in cases:
        if case.status != "completed":
            failures.append(f"{case.name}: {case.message}")
        for c in case.checks:
            if not c["passed"]:
                failures.append(f"{case.name}: {c['name']} = {_value(c.get('value'))} "
                                f"(limit {c.get('limit')})")
    if not failures:
        return "passed", f"all {sum(len(c.checks) for c in cases)} checks of "\
                         f"{len(cases)} cases pass"
    more = f" (+{len(failures) - 3} more)" if len(failures) > 3 else ""
    return "failed", "; ".join(failures[:3]) + more
