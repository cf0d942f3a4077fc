"""``afe_lab.run``: one call from a script or a notebook, with the built-in controller or
a student's, and a result that knows its summary, its checks and its plots.

::

    import afe_lab
    result = afe_lab.run("paper-sim1", **{"gains.K_F": 0.01})          # the built-in law
    result = afe_lab.run("paper-sim1", controller=MyAFE)                # your class
    result = afe_lab.run(exercise="afe-update", controller="my.py")     # an exercise's run
    result.checks, result.summary["metrics"], result.status
    result.plot()          # the lesson's (or exercise's) panels, beside the paper's law

:class:`RunResult` is a :class:`~afe_lab.trace.Trace` (every column, ``to_csv``) with
``.simulation``, ``.summary``, ``.checks``, ``.plot()`` and ``.report(path)``.
``Simulation.run()`` still returns a plain Trace.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any

from .config.scenario import Scenario
from .errors import AfeLabError
from .simulation import Simulation
from .trace import Trace

__all__ = ["FigureView", "RunResult", "run"]


class FigureView:
    """A plotly figure that shows itself in a notebook with plotly.js inlined (offline:
    no CDN, no require.js).  ``.figure`` is the plotly Figure."""

    def __init__(self, figure: Any) -> None:
        self.figure = figure

    def _repr_html_(self) -> str:
        return self.figure.to_html(full_html=False, include_plotlyjs=True)

    def write_html(self, path: str | Path) -> None:
        """A standalone page (plotly.js inlined)."""
        self.figure.write_html(str(path), include_plotlyjs=True)


class RunResult(Trace):
    """A run's trace with its simulation, summary, checks and plots."""

    simulation: Any
    controller: Any
    observer: Any
    exercise: Any

    @classmethod
    def of(cls, trace: Trace, simulation: Any, exercise: Any = None) -> RunResult:
        result = cls.__new__(cls)
        result.__dict__.update(trace.__dict__)
        result.simulation = simulation
        result.controller = getattr(simulation, "controller", None)
        result.observer = getattr(simulation, "observer", None)
        result.exercise = exercise
        result._summary = None
        result.meta["simulation"] = simulation
        return result

    @property
    def status(self) -> str:
        return str(self.simulation.state.status)

    @property
    def message(self) -> str:
        return str(self.simulation.state.message)

    @property
    def summary(self) -> dict[str, Any]:
        """summary.json's contents: status, metrics, checks (an exercise's with the built-in
        law's run beside it, ``ref_<column>``), the gain condition (12)."""
        if self._summary is None:
            from .exercises.grading import judge

            self._summary = judge(self.simulation, self)
        return self._summary

    @property
    def checks(self) -> list[dict[str, Any]]:
        """The scenario's checks on this run: [{name, passed, value, limit, …}]."""
        return list(self.summary["checks"])

    @property
    def passed(self) -> bool:
        """Completed, and every check passed."""
        return self.status == "completed" and all(c["passed"] for c in self.checks)

    def _plots(self) -> list[Any]:
        if self.exercise is not None and self.exercise.plots:
            return list(self.exercise.plots)
        table = self.simulation.scenario.get("lesson") or {}
        if isinstance(table, dict) and table:
            from .course.validation import validate_lesson_table
            from .errors import ConfigError

            sc = self.simulation.scenario
            try:
                return list(validate_lesson_table(
                    table, sc, sc.source or sc.name,
                    Path(sc.source).parent if sc.source else None, render=False)["plots"])
            except ConfigError:
                return []
        return []

    def reference(self) -> Trace | None:
        """The built-in law on the same scenario (None for a built-in run)."""
        if self.controller is None and self.observer is None:
            return None
        return Simulation(self.simulation.scenario).run()

    def plot(self, compare: bool = True) -> FigureView:
        """The lesson's (or the exercise's) panels; for a student's class, beside the
        built-in law's run on the same settings (``compare``).  Without panels: the
        paper's Fig. 6."""
        sc = self.simulation.scenario
        title = sc.get("title") or sc.name
        plots = self._plots()
        if not plots:
            from .report.paper import paper_figure

            return FigureView(paper_figure(self, title))
        from .report.compare import compare_figure

        reference = self.reference() if compare else None
        return FigureView(compare_figure(plots, self, reference, title))

    def report(self, path: str | Path) -> Path:
        """Write the run's report.html (status, checks, metrics, Fig. 6, the panels)."""
        from .report.compare import compare_figure
        from .report.run_report import write_report

        sc = self.simulation.scenario
        plots = self._plots()
        figures = [compare_figure(plots, self, self.reference(), sc.get("title"))] if plots \
            else []
        write_report(path, self, self.summary, title=sc.get("title") or sc.name,
                     text=sc.get("description"), figures=figures)
        return Path(path)

    def _repr_html_(self) -> str:
        rows = "".join(
            f"<tr><td>{html.escape(c['name'])}</td><td>{c['value']!r}</td>"
            f"<td>{html.escape(str(c['limit']))}</td><td>"
            f"{'pass' if c['passed'] else 'FAIL'}</td></tr>" for c in self.checks)
        return (f"<p><b>{html.escape(self.status)}</b>: {html.escape(self.message)} "
                f"({len(self)} rows)</p><table><tr><th>check</th><th>value</th>"
                f"<th>limit</th><th></th></tr>{rows}</table>")


