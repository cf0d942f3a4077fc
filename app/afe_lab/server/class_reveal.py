"""The instructor reveals a task's answer to the whole class (issue 16: answers "that the
instructor can reveal (class view)"): ``reveal.json`` in the launch's board folder
(:mod:`.class_board`) holds, per lesson, the names of the tasks whose answers the
instructor revealed; every lab process's board adds them, each second, to the
``LessonProgress.revealed`` of its students (:mod:`.course_progress`), so a student who
opens the lesson later sees them too.  Values from the instructor's browser are checked
against the catalog: a lesson of the lab's menu and a task of that lesson with an answer.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ..course.grading import answer_revealed
from ..errors import ConfigError, short_repr

REVEAL_FILE = "reveal.json"
#: the menu entry that reveals every answer of the lesson at once
ALL_ANSWERS = "(every answer of the lesson)"


def answer_tasks(menu: Any, lesson: str) -> list[tuple[str, str]]:
    """``(name, title)`` of the tasks of ``lesson`` (a name of the lab's menu) that have
    an answer."""
    from ..course.catalog import load_lesson

    path = menu.paths.get(lesson) if isinstance(lesson, str) else None
    if path is None:
        return []
    try:
        return [(t.name, t.title) for t in load_lesson(path, render=False).tasks
                if t.answer.strip()]
    except ConfigError:
        return []


def checked_reveal(menu: Any, lesson: Any, title: Any) -> tuple[str, list[str]]:
    """``(lesson, task names)`` for a reveal the instructor's browser asked for (a task
    title, or :data:`ALL_ANSWERS`), else ConfigError naming the valid values."""
    if not isinstance(lesson, str) or lesson not in menu.paths:
        raise ConfigError("lesson", f"no lesson {short_repr(lesson, 60)}; lessons: "
                          f"{menu.names}")
    tasks = answer_tasks(menu, lesson)
    if title == ALL_ANSWERS:
        return lesson, [name for name, _ in tasks]
    names = [name for name, t in tasks if t == title]
    if not isinstance(title, str) or not names:
        raise ConfigError("task", f"lesson {lesson!r} has no task with an answer titled "
                          f"{short_repr(title, 60)}; tasks: {[t for _, t in tasks]}")
    return lesson, names


def read_reveals(folder: Path) -> dict[str, set[str]]:
    """The answers revealed so far: lesson name → task names (empty if none or unreadable)."""
    try:
        data = json.loads((Path(folder) / REVEAL_FILE).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {str(k): {str(n) for n in v} for k, v in data.items() if isinstance(v, list)}


def add_reveal(folder: Path, lesson: str, names: list[str]) -> dict[str, set[str]]:
    """Add ``names`` of ``lesson`` to the revealed answers (already checked); the whole
    table after it."""
    table = read_reveals(folder)
    table.setdefault(lesson, set()).update(names)
    path = Path(folder) / REVEAL_FILE
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({k: sorted(v) for k, v in table.items()}))
    os.replace(tmp, path)
    return table


def apply_reveals(table: dict[str, set[str]], sessions: list[Any]) -> int:
    """Give every session's progress through a lesson of ``table`` its revealed answers
    (a graded prediction's answer appears at once); the number of progresses changed."""
    changed = 0
    for session in sessions:
        store = getattr(session, "course", None) or {}
        for lesson, names in table.items():
            progress = store.get(lesson)
            if progress is None or names <= progress.revealed:
                continue
            with progress.lock:
                progress.revealed |= names
                for name, grade in progress.grades.items():
                    grade["revealed"] = answer_revealed(progress.lesson.task(name), True,
                                                        progress.revealed)
                progress.version += 1
            changed += 1
    return changed
