"""docs/glossary.md: every gain of the schema is in it with the schema's unit, the units
the schema leaves blank are given (Γ_Ξ in m/N³), and every equation converts to MathML
(the glossary is written like a lesson text)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from afe_lab.config.schema import schema_field
from afe_lab.course.markdown import render_markdown, split_math

GLOSSARY = Path(__file__).resolve().parents[2] / "docs" / "glossary.md"

#: schema key → the symbol's LaTeX in the glossary's first column.
SYMBOLS = {
    "gains.Lambda": r"$\Lambda$", "gains.K_V": "$K_V$", "gains.K_p": "$K_p$",
    "gains.Gamma_phi": r"$\Gamma_\varphi$", "gains.Gamma_F": r"$\Gamma_F$",
    "gains.Gamma_Xi": r"$\Gamma_\Xi$", "gains.K_F": "$K_F$",
    "environment.stiffness": "$K_e$", "disturbances.flexibility.motor_inertia": "$I_m$",
    "controller.velocity_filter": r"$\omega_c$",
}
#: Units the schema does not state, as the glossary must give them.
UNITS = {"gains.Gamma_Xi": "m/N³", "gains.Gamma_phi": "/J"}


def _rows() -> dict[str, str]:
    rows = {}
    for line in GLOSSARY.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) >= 3:
            rows[cells[0]] = line
    return rows


@pytest.mark.parametrize("key", sorted(SYMBOLS))
def test_every_gain_is_there_with_its_unit(key: str) -> None:
    rows = _rows()
    symbol = SYMBOLS[key]
    row = next((r for first, r in rows.items() if first.startswith(symbol)), None)
    assert row is not None, f"{symbol} ({key}) is missing from {GLOSSARY}"
    unit = schema_field(key).unit or UNITS[key]
    assert unit in row, (key, unit, row)


def test_the_glossary_renders() -> None:
    text = GLOSSARY.read_text(encoding="utf-8")
    html = render_markdown(text)
    assert html.count("<math") == len(split_math(text)[1]) > 100
    assert not re.search(r"[\x00-\x09\x0b-\x1f\x7f]", text)
    assert "§9.4" in text and "§11.5" in text and "§11.6" in text
