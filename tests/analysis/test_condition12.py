"""Condition (12): the one re-derived bound against a hand computation, the printed (12)
beside it, and the three places that use it (summary.json, the gain_condition metric,
the lab's indicator) giving its numbers.

The algebra behind the bound is checked in tests/analysis/test_lyapunov_condition.py.
"""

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
# wall of K_e = 1500 N/m, so Ξ̄ = 1/1500 m/N and x = Ξ̄Γ_F = 100/3.
SIM1 = {"K_p": 150.0, "Gamma_F": 5e4, "Lambda": 2.5, "K_F": 4e-3, "xi_max": 1.0 / 1500.0}
# By hand: (1 − 100/3)² = 9409/9 = 1045.4; (100/3)² = 10000/9 = 1111.1;
# (1 + 100/3)² = 10609/9 = 1178.8; (100/3)² Λ = 25000/9 = 2777.8.
REQUIRED = (9409 / 9 + 10000 / 9) / (4 * 4e-3)  # 2156.6 / 0.016 = 134 784.7
PRINTED = 25000 / 9 / 4e-3                      # max(1178.8, 2777.8) / K_F = 694 444.4


def test_rederived_bound_for_simulation_1() -> None:
    c = condition_12(**SIM1)
    assert c["xg"] == pytest.approx(100 / 3, rel=1e-12)
    assert c["terms"]["(1 − Ξ̄Γ_F)²"] == pytest.approx(9409 / 9, rel=1e-12)
    assert c["terms"]["(Ξ̄Γ_F)²"] == pytest.approx(10000 / 9, rel=1e-12)
    assert c["required"] == pytest.approx(REQUIRED, rel=1e-12)
    assert c["required"] == pytest.approx(1.347847e5, rel=1e-6)
    assert c["required_derived"] == c["required"]  # the key earlier readers know
    # sufficient, not necessary: Simulation 1 misses it by almost three orders of
    # magnitude, and is stable
    assert c["satisfied"] is False and 800 < c["required"] / SIM1["K_p"] < 1000


def test_printed_bound_for_simulation_1() -> None:
    c = condition_12(**SIM1)
    assert c["terms_printed"]["(1 + Ξ̄Γ_F)²"] == pytest.approx(10609 / 9, rel=1e-12)
    assert c["terms_printed"]["(Ξ̄Γ_F)²Λ"] == pytest.approx(25000 / 9, rel=1e-12)
    assert c["required_printed"] == pytest.approx(PRINTED, rel=1e-12)
    assert c["satisfied_printed"] is False
    # the printed form is about five times the re-derived one here
    assert c["required_printed"] / c["required"] == pytest.approx(5.15, abs=0.01)


def test_the_bound_does_not_depend_on_lambda_and_the_printed_one_does() -> None:
    a = condition_12(**{**SIM1, "Lambda": 2.5})
    b = condition_12(**{**SIM1, "Lambda": 25.0})
    assert a["required"] == b["required"]
    assert b["required_printed"] == pytest.approx(10 * a["required_printed"], rel=1e-12)


def test_when_it_holds() -> None:
    # x = 0.2: (0.64 + 0.04) / (4 · 0.5) = 0.34; the printed max(1.44, 0.08)/0.5 = 2.88
    c = condition_12(K_p=1.0, Gamma_F=0.2, Lambda=2.0, K_F=0.5, xi_max=1.0)
    assert c["required"] == pytest.approx(0.34, rel=1e-12)
    assert c["required_printed"] == pytest.approx(2.88, rel=1e-12)
    assert c["satisfied"] is True and c["satisfied_printed"] is False
    at = condition_12(K_p=0.34, Gamma_F=0.2, Lambda=2.0, K_F=0.5, xi_max=1.0)
    assert at["required"] == pytest.approx(0.34)  # equal to the bound is not enough:
    assert condition_12(K_p=0.3399, Gamma_F=0.2, Lambda=2.0, K_F=0.5, xi_max=1.0)[
        "satisfied"] is False


def test_no_force_gain_or_no_compliance() -> None:
    c = condition_12(**{**SIM1, "K_F": 0.0})
    assert c["required"] == c["required_printed"] == math.inf
    assert c["satisfied"] is False and c["satisfied_printed"] is False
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
    assert m["gain_condition_required_K_p"] == pytest.approx(REQUIRED, rel=1e-12)
    assert m["gain_condition_margin"] == pytest.approx(150.0 / REQUIRED, rel=1e-12)
    assert m["gain_condition_satisfied"] == 0.0
    assert m["gain_condition_printed_K_p"] == pytest.approx(PRINTED, rel=1e-12)
    assert m["gain_condition_printed_margin"] == pytest.approx(150.0 / PRINTED, rel=1e-12)
    assert m["gain_condition_printed_satisfied"] == 0.0
    from afe_lab.server.condition import gain_condition as lab_gain_condition

    assert lab_gain_condition(sim) == rows


def test_a_live_gain_change_moves_the_rows() -> None:
    sim = Simulation("paper-sim1", {"sim.duration": 0.02})
    sim.apply({"gains.K_p": 2e5})  # above the re-derived bound, below the printed one
    row = gain_condition(sim)[0]
    assert row["satisfied"] is True and row["satisfied_printed"] is False


def test_metric_without_a_force_axis_is_nan() -> None:
    sim = Simulation("paper-sim1", {"sim.duration": 0.02, "controller.force_axes": []})
    m = gain_condition_metrics(sim.run(), sim.scenario)
    assert all(math.isnan(v) for v in m.values())
    assert gain_condition(sim) == []
