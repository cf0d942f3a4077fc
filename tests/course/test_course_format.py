"""The course layer of the lesson format: objectives, prerequisites, minutes and level in
``[lesson]``; a task's ``predict`` (a number or a choice) and ``reveal``.  A good file
loads; every malformed one is refused with a one-line ConfigError naming the file and
the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from afe_lab.course.catalog import load_lesson
from afe_lab.errors import ConfigError
from lesson_runs import GOOD_TOML, write_lesson

COURSE_TOML = GOOD_TOML.replace('summary = "s"', '''summary = "s"
objectives = ["predict $\\\\omega_n$", "explain it"]
prerequisites = ["paper-sim1", "Lyapunov stability"]
minutes = 15
level = "core"''') + '''
[[lesson.tasks]]
name = "final-time"
title = "how long does it run?"
predict = { metric = "t_end_like", unit = "s", rel_tol = 0.1 }
reveal = "instructor"

[[lesson.tasks]]
name = "what-happens"
title = "what happens?"
answer = "it completes"

[[lesson.tasks.predict.options]]
label = "it completes"
when = [{ status = "completed" }, { check = "completes", passed = true }]

[[lesson.tasks.predict.options]]
label = "it diverges"
when = { status = "diverged" }

[[lesson.tasks.predict.options]]
label = "something else"
otherwise = true
'''


def test_the_course_fields_and_predictions_load(tmp_path: Path) -> None:
    les = load_lesson(write_lesson(tmp_path / "99-course", COURSE_TOML))
    assert les.objectives == ["predict $\\omega_n$", "explain it"]
    assert "<math" in les.objectives_html[0]
    assert les.prerequisites == ["paper-sim1", "Lyapunov stability"]
    assert (les.minutes, les.level) == (15, "core")
    number, choice = les.task("final-time").predict, les.task("what-happens").predict
    assert number is not None and choice is not None
    assert (number.kind, number.metric, number.unit, number.rel_tol) == ("number", "t_end_like",
                                                                          "s", 0.1)
    assert les.task("final-time").reveal == "instructor"
    assert les.task("what-happens").reveal == "attempt"  # the default
    assert [o.label for o in choice.options] == ["it completes", "it diverges",
                                                 "something else"]
    assert choice.options[2].otherwise and len(choice.options[0].when) == 2
    assert [t.name for t in les.predict_tasks] == ["final-time", "what-happens"]
    d = les.to_dict()
    assert d["minutes"] == 15 and d["tasks"][2]["predict"]["kind"] == "number"


def test_the_fields_are_optional(tmp_path: Path) -> None:
    les = load_lesson(write_lesson(tmp_path / "99-plain", GOOD_TOML))
    assert (les.objectives, les.prerequisites, les.minutes, les.level) == ([], [], None, "")
    assert les.predict_tasks == []


def _predict(spec: str) -> str:
    return GOOD_TOML.replace('title = "run"', f'title = "run"\npredict = {spec}')


@pytest.mark.parametrize(("toml", "key"), [
    (GOOD_TOML.replace('summary = "s"', 'summary = "s"\nminutes = 0'), "lesson.minutes"),
    (GOOD_TOML.replace('summary = "s"', 'summary = "s"\nminutes = 12.5'), "lesson.minutes"),
    (GOOD_TOML.replace('summary = "s"', 'summary = "s"\nlevel = "easy"'), "lesson.level"),
    (GOOD_TOML.replace('summary = "s"', 'summary = "s"\nobjectives = "one"'),
     "lesson.objectives"),
    (GOOD_TOML.replace('summary = "s"', 'summary = "s"\nprerequisites = ["paper-sim"]'),
     "lesson.prerequisites[0]"),
    (GOOD_TOML.replace('summary = "s"', 'summary = "s"\nobjectives = ["$\\\\foo$"]'),
     "lesson.objectives[0]"),
    (GOOD_TOML.replace('summary = "s"', 'summary = "s"\ntext = "instructor.md"'),
     "lesson.text"),
    (GOOD_TOML.replace('title = "run"', 'title = "run"\nreveal = "never"'),
     "lesson.tasks[0].reveal"),
    (_predict('{ metric = "m" }'), "lesson.tasks[0].predict"),
    (_predict('{ metric = "m", check = "completes", rel_tol = 0.1 }'),
     "lesson.tasks[0].predict"),
    (_predict('{ check = "complete", abs_tol = 1.0 }'), "lesson.tasks[0].predict.check"),
    (_predict('{ metric = "m", rel_tol = 10 }'), "lesson.tasks[0].predict.rel_tol"),
    (_predict('{ metric = "m", abs_tol = -1 }'), "lesson.tasks[0].predict.abs_tol"),
    (_predict('{ metric = "m", abs_tol = 1, scale = 0 }'), "lesson.tasks[0].predict.scale"),
    (_predict('{ metric = "m", abs_tol = 1, units = "s" }'), "lesson.tasks[0].predict.units"),
    (_predict('{ metric = "m", abs_tol = 1, unit = 3 }'), "lesson.tasks[0].predict.unit"),
    (_predict("3.0"), "lesson.tasks[0].predict"),
    (_predict('{ options = [{ label = "a", when = { status = "completed" } }] }'),
     "lesson.tasks[0].predict.options"),
    (_predict('{ options = [{ label = "a" }, { label = "b", otherwise = true }] }'),
     "lesson.tasks[0].predict.options[0].when"),
    (_predict('{ options = [{ label = "a", otherwise = true }, '
              '{ label = "b", otherwise = true }] }'), "lesson.tasks[0].predict.options"),
    (_predict('{ options = [{ label = "a", when = { status = "done" } }, '
              '{ label = "b", otherwise = true }] }'),
     "lesson.tasks[0].predict.options[0].when.status"),
    (_predict('{ options = [{ label = "a", when = { metric = "x" } }, '
              '{ label = "b", otherwise = true }] }'), "lesson.tasks[0].predict.options[0].when"),
    (_predict('{ options = [{ label = "a", when = { metric = "x", passed = true } }, '
              '{ label = "b", otherwise = true }] }'),
     "lesson.tasks[0].predict.options[0].when.passed"),
    (_predict('{ options = [{ label = "a", when = [{ check = "nope", passed = true }] }, '
              '{ label = "b", otherwise = true }] }'),
     "lesson.tasks[0].predict.options[0].when[0].check"),
    (_predict('{ options = [{ label = "a", when = { check = "completes", min = 2, max = 1 } },'
              ' { label = "b", otherwise = true }] }'),
     "lesson.tasks[0].predict.options[0].when.max"),
    (_predict('{ options = [{ label = "A", when = { status = "completed" } }, '
              '{ label = "a", otherwise = true }] }'), "lesson.tasks[0].predict.options"),
    (_predict('{ options = [{ label = "a", when = { status = "completed", max = 1 } }, '
              '{ label = "b", otherwise = true }] }'),
     "lesson.tasks[0].predict.options[0].when.max"),
])
def test_a_malformed_course_field_or_prediction_is_refused(tmp_path: Path, toml: str,
                                                           key: str) -> None:
    path = write_lesson(tmp_path / "99-bad", toml)
    with pytest.raises(ConfigError) as err:
        load_lesson(path)
    assert err.value.key == key, str(err.value)
    assert err.value.file and Path(err.value.file).resolve() == path.resolve()
    assert "\n" not in str(err.value)


def test_a_lesson_cannot_require_itself(tmp_path: Path) -> None:
    toml = GOOD_TOML.replace('summary = "s"', 'summary = "s"\nprerequisites = ["selfish"]')
    with pytest.raises(ConfigError, match="its own prerequisite"):
        load_lesson(write_lesson(tmp_path / "99-selfish", toml))
