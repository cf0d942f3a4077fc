"""Condition (12): the pure formula against a hand computation, and the three places that
use it (summary.json, the gain_condition metric, the lab's indicator) giving its numbers."""

from __future__ import annotations

import math

import pytest

from afe_lab import Simulation
from afe_lab.analysis.condition import (
    SUMMARY_KEYS,
    condition_12,
    gain_condition,
    scenario_gain_condition,
)
from afe_lab.analysis.run_metrics import gain_condition_metrics

# Simulation 1: Λ = 2.5 1/s, K_p = 150 N·s/m, Γ_F = 5e4 N/m, K_F = 4e-3 m/(N·s), and a
# wall of K_e = 1500 N/m, so Ξ̄ = 1/1500 m/N and Ξ̄Γ_F = 100/3.
SIM1 = {"K_p": 150.0, "Gamma_F": 5e4, "Lambda": 2.5, "K_F": 4e-3, "xi_max": 1.0 / 1500.0}
# By hand: (1 + 100/3)² = 10609/9 = 1178.8; (100/3)² Λ = 25000/9 = 2777.8;
# (1 − 100/3)² = 9409/9 = 1045.4; (100/3)² = 10000/9 = 1111.1.
PRINTED = 25000 / 9 / 4e-3        # max(1178.8, 2777.8) / K_F = 694 444.4
DERIVED = 2 * 25000 / 9 / 4e-3    # 2 max(1045.4, 2777.8) / K_F = 1 388 888.9
CORRECTED = 2 * 10000 / 9 / 4e-3  # 2 max(1045.4, 1111.1) / K_F = 555 555.6


def test_printed_form_for_simulation_1() -> None:
    c = condition_12(**SIM1)
    assert c["terms"]["(1 + Ξ̄Γ_F)²"] == pytest.approx(10609 / 9, rel=1e-12)
    assert c["terms"]["(Ξ̄Γ_F)²Λ"] == pytest.approx(25000 / 9, rel=1e-12)
    assert c["required"] == pytest.approx(PRINTED, rel=1e-12)
    assert c["required"] == pytest.approx(694444.44, rel=1e-8)
    # sufficient, not necessary: Simulation 1 misses it by more than three orders of
    # magnitude, and is stable
    assert c["satisfied"] is False and c["required"] / SIM1["K_p"] > 1e3


def test_derived_form_for_simulation_1() -> None:
    c = condition_12(**SIM1)
    assert c["required_derived"] == pytest.approx(DERIVED, rel=1e-12)
    assert c["required_derived"] == pytest.approx(1388888.89, rel=1e-8)


def test_corrected_form_for_simulation_1() -> None:
    c = condition_12(**SIM1)
    assert c["required_corrected"] == pytest.approx(CORRECTED, rel=1e-12)
    assert c["required_corrected"] == pytest.approx(555555.56, rel=1e-8)


def test_which_term_binds_and_when_it_holds() -> None:
    # a soft wall: (1 ± Ξ̄Γ_F)² binds; K_p above the printed bound satisfies it
    soft = condition_12(K_p=10.0, Gamma_F=1.0, Lambda=2.0, K_F=0.5, xi_max=1.0)
    assert soft["required"] == pytest.approx(max(4.0, 2.0) / 0.5)
    assert soft["required_derived"] == pytest.approx(2 * max(0.0, 2.0) / 0.5)
    assert soft["required_corrected"] == pytest.approx(2 * max(0.0, 1.0) / 0.5)
    assert soft["satisfied"] is True
    assert condition_12(K_p=8.0, Gamma_F=1.0, Lambda=2.0, K_F=0.5, xi_max=1.0)[
        "satisfied"] is False  # K_p equal to the bound is not enough


def test_no_force_gain_or_no_compliance() -> None:
    c = condition_12(**{**SIM1, "K_F": 0.0})
    assert c["required"] == c["required_derived"] == c["required_corrected"] == math.inf
    assert c["satisfied"] is False
    free = condition_12(**{**SIM1, "xi_max": math.nan})  # no wall or spring
    assert math.isnan(free["required"]) and free["satisfied"] is False


def test_the_simulation_the_metric_and_the_lab_agree() -> None:
    sim = Simulation("paper-sim1", {"sim.duration": 0.02})
    trace = sim.run()
    rows = gain_condition(sim)
    assert len(rows) == 1 and tuple(rows[0]) == SUMMARY_KEYS
    expected = condition_12(**SIM1)
    assert rows[0]["axis"] == "x"
    for key in SUMMARY_KEYS[1:]:
        assert rows[0][key] == pytest.approx(expected[key], rel=1e-12), key
    full = scenario_gain_condition(sim.scenario, sim.task_axes, sim.force_axes)[0]
    assert {k: full[k] for k in SUMMARY_KEYS} == rows[0]
    m = gain_condition_metrics(trace, sim.scenario)
    assert m["gain_condition_required_K_p"] == pytest.approx(PRINTED, rel=1e-12)
    assert m["gain_condition_required_derived_K_p"] == pytest.approx(DERIVED, rel=1e-12)
    assert m["gain_condition_required_corrected_K_p"] == pytest.approx(CORRECTED, rel=1e-12)
    assert m["gain_condition_margin"] == pytest.approx(150.0 / PRINTED, rel=1e-12)
    assert m["gain_condition_satisfied"] == 0.0
    from afe_lab.server.condition import gain_condition as lab_gain_condition

    assert lab_gain_condition(sim) == rows


def test_metric_without_a_force_axis_is_nan() -> None:
    sim = Simulation("paper-sim1", {"sim.duration": 0.02, "controller.force_axes": []})
    m = gain_condition_metrics(sim.run(), sim.scenario)
    assert all(math.isnan(v) for v in m.values())
    assert gain_condition(sim) == []
