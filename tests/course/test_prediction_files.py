"""The prediction files of tests/course/predictions/: for each lesson, the predictions of
a student who did the derivations (``<lesson>.right.toml``) are all graded right, and
plausible wrong ones (``<lesson>.wrong.toml``) all wrong — by the lesson's own runs, so a
lesson whose physics or answers drift apart fails here. Each file answers every predict
task of its lesson."""

from __future__ import annotations

from pathlib import Path

import pytest

from afe_lab.course.grading import grade_predictions, load_predictions
from lesson_runs import lesson, main_run, preset_run

FOLDER = Path(__file__).parent / "predictions"
FILES = sorted(FOLDER.glob("*.toml"))


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_a_prediction_file_is_graded_as_it_says(path: Path) -> None:
    name, kind = path.stem.rsplit(".", 1)
    assert kind in ("right", "wrong"), path.name
    les = lesson(name)
    predictions, student = load_predictions(path, les)
    assert student == f"{kind} answers", path.name
    asked = {t.name for t in les.predict_tasks}
    assert set(predictions) == asked, f"{path.name}: answers {sorted(predictions)}, " \
                                      f"asked {sorted(asked)}"
    runs = {t.name: preset_run(name, t.name) for t in les.predict_tasks if t.preset}
    grades = grade_predictions(les, main_run(name)[2], predictions, preset_runs=runs)
    status = {g["name"]: g["status"] for g in grades if g["predict"] is not None}
    off = {task: st for task, st in status.items() if st != kind}
    assert not off, f"{path.name}: {off}"


def test_a_run_stopped_in_its_first_step_still_gets_its_report_figures() -> None:
    """The PHANToM's raw force step is stopped after one step: the worksheet (which draws
    every preset run's figures) and report.html must still be written — the lesson's plots,
    without the named figures (Fig. 3b, excitation) that need a curve."""
    from afe_lab.course.figures import report_figures
    from lesson_runs import preset_sim

    sim, trace, summary = preset_sim("paper-phantom", "raw-force-step")
    assert summary["status"] == "diverged" and len(trace) < 2
    figs = report_figures(sim.scenario, trace)
    assert len(figs) == 1  # the lesson's plots only
    main_sim, main_trace, _ = main_run("paper-phantom")
    assert len(report_figures(main_sim.scenario, main_trace)) == 3  # plots, Fig. 3b, (6)
