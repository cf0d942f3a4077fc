"""The instructor's notes of a lesson: ``lessons/<nn>-<slug>/instructor.md`` beside the
lesson (misconceptions, worked solutions, discussion prompts).

Never shown to students: :func:`~afe_lab.course.catalog.load_lesson` does not read the
file and the lesson's ``to_dict`` holds nothing of it; only an explicit
:func:`load_instructor_notes` does (``afe-lab lessons --instructor NAME``, the class
view).  :func:`grading_appendix` adds, from the lesson file itself, how each predict
task is graded.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from .catalog import load_lesson
from .lesson import INSTRUCTOR_NOTES, Lesson
from .markdown import render_markdown


def instructor_notes_path(lesson: Lesson) -> Path:
    """Where a lesson's instructor notes are (the file may be missing)."""
    return lesson.folder / INSTRUCTOR_NOTES


def load_instructor_notes(lesson: Lesson | str | Path) -> str:
    """The instructor notes (Markdown) of a lesson, or of a lesson by name or path.

    ConfigError when the lesson has none."""
    les = lesson if isinstance(lesson, Lesson) else load_lesson(lesson, render=False)
    path = instructor_notes_path(les)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("instructor", f"lesson {les.name!r} has no instructor notes "
                          f"({INSTRUCTOR_NOTES} beside its lesson.toml)", str(path)) from None
    except OSError as exc:
        raise ConfigError("instructor", f"cannot read: {exc.strerror}", str(path)) from None


def grading_appendix(lesson: Lesson) -> str:
    """How the lesson's predict tasks are graded, in Markdown, from the lesson file."""
    lines = []
    for task in lesson.predict_tasks:
        pred = task.predict
        if pred is None:
            continue
        lines.append(f"* **{task.name}** ({task.title}; answer shown: {task.reveal}"
                     f"{'; run with its preset' if task.preset else ''}):")
        if pred.kind == "number":
            lines.append(f"  a number in {pred.unit or 'no unit'}, against {pred.source}"
                         f"{f' × {pred.scale:g}' if pred.scale != 1 else ''}, right within "
                         f"{pred.tolerance_text()}.")
        else:
            for i, option in enumerate(pred.options):
                cond = "no other option holds" if option.otherwise else " and ".join(
                    c.describe() for c in option.when)
                lines.append(f"  ({pred.option_key(i)}) {option.label} — when {cond}")
    if not lines:
        return ""
    return "\n## How the predict tasks are graded (from lesson.toml)\n\n" + "\n".join(
        lines) + "\n"


def instructor_notes_html(lesson: Lesson | str | Path) -> str:
    """The notes and the grading appendix as HTML with MathML (for the class view)."""
    les = lesson if isinstance(lesson, Lesson) else load_lesson(lesson, render=False)
    try:
        return render_markdown(load_instructor_notes(les) + grading_appendix(les))
    except ValueError as exc:
        raise ConfigError("instructor", str(exc), str(instructor_notes_path(les))) from None
