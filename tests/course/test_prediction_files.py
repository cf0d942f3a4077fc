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
