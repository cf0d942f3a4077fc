"""Instructor notes (lessons/<nn>-<slug>/instructor.md): one per lesson, with
misconceptions, a worked solution for every task and discussion prompts; never read by
the student-facing loaders (catalog, path, the lesson's dict), only by
``load_instructor_notes``."""

from __future__ import annotations

import builtins
import json
import pathlib
import re
from pathlib import Path

import pytest

from afe_lab.course.catalog import list_lessons, load_lesson
from afe_lab.course.instructor import (
    grading_appendix,
    instructor_notes_html,
    instructor_notes_path,
    load_instructor_notes,
)
from afe_lab.course.markdown import split_math
from afe_lab.course.path import course_path
from afe_lab.errors import ConfigError
from lesson_runs import GOOD_TOML, NAMES, write_lesson

SECTIONS = ("## Misconceptions", "## Solutions", "## Discussion prompts")


@pytest.mark.parametrize("name", NAMES)
def test_every_lesson_has_notes_with_the_three_sections(name: str) -> None:
    notes = load_instructor_notes(name)
    for section in SECTIONS:
        assert section in notes, section
    assert notes.index(SECTIONS[0]) < notes.index(SECTIONS[1]) < notes.index(SECTIONS[2])


@pytest.mark.parametrize("name", NAMES)
def test_every_task_has_a_worked_solution(name: str) -> None:
    les = load_lesson(name, render=False)
    notes = load_instructor_notes(les)
    solutions = notes[notes.index("## Solutions"): notes.index("## Discussion prompts")]
    missing = [t.name for t in les.tasks if t.name not in solutions and t.title not in
               solutions]
    assert not missing, f"tasks without a solution in {instructor_notes_path(les)}: {missing}"


@pytest.mark.parametrize("name", NAMES)
def test_the_notes_render_and_hold_no_control_characters(name: str) -> None:
    notes = load_instructor_notes(name)
    assert not re.search(r"[\x00-\x09\x0b-\x1f\x7f]", notes)
    html = instructor_notes_html(name)
    assert html.count("<math") == len(split_math(notes + grading_appendix(
        load_lesson(name, render=False)))[1])


@pytest.mark.parametrize("name", ["gain-condition", "errata"])
def test_the_condition_12_material(name: str) -> None:
    """Lessons 11 and 13: the tight bound, its number for Simulation 1, the units of the
    printed second term and the gap in the proof."""
    notes = load_instructor_notes(name)
    assert "(1 - x)^2 + x^2" in notes and "4K_F" in notes
    assert "1.348" in notes
    assert "N/m" in notes and "N·s/m" in notes
    assert "gap" in notes and "whatever $K_p$" in notes


def test_the_students_loaders_never_read_the_notes(monkeypatch) -> None:
    read: list[str] = []
    real_open, real_read_text = builtins.open, pathlib.Path.read_text

    def spy_open(file, *args, **kwargs):
        read.append(str(file))
        return real_open(file, *args, **kwargs)

    def spy_read_text(self, *args, **kwargs):
        read.append(str(self))
        return real_read_text(self, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", spy_open)
    monkeypatch.setattr(pathlib.Path, "read_text", spy_read_text)
    for name in NAMES:
        json.dumps(load_lesson(name).to_dict())
    list_lessons()
    course_path().to_dict()
    assert read, "the spy saw no file"
    assert not [f for f in read if f.endswith("instructor.md")]
    load_instructor_notes("virtual-spring")  # the one explicit reader
    assert read[-1].endswith("instructor.md")


def test_a_lessons_notes_stay_out_of_its_dict(tmp_path: Path) -> None:
    path = write_lesson(tmp_path / "99-notes", GOOD_TOML)
    marker = "SOLUTION-ONLY-FOR-INSTRUCTORS-42"
    (path.parent / "instructor.md").write_text(f"# notes\n\n{marker}\n", encoding="utf-8")
    les = load_lesson(path)
    assert marker not in json.dumps(les.to_dict()) and marker not in les.html
    assert marker in load_instructor_notes(les)


def test_a_lesson_without_notes_is_one_error(tmp_path: Path) -> None:
    les = load_lesson(write_lesson(tmp_path / "99-none", GOOD_TOML))
    with pytest.raises(ConfigError) as err:
        load_instructor_notes(les)
    assert err.value.key == "instructor" and err.value.file.endswith("instructor.md")