def run(scenario: Scenario | str | Path | Any = None, controller: Any = None,
        observer: Any = None, *, exercise: Any = None, case: str | None = None,
        **overrides: Any) -> RunResult:
    """Run a scenario to the end; see the module docstring.

    ``scenario``: a name, a TOML path, a :class:`Scenario`, or an exercise (its name or
    object; also ``exercise="afe-update"``), with ``case`` one of its cases.  ``controller`` /
    ``observer``: a class (subclass of :class:`~afe_lab.exercises.Controller` /
    :class:`~afe_lab.exercises.Observer`) or ``"FILE.py[:Class]"``; with one, the run is
    sampled (1/dt Hz, zero-order hold).  ``overrides``: dotted keys,
    ``run("paper-sim1", **{"gains.K_F": 0.01})``.

    When the student's code fails (an exception, NaN, a wrong shape) this raises
    :class:`~afe_lab.exercises.StudentCodeError` (file and line; the original exception
    is its ``__cause__``); a run that diverges returns with status "diverged".
    """
    from .exercises.exercise import Exercise, available_exercises, load_exercise

    if isinstance(scenario, Exercise) and exercise is None:
        exercise, scenario = scenario, None
    elif (isinstance(scenario, str) and exercise is None and scenario in available_exercises()
          and not scenario.endswith(".toml")):
        exercise, scenario = scenario, None  # an exercise's name: its own run
    if exercise is not None and not isinstance(exercise, Exercise):
        exercise = load_exercise(exercise, render=False)
    if exercise is not None:
        if scenario is not None:
            raise AfeLabError("give a scenario or an exercise, not both")
        scenario = exercise.scenario(case)
    if scenario is None:
        raise AfeLabError("run() needs a scenario (or exercise=...)")
    if controller is None and observer is None:
        sim = Simulation(scenario, overrides)
        return RunResult.of(sim.run(), sim, exercise)
    from .exercises import Controller, ExternalSimulation, Observer, load_class

    if isinstance(controller, str | Path):
        controller = load_class(controller, Controller)
    if isinstance(observer, str | Path):
        observer = load_class(observer, Observer)
    sim = ExternalSimulation(scenario, overrides, controller=controller, observer=observer,
                             exercise=exercise.name if exercise else "",
                             withheld=exercise.withheld if exercise else ())
    trace = sim.run()
    if sim.error is not None:
        raise sim.error
    return RunResult.of(trace, sim, exercise)
