"""afe_lab.run from a script or a notebook: the built-in law or a student's class, a
result with its summary, checks and offline plots; Simulation.run keeps returning a
plain Trace."""

from __future__ import annotations

import numpy as np
import pytest
from submissions import SOLUTION_FILES

import afe_lab
from afe_lab import Simulation, Trace
from afe_lab.api import FigureView, RunResult
from afe_lab.exercises import Controller, StudentCodeError


def test_run_with_a_class_returns_a_result_with_summary_checks_and_plots(reference_afe):
    result = afe_lab.run("paper-sim1", controller=reference_afe, **{"sim.duration": 2.0})
    assert isinstance(result, RunResult) and isinstance(result, Trace)
    assert result.status == "completed" and isinstance(result.controller, reference_afe)
    assert result.meta["simulation"] is result.simulation
    assert [c["name"] for c in result.checks] == [c["name"] for c in
                                                  result.simulation.scenario.checks]
    assert result.summary["status"] == "completed" and not result.passed  # 2 s of 20
    view = result.plot()
    assert isinstance(view, FigureView)
    html = view._repr_html_()
    assert len(html) > 1_000_000 and 'src="http' not in html  # plotly.js inlined: offline
    names = {trace.name for trace in view.figure.data}
    assert "f_x_hat (yours)" in names and "f_x_hat (paper's law)" in names  # side by side
    assert "force tracking" in result._repr_html_()


def test_run_without_a_class_is_the_built_in_law():
    result = afe_lab.run("paper-sim1", **{"sim.duration": 0.5})
    assert isinstance(result, RunResult) and result.controller is None
    assert result.reference() is None
    names = {t.name for t in result.plot().figure.data}
    assert not any("(paper's law)" in n for n in names)
    plain = Simulation("paper-sim1", {"sim.duration": 0.5}).run()
    assert type(plain) is Trace
    assert np.array_equal(plain.array(), result.array())


def test_run_an_exercise_with_a_file(tmp_path):
    from afe_lab.exercises import load_exercise

    ex = load_exercise("afe-update")
    by_name = afe_lab.run(exercise="afe-update", case="stiff-wall",
                          controller=str(SOLUTION_FILES["afe-update"]))
    assert by_name.simulation.scenario.get("environment.stiffness") == 4000.0
    assert by_name.passed and by_name.exercise.name == "afe-update"
    assert [c["name"] for c in by_name.checks] == ["force estimate", "eq. (10)", "completes"]
    # the exercise's pieces are withheld: a class that calls afe_rate fails with the reason
    starter_source = ex.starter.read_text()
    cheat = tmp_path / "cheat.py"
    cheat.write_text(starter_source.replace(
        "return np.zeros(self.ctx.m)  # TODO: F̂ never moves",
        "return self.ctx.law.afe_rate(S_p, self.f_hat)"))
    with pytest.raises(StudentCodeError, match="what exercise 'afe-update' asks you to") as e:
        afe_lab.run(ex, controller=str(cheat))
    assert e.value.file == str(cheat) and e.value.line > 0
    assert afe_lab.run("paper-sim1", controller=str(cheat), **{"sim.duration": 0.1}).status \
        == "completed"  # outside the exercise the piece is there


def test_a_students_exception_is_raised_with_its_line():
    class Broken(Controller):
        def step(self, t, q, qd):
            return self.missing

    with pytest.raises(StudentCodeError, match="AttributeError") as err:
        afe_lab.run("paper-sim1", controller=Broken, **{"sim.duration": 0.1})
    assert err.value.file == __file__
    assert isinstance(err.value.__cause__, AttributeError)
