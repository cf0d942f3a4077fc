"""Tests for afe_lab.config.values: ``--set`` values and overrides parsed once, and the
results.csv cells that round-trip a value."""

from __future__ import annotations

import pytest

from afe_lab.config.values import (
    format_cell,
    parse_cell,
    parse_override,
    parse_value,
)
from afe_lab.errors import ConfigError


@pytest.mark.parametrize(("text", "value"), [
    ("1e-3", 1e-3), ("3", 3), ("[1, 2]", [1, 2]), ("true", True), ('"sine"', "sine"),
    ('{type = "step"}', {"type": "step"}), ("derived", "derived"),
])
def test_parse_value_is_toml_or_a_bare_word(text: str, value: object) -> None:
    assert parse_value(text) == value


def test_parse_override_strips_key_and_value() -> None:
    assert parse_override(" gains.K_F = 0.01 ") == ("gains.K_F", 0.01)
    assert parse_override("signals.force.x={type = \"step\"}") == (
        "signals.force.x", {"type": "step"})
    assert parse_override("robot=a=b") == ("robot", "a=b")


@pytest.mark.parametrize("text", ["nonsense", "=3", " =3", ""])
def test_parse_override_refuses_text_without_a_key(text: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_override(text)
    assert info.value.key == text
    assert "an override must be KEY=VALUE, e.g. gains.K_F=0.01" in str(info.value)


@pytest.mark.parametrize("value", [None, True, False, 3, 0.1, 1e-300, "derived", [1.0, 2.0],
                                   {"type": "step"}])
def test_cells_round_trip(value: object) -> None:
    assert parse_cell(format_cell(value)) == value
