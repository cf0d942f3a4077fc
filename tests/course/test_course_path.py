"""The recommended path through the lessons (lessons/course.toml): the shipped path is
valid and complete, its parts are what the course plans (pre-lab, a two-hour lab,
homework, advanced), and a malformed course file is refused naming the file and key."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from afe_lab.course.path import course_path
from afe_lab.errors import ConfigError
from lesson_runs import NAMES


def test_the_shipped_path_names_every_lesson_once() -> None:
    path = course_path()
    assert sorted(path.lessons) == sorted(NAMES)
    assert len(path.lessons) == len(set(path.lessons)) and path.unlisted == []
    assert [p.name for p in path.parts] == ["pre-lab", "lab", "homework", "advanced"]


def test_the_lab_is_two_hours_in_the_planned_order() -> None:
    path = course_path()
    lab = next(p for p in path.parts if p.name == "lab")
    assert lab.lessons == ["paper-sim1", "paper-afe-bandwidth", "paper-force-bandwidth",
                           "excitation", "estimators", "gain-condition"]
    assert 100 <= lab.minutes <= 130
    assert lab.steps[-1].mode == "discussion"
    pre = next(p for p in path.parts if p.name == "pre-lab")
    assert pre.lessons == ["virtual-spring"]
    assert [s.kind for s in pre.steps].count("activity") == 2
    assert any("(10)" in s.title for s in pre.steps if s.kind == "activity")
    assert path.part_of("errata") == "advanced" and path.part_of("nope") is None


def test_every_step_shows_what_the_picker_needs() -> None:
    d = course_path().to_dict()
    json.dumps(d)
    for part in d["parts"]:
        assert part["minutes"] == sum(s["minutes"] or 0 for s in part["steps"])
        for step in part["steps"]:
            assert step["title"] and step["minutes"], step
            if step["kind"] == "lesson":
                assert step["level"] in ("introductory", "core", "advanced")
                assert step["robot"] and step["summary"] and step["objectives"]


GOOD = """
title = "c"
[[parts]]
name = "lab"
[[parts.steps]]
lesson = "paper-sim1"
[[parts.steps]]
activity = "derive (10)"
minutes = 5
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "course.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_small_course_file(tmp_path: Path) -> None:
    path = course_path(_write(tmp_path, GOOD))
    assert path.lessons == ["paper-sim1"] and "errata" in path.unlisted
    assert path.parts[0].steps[0].minutes == 20  # the lesson's own minutes
    assert path.parts[0].minutes == 25


@pytest.mark.parametrize(("edit", "key"), [
    (lambda s: s.replace('lesson = "paper-sim1"', 'lesson = "paper-sim"'),
     "parts[0].steps[0].lesson"),
    (lambda s: s + '[[parts.steps]]\nlesson = "paper-sim1"\n', "parts[0].steps[2].lesson"),
    (lambda s: s.replace('lesson = "paper-sim1"', 'lesson = "paper-sim1"\nactivity = "x"'),
     "parts[0].steps[0]"),
    (lambda s: s.replace("minutes = 5", "minutes = -5"), "parts[0].steps[1].minutes"),
    (lambda s: s.replace("minutes = 5", 'minutes = 5\nmode = "lecture"'),
     "parts[0].steps[1].mode"),
    (lambda s: s.replace('name = "lab"', 'name = "Lab 1"'), "parts[0].name"),
    (lambda s: s.replace('title = "c"', 'title = "c"\nauthor = "x"'), "author"),
    (lambda s: s.replace("minutes = 5", "minutes = 5\nlength = 3"), "parts[0].steps[1].length"),
    (lambda s: s + '[[parts]]\nname = "lab"\n[[parts.steps]]\nactivity = "y"\n',
     "parts[1].name"),
    (lambda s: s + '[[parts]]\nname = "empty"\n', "parts[1].steps"),
    (lambda s: 'title = "c"\n', "parts"),
    (lambda s: s.replace("[[parts]]", "[[parts"), "toml"),
])
def test_a_malformed_course_file_is_refused(tmp_path: Path, edit, key: str) -> None:
    path = _write(tmp_path, edit(GOOD))
    with pytest.raises(ConfigError) as err:
        course_path(path)
    assert err.value.key == key, str(err.value)
    assert err.value.file == str(path) and "\n" not in str(err.value)
