"""What the panel shows, headless: the controls, the plots' series and arrays, and the
gain condition (12) indicator."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab import Simulation
from afe_lab.server.condition import condition_html, gain_condition, sci
from afe_lab.server.controls import build_controls
from afe_lab.server.plots import plot_arrays, plot_specs
from afe_lab.server.session import LabSession

PAPER_SYMBOLS = ("Λ", "K_V", "K_p", "Γ_φ", "Γ_F", "Γ_Ξ", "K_F", "K_e")


def test_controls_carry_the_papers_symbols_and_k_e_is_logarithmic() -> None:
    sim = Simulation("paper-sim1")
    cs = build_controls(sim, ["phantom", "scara"])
    labels = " | ".join(cs.labels())
    for symbol in PAPER_SYMBOLS:
        assert symbol in labels, f"no control labelled {symbol!r}: {labels}"
    k_e = cs.by_name()["environment.stiffness:log"]
    assert k_e.kind == "log_slider" and (k_e.min, k_e.max) == (2.0, 5.0)
    assert k_e.to_value(2.0) == pytest.approx(100.0) and k_e.to_value(5.0) == pytest.approx(1e5)
    assert k_e.to_value(9.0) == pytest.approx(1e5)  # clamped to the range, never 1e9
    box = cs.by_name()["environment.stiffness"]
    assert box.kind == "number" and box.pair == k_e.name
    # every gain starts at the lesson's value, in readable display units
    for c in cs.controls:
        if c.target[0] == "key" and c.target[1].startswith("gains."):
            assert c.to_value(c.initial) == pytest.approx(sim.scenario.get(c.target[1]))
            assert 0.1 <= max(c.initial, c.step) < 1000
    with pytest.raises(ValueError):
        cs.by_name()["gains.K_F"].to_value(float("nan"))


def test_controls_follow_the_robot() -> None:
    sim = Simulation("paper-phantom")
    names = build_controls(sim).by_name()
    assert "signals.force.y:offset" in names  # the PHANToM regulates force along y
    assert {f"initial.phi_hat.phi{k}" for k in (1, 2, 3, 4)} <= set(names)
    assert "φ̂4" in names["initial.phi_hat.phi4"].label


def test_plot_specs_and_arrays() -> None:
    session = LabSession("paper-sim1")
    session.sim.step(3000)
    titles = [p.title for p in plot_specs(session.sim)]
    assert len(titles) == 5
    assert any("Force" in t for t in titles) and any("wall" in t for t in titles)
    assert any("Ξ̂" in t for t in titles) and any("Parameter" in t for t in titles)
    frame = session.frame()
    for spec in plot_specs(session.sim):
        arrays = plot_arrays(spec, frame, frame.wall)
        assert len(arrays) == len(spec.series) + 1
        assert len({len(a) for a in arrays}) == 1
        assert 2 <= len(arrays[0]) <= session.points + 2
        assert np.all(np.diff(arrays[0]) > 0)  # time runs forward
    assert frame.rows[-1, frame.columns["t"]] == pytest.approx(session.sim.trace.last()["t"])


def test_gain_condition_indicator() -> None:
    sim = Simulation("paper-sim1")
    rows = gain_condition(sim)
    assert rows[0]["axis"] == "x" and not rows[0]["satisfied"]
    assert "not satisfied" in condition_html(rows)
    sim.apply({"gains.K_p": 1e7})
    assert gain_condition(sim)[0]["satisfied"]
    assert "✓ satisfied" in condition_html(gain_condition(sim))


def test_condition_indicator_shows_derived_and_printed_bounds() -> None:
    """The label shows the re-derived bound (which decides the colour) and the printed
    one beside it: between the two (Sim 1: 1.35e5 and 6.94e5 N·s/m) they disagree."""
    sim = Simulation("paper-sim1", {"gains.K_p": 3.0e5})
    (row,) = gain_condition(sim)
    assert row["required"] < 3.0e5 < row["required_printed"]
    text = condition_html([row])
    assert "✓ satisfied" in text and "#1b7f3a" in text
    assert f"re-derived bound {sci(row['required'])} N·s/m" in text
    assert f"as printed in the paper: K_p ≤ {sci(row['required_printed'])} N·s/m " \
           "(not satisfied)" in text
    assert sci(row["required"]) != sci(row["required_printed"])
