"""Errors that afe-lab reports to a user as one line, without a traceback."""

from __future__ import annotations


class AfeLabError(Exception):
    """Base class: the command line prints ``error: <message>`` and exits non-zero."""


class ConfigError(AfeLabError, ValueError):
    """A bad scenario, lesson, robot definition or override.

    The message names the key (dotted path) and, where there is one, the file.
    """

    def __init__(self, key: str, problem: str, file: str | None = None) -> None:
        self.key = key
        self.problem = problem
        self.file = file
        where = f"{file}: " if file else ""
        super().__init__(f"{where}{key}: {problem}")
