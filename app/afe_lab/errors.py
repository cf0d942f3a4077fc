"""Errors that afe-lab reports to a user as one line, without a traceback."""

from __future__ import annotations

import re
from typing import Any

#: the longest message a user is shown (a huge value is cut in the middle, not echoed whole)
MAX_MESSAGE_CHARS = 400


def shorten(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` on one line, at most ``limit`` characters (the middle replaced by "…")."""
    one_line = re.sub(r"[\r\n\t\v\f]+", " ", str(text))
    if len(one_line) <= limit:
        return one_line
    keep = max(limit - 1, 2) // 2
    return f"{one_line[:keep]}…{one_line[-keep:]}"


def short_repr(value: Any, limit: int = 80) -> str:
    """``repr(value)``, cut to ``limit`` characters (a value a user typed, echoed back)."""
    try:
        text = repr(value)
    except (RecursionError, MemoryError, ValueError):  # a structure too deep to print
        return f"<{type(value).__name__}>"
    return shorten(text, limit)


class AfeLabError(Exception):
    """Base class: the command line prints ``error: <message>`` and exits non-zero."""


class ConfigError(AfeLabError, ValueError):
    """A bad scenario, lesson, robot definition or override.

    The message names the key (dotted path) and, where there is one, the file; it is one
    line of at most :data:`MAX_MESSAGE_CHARS` characters.
    """

    def __init__(self, key: str, problem: str, file: str | None = None) -> None:
        self.key = shorten(key, 120)
        self.problem = shorten(problem)
        self.file = file
        where = f"{file}: " if file else ""
        super().__init__(f"{where}{self.key}: {self.problem}")
