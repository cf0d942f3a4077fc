"""The course's recommended path (``lessons/course.toml``) in the lab's lesson picker:
the menu in the path's order, and one line under it saying where the open lesson sits
(its part, its step, its minutes and level, the next lesson).  Pure: no viser."""

from __future__ import annotations

import threading
from collections.abc import Sequence
from functools import lru_cache

from ..course.path import CoursePath, course_path
from ..errors import ConfigError

_shipped_lock = threading.Lock()


def shipped_path() -> CoursePath | None:
    """The shipped path, read once (None when the file is missing or invalid: the lab
    then shows its lessons in folder order, and ``afe-lab lessons`` says why).

    One thread reads it while the others wait: reading validates every shipped lesson
    (0.2 s), and a class opening the lab together asks for it from 30 threads at once."""
    with _shipped_lock:
        return _read_shipped_path()


@lru_cache(maxsize=1)
def _read_shipped_path() -> CoursePath | None:
    try:
        return course_path()
    except (ConfigError, OSError):
        return None


def course_order(names: Sequence[str], path: CoursePath | None = None) -> list[str]:
    """``names`` with the path's lessons first, in the path's order, then the others in
    their own order."""
    path = shipped_path() if path is None else path
    if path is None:
        return list(names)
    ranked = [n for n in path.lessons if n in names]
    return ranked + [n for n in names if n not in ranked]


def course_note(lesson: str, path: CoursePath | None = None) -> str | None:
    """One Markdown line: where ``lesson`` sits on the path (None if it is not on it)."""
    path = shipped_path() if path is None else path
    if path is None:
        return None
    order = path.lessons
    for part in path.parts:
        steps = [s for s in part.steps if s.kind == "lesson"]
        for i, step in enumerate(steps):
            if step.lesson != lesson:
                continue
            bits = [f"**{part.title}** — lesson {i + 1} of {len(steps)}"]
            if step.minutes:
                bits.append(f"{step.minutes} min")
            if step.level:
                bits.append(step.level)
            if step.mode != "hands-on":
                bits.append(step.mode)
            text = ", ".join(bits)
            k = order.index(lesson)
            if k + 1 < len(order):
                text += f". Next on the path: `{order[k + 1]}`"
            if step.note:
                text += f"  \n<small>{step.note}</small>"
            return text
    return None
