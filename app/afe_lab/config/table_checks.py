"""The small checks every TOML table of the project's own formats needs (a lesson's
``[lesson]``, the course path, an exercise's ``exercise.toml``): a non-empty string, a
list of strings, an array of tables, no unknown key — each a ConfigError naming the key,
the file and what was wrong."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError

__all__ = ["refuse_unknown", "string_list", "string_value", "table_list"]


def string_value(value: Any, key: str, file: str, allow_empty: bool = False) -> str:
    """``value`` if it is a string (non-blank unless ``allow_empty``)."""
    if not isinstance(value, str) or (not allow_empty and not value.strip()):
        raise ConfigError(key, f"must be a non-empty string, got {value!r}", file)
    return value


def string_list(value: Any, key: str, file: str) -> list[str]:
    """``value`` if it is a list of non-empty strings."""
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(key, f"must be a list of strings, got {value!r}", file)
    return list(value)


def table_list(value: Any, key: str, file: str) -> list[dict[str, Any]]:
    """``value`` if it is an array of tables (``[[key]]``)."""
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(key, f"must be an array of tables [[{key}]]", file)
    return value


def refuse_unknown(table: Mapping[str, Any], allowed: set[str], key: str, file: str) -> None:
    """A ConfigError for the first key of ``table`` not in ``allowed`` (``key`` the
    table's own dotted key; empty at the top of a file)."""
    for name in table:
        if name not in allowed:
            raise ConfigError(f"{key}.{name}" if key else name,
                              f"unknown key; valid: {sorted(allowed)}", file)
