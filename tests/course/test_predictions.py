"""Predict–observe–explain: predictions graded against the run's own metrics.

On the bridge lesson *virtual-spring* (one mass, fast to run): a number is right within
its tolerance of the measured metric and wrong outside it; a choice's observed option is
decided by the run (the same task graded against another run observes another option);
answers are shown only when the task's ``reveal`` allows; a predictions file with a bad
entry is refused naming the file and the task.  And for every shipped lesson, every
predict task is decided by the run it is about (its metric exists, exactly one option
holds).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from afe_lab.course.catalog import load_lesson
from afe_lab.course.grading import (
    answer_revealed,
    grade_predictions,
    grade_task,
    load_predictions,
    score,
)
from afe_lab.course.prediction import observe, parse_answer
from afe_lab.errors import ConfigError
from lesson_runs import NAMES, lesson, main_run, preset_run

LESSON = "virtual-spring"


def _runs(name: str) -> tuple[dict, dict[str, dict]]:
    les = lesson(name)
    return main_run(name)[2], {t.name: preset_run(name, t.name) for t in les.predict_tasks
                               if t.preset}


def _grade(predictions: dict, revealed: tuple[str, ...] = ()) -> dict[str, dict]:
    main, presets = _runs(LESSON)
    grades = grade_predictions(lesson(LESSON), main, predictions, preset_runs=presets,
                               revealed=revealed)
    return {g["name"]: g for g in grades}


def test_a_number_is_graded_against_the_measured_metric() -> None:
    main, _ = _runs(LESSON)
    measured = main["metrics"]["force_loop_bandwidth_rad_s"]
    assert 9.5 < measured < 11.0  # K_e K_F = 10 rad/s, plus the AFE's lag
    g = _grade({"force-loop-bandwidth": 10})["force-loop-bandwidth"]
    assert g["observed"] == pytest.approx(measured) and g["status"] == "right"
    assert g["correct"] is True and g["prediction_text"] == "10 rad/s"
    # ±15 % of the measured value: just inside is right, just outside is wrong
    assert _grade({"force-loop-bandwidth": 1.149 * measured})["force-loop-bandwidth"][
        "correct"] is True
    assert _grade({"force-loop-bandwidth": 1.151 * measured})["force-loop-bandwidth"][
        "correct"] is False
    assert _grade({"force-loop-bandwidth": "6 rad/s"})["force-loop-bandwidth"][
        "status"] == "wrong"


def test_a_scaled_number_and_a_preset_run() -> None:
    grades = _grade({"force-rise-time": "220 ms", "push-the-tool": 200})
    rise = grades["force-rise-time"]
    main, presets = _runs(LESSON)
    assert rise["observed"] == pytest.approx(1000 * main["metrics"]["force_loop_rise_time_s"])
    assert rise["unit"] == "ms" and rise["status"] == "right"
    push = grades["push-the-tool"]  # graded on the run with its preset, not the lesson's
    assert push["run"] == "push-the-tool" and push["status"] == "right"
    assert push["observed"] == pytest.approx(
        presets["push-the-tool"]["metrics"]["afe_bandwidth_rad_s"])
    assert "afe_bandwidth_rad_s" not in main["metrics"]


def test_a_choice_is_decided_by_the_run() -> None:
    les = lesson(LESSON)
    task = les.task("printed-sign")
    main, presets = _runs(LESSON)
    on_its_run = observe(task.predict, presets["printed-sign"])
    assert on_its_run.value == "the estimate runs away and the run diverges"
    # the same options on the lesson's own run (derived sign) observe another option
    on_the_lesson = observe(task.predict, main)
    assert on_the_lesson.value == "the estimate settles on F, only more slowly"
    graded = _grade({"printed-sign": "a", "slow-estimator": "a",
                     "stiffer-virtual-spring": 1})
    assert graded["printed-sign"]["status"] == "right"
    assert graded["slow-estimator"]["status"] == "wrong"
    assert graded["slow-estimator"]["observed"] == "slower than K_e K_F, and it overshoots"
    assert graded["stiffer-virtual-spring"]["status"] == "right"


def test_without_a_run_or_a_prediction() -> None:
    les = lesson(LESSON)
    grades = {g["name"]: g for g in grade_predictions(les, None, {"force-loop-bandwidth": 10})}
    assert grades["force-loop-bandwidth"]["status"] == "not run"
    assert grades["push-the-tool"]["status"] == "not run"  # no preset run given
    assert "push-the-tool" in grades["push-the-tool"]["message"]
    assert _grade({})["force-loop-bandwidth"]["status"] == "no prediction"
    tally = score(list(_grade({"force-loop-bandwidth": 10, "push-the-tool": 1}).values()))
    assert tally == {"right": 1, "wrong": 1, "unanswered": 5, "undecided": 0,
                     "predictions": 7}


def test_a_metric_the_run_lacks_is_not_measured() -> None:
    les = lesson(LESSON)
    task = les.task("push-the-tool")
    main, _ = _runs(LESSON)
    g = grade_task(task, main, 200.0)  # the lesson's run has no AFE step
    assert g["status"] == "not measured" and g["correct"] is None
    assert "afe_bandwidth_rad_s" in g["message"]


def test_answers_are_revealed_by_the_rule() -> None:
    les = lesson(LESSON)
    grades = _grade({"force-loop-bandwidth": 10})
    assert grades["force-loop-bandwidth"]["revealed"] is True  # attempted: predicted + run
    assert grades["force-loop-bandwidth"]["answer"].startswith("$\\dot F")
    assert grades["force-rise-time"]["revealed"] is False  # not predicted yet
    assert grades["force-rise-time"]["answer"] == "" and grades["force-rise-time"][
        "has_answer"]
    assert grades["run-it"]["revealed"] is True  # reveal = "always"
    assert _grade({}, revealed=("force-rise-time",))["force-rise-time"]["revealed"] is True
    task = les.task("force-rise-time")
    task_instructor = type(task)(**{**task.__dict__, "reveal": "instructor"})
    assert not answer_revealed(task_instructor, attempted=True)
    assert answer_revealed(task_instructor, attempted=False, revealed={"force-rise-time"})


@pytest.mark.parametrize(("value", "expected"), [
    (12, 12.0), ("12", 12.0), (" 12.5 rad/s ", 12.5), (1e1, 10.0)])
def test_a_typed_number(value, expected: float) -> None:
    pred = lesson(LESSON).task("force-loop-bandwidth").predict
    assert parse_answer(pred, value, "k") == expected


@pytest.mark.parametrize("value", ["12 Hz", "fast", True, None, float("nan"), "1e999",
                                   [1.0], "x" * 200])
def test_a_bad_typed_number_is_one_error(value) -> None:
    pred = lesson(LESSON).task("force-loop-bandwidth").predict
    with pytest.raises(ConfigError) as err:
        parse_answer(pred, value, "force-loop-bandwidth", "p.toml")
    assert err.value.key == "force-loop-bandwidth" and "\n" not in str(err.value)


@pytest.mark.parametrize(("value", "index"), [("a", 0), ("(B)", 1), (3, 2), (" It diverges ",
                                                                             None)])
def test_a_typed_choice(value, index) -> None:
    pred = lesson(LESSON).task("slow-estimator").predict
    labels = [o.label for o in pred.options]
    got = parse_answer(pred, value, "k")
    assert got == (labels[index] if index is not None else "it diverges")


@pytest.mark.parametrize("value", ["e", 0, 5, "maybe", 1.0])
def test_a_bad_typed_choice_is_one_error(value) -> None:
    pred = lesson(LESSON).task("slow-estimator").predict
    with pytest.raises(ConfigError):
        parse_answer(pred, value, "slow-estimator")


def test_predictions_files(tmp_path: Path) -> None:
    les = lesson(LESSON)
    toml = tmp_path / "p.toml"
    toml.write_text('student = "Ada"\nforce-loop-bandwidth = 10\nslow-estimator = "b"\n')
    preds, student = load_predictions(toml, les)
    assert student == "Ada" and preds == {"force-loop-bandwidth": 10.0,
                                          "slow-estimator": "slower than K_e K_F, and it "
                                                            "overshoots"}
    js = tmp_path / "p.json"
    js.write_text(json.dumps({"push-the-tool": "200 rad/s"}))
    assert load_predictions(js, les) == ({"push-the-tool": 200.0}, None)
    for name, text, key in [("bad.toml", "no-such-task = 1\n", "no-such-task"),
                            ("bad2.toml", "run-it = 1\n", "run-it"),  # asks for none
                            ("bad3.toml", 'force-loop-bandwidth = "ten"\n',
                             "force-loop-bandwidth"),
                            ("bad4.toml", "force-loop-bandwidth = \n", "predictions"),
                            ("bad5.json", "{", "predictions"),
                            ("bad6.txt", "a = 1", "predictions"),
                            ("bad7.toml", "student = 3\n", "student")]:
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(ConfigError) as err:
            load_predictions(path, les)
        assert err.value.key == key and err.value.file == str(path), str(err.value)


#: The shipped lessons that ask for predictions.
PREDICTING = [n for n in NAMES if load_lesson(n, render=False).predict_tasks]


def test_the_bridge_lesson_asks_for_predictions() -> None:
    assert LESSON in PREDICTING


@pytest.mark.parametrize("name", PREDICTING)
def test_every_shipped_prediction_is_decided_by_its_run(name: str) -> None:
    les = lesson(name)
    main, presets = _runs(name)
    for task in les.predict_tasks:
        run = presets[task.name] if task.preset else main
        seen = observe(task.predict, run)
        assert seen.value is not None, (task.name, seen.problem)
        if task.predict.kind == "choice":  # not only by the catch-all option
            assert not task.predict.options[seen.option].otherwise, task.name


def test_the_students_view_gives_no_answer_away() -> None:
    from afe_lab.course.grading import student_view

    les = lesson(LESSON)
    view = student_view(les)
    tasks = {t["name"]: t for t in view["tasks"]}
    assert tasks["force-rise-time"]["answer"] == "" and tasks["force-rise-time"]["has_answer"]
    assert tasks["run-it"]["answer"]  # reveal = "always"
    options = tasks["printed-sign"]["predict"]["options"]
    assert [o["key"] for o in options] == ["a", "b", "c"]
    assert all(set(o) == {"label", "key"} for o in options)  # no conditions: no answer key
    assert "diverged" not in json.dumps(tasks["printed-sign"])  # nor the expected outcome
    later = {t["name"]: t for t in student_view(les, attempted={"force-rise-time"})["tasks"]}
    assert later["force-rise-time"]["answer"] == les.task("force-rise-time").answer
    assert later["force-rise-time"]["answer_revealed"] is True
    assert les.task("printed-sign").predict.options[0].when  # the lesson itself keeps them
