"""A setting's value as text and back: ``--set KEY=VALUE`` overrides (the value in TOML
syntax) and the cells of a sweep's results.csv."""

from __future__ import annotations

import contextlib
import json
import tomllib
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import ConfigError, shorten
from .toml_text import MAX_DEPTH, nesting_depth

#: The one message for an override that is not ``KEY=VALUE``.
OVERRIDE_HELP = "an override must be KEY=VALUE, e.g. gains.K_F=0.01"


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (``1e-3``, ``[1, 2]``, ``true``, ``"sine"``,
    ``{type = "step"}``), or a bare word taken as a string.  A value nested deeper than
    :data:`~afe_lab.config.toml_text.MAX_DEPTH` levels is a ConfigError."""
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except (RecursionError, MemoryError):
        raise ConfigError(shorten(text, 40), f"nested too deeply (at most {MAX_DEPTH} "
                          "levels)") from None
    if nesting_depth(value) > MAX_DEPTH:
        raise ConfigError(shorten(text, 40), f"nested too deeply (at most {MAX_DEPTH} "
                          "levels)")
    return value


def parse_override(text: str) -> tuple[str, Any]:
    """``"gains.K_F=0.01"`` → ``("gains.K_F", 0.01)``: the dotted key (stripped) and its
    value (:func:`parse_value`).  Text without ``=`` or with an empty key is a
    :class:`~afe_lab.errors.ConfigError` naming the text.  The key is not checked here
    (the scenario does that, naming the key)."""
    text = str(text)
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(text, OVERRIDE_HELP)
    return key.strip(), parse_value(value.strip())


def format_cell(value: Any) -> str:
    """A value as a results.csv cell: blank for None, ``true``/``false``, ``repr`` of a
    float (round-trips exactly), JSON for lists and tables."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int | str):
        return str(value)
    return json.dumps(value)


def parse_cell(text: str | None) -> Any:
    """A results.csv cell back to its value (the inverse of :func:`format_cell`)."""
    if text is None or text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if text[:1] in "[{":
        with contextlib.suppress(ValueError):
            return json.loads(text)
    return text


def point_id(point: Mapping[str, Any], keys: Sequence[str]) -> tuple[str, ...]:
    """A grid point's identity: its values of ``keys`` as results.csv cells."""
    return tuple(format_cell(point[k]) for k in keys)
