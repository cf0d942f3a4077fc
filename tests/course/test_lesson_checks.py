"""Checks that notice their mechanism (issue 14): every paper lesson carries a preset that
removes what it teaches and fails the checks that look for it, its limits sit within
about three times the measured values (or say why not), and the texts' numbers are the
runs' — Simulation 3's slow compliance estimate, the two readings of Fig. 9's garbled
"Γ_Ξ = 2.5×10⁴", the PHANToM's Γ_φ order."""

from __future__ import annotations

import numpy as np
import pytest

from lesson_runs import PAPER, failed, lesson, main_run, preset_sim

#: lesson → its "mechanism removed" presets (each must fail the checks it names).
MECHANISM_REMOVED = {
    "paper-sim1": ["no-parameter-adaptation", "no-compliance-adaptation"],
    "paper-sim2-friction": ["no-friction", "x-only"],
    "paper-sim3-stiff": ["soft-wall", "no-compliance-adaptation"],
    "paper-flex-noise": ["rigid-noise-free"],
    "paper-afe-bandwidth": ["slow-estimator"],
    "paper-force-bandwidth": ["slow-estimator"],
    "paper-singular": ["avoid-singularity"],
    "paper-phantom": ["no-parameter-adaptation"],
}

#: Checks whose limit is not within ~3× of the run's value, and why (the check's
#: description says it too).
LIMIT_REASONS = {
    ("paper-sim2-friction", "friction seen by the AFE"):
        "a minimum between the frictionless 0.18 N and the 1.54 N measured",
    ("paper-afe-bandwidth", "paper's bandwidth"): "a band of ±15 % about the paper's value",
    ("paper-afe-bandwidth", "DC gain 1"): "a band of ±2 % about 1",
    ("paper-force-bandwidth", "paper's bandwidth (1500 N/m)"): "±15 % about the paper's value",
    ("paper-force-bandwidth", "bandwidth ≈ K_e K_F"): "±20 % about the first-order estimate",
    ("paper-force-bandwidth", "no overshoot"): "a first-order loop: none; the 7000 N/m "
                                               "preset reaches 0.75 %",
    ("paper-force-bandwidth", "stable"): "a sign",
    ("paper-force-bandwidth", "prediction agrees"): "0.1 %, the 7000 N/m preset's 0.02 %",
    ("paper-force-bandwidth", "settles"): "5 mN, the 7000 N/m preset's 0.5 mN",
    ("paper-sim3-stiff", "compliance without overshoot"): "overshoot means above Ξ; the "
                                                         "peak is 0.65 Ξ",
    ("paper-sim3-stiff", "compliance converging"): "a band that the 60 s run (0.87) meets",
    ("paper-phantom", "joint 1 within the motor's peak torque"): "the device's limit",
    ("paper-phantom", "joint 2 within the motor's peak torque"): "the device's limit",
}


def test_every_paper_lesson_has_a_mechanism_removed_preset() -> None:
    assert set(MECHANISM_REMOVED) == set(PAPER) | {"paper-phantom"}
    for name, presets in MECHANISM_REMOVED.items():
        les = lesson(name)
        for preset in presets:
            task = les.task(preset)
            assert task.kind == "preset" and task.fails, (name, preset)
        assert any(les.task(p).title.startswith("mechanism removed") for p in presets), name


@pytest.mark.parametrize(("name", "preset"),
                         [(n, p) for n, ps in MECHANISM_REMOVED.items() for p in ps],
                         ids=lambda v: v)
def test_removing_the_mechanism_fails_the_checks_that_look_for_it(name: str,
                                                                  preset: str) -> None:
    task = lesson(name).task(preset)
    _, _, summary = preset_sim(name, preset)
    assert set(task.fails) <= failed(summary), (summary["checks"])
    _, _, main = main_run(name)
    assert not failed(main)  # ... and they pass as shipped


@pytest.mark.parametrize("name", sorted(MECHANISM_REMOVED))
def test_limits_sit_within_three_times_the_measured_values(name: str) -> None:
    _, _, summary = main_run(name)
    for check in summary["checks"]:
        key = (name, check["name"])
        if check["name"] == "completes" or key in LIMIT_REASONS:
            continue
        value, limit = abs(check["value"]), check["limit"]
        assert not isinstance(limit, dict), key
        ratio = max(value, abs(limit)) / max(min(value, abs(limit)), 1e-300)
        assert ratio < 3.6, (key, value, limit)
    for (lname, cname) in LIMIT_REASONS:
        if lname == name:
            assert cname in {c["name"] for c in summary["checks"]}, cname


def test_simulation_3_compliance_is_slow_and_not_monotonic() -> None:
    """Ξ̂/Ξ peaks at 0.65 at 0.52 s, falls to 0.15 by 1 s, then climbs: 0.48 at 20 s,
    0.87 at 60 s (the preset "a minute")."""
    _, trace, _ = preset_sim("paper-sim3-stiff", "a-minute")
    t, r = trace["t"], trace["xi_x_hat"] / trace["xi_x_true"]

    def at(time: float) -> float:
        return float(r[np.searchsorted(t, time)])

    k = int(np.argmax(np.where(t < 2.0, r, -np.inf)))  # the start-up peak
    assert r[k] == pytest.approx(0.65, abs=0.01) and t[k] == pytest.approx(0.52, abs=0.02)
    assert at(1.0) == pytest.approx(0.15, abs=0.01)
    assert at(20.0) == pytest.approx(0.48, abs=0.01)
    assert at(60.0) == pytest.approx(0.87, abs=0.01)
    assert np.all(np.diff([at(s) for s in range(2, 61)]) > 0)  # after the dip: second by
    # second it rises
    assert r.max() < 1.0


def test_both_readings_of_the_garbled_gamma() -> None:
    """Fig. 9's "Γ_Ξ = 2.5×10⁴": as printed it diverges; Γ_Ξ = 2.5e-6 (the lesson) and
    Γ_F = 2.5e4 (the estimator's gain) both pass, the second half as noisy."""
    _, _, printed = preset_sim("paper-flex-noise", "printed-gamma-xi")
    assert printed["status"] == "diverged" and printed["t_end"] < 0.01
    _, _, xi = main_run("paper-flex-noise")
    _, _, gf = preset_sim("paper-flex-noise", "other-reading")
    assert not failed(xi) and not failed(gf)
    ratio = gf["metrics"]["estimate_noise_rms"] / xi["metrics"]["estimate_noise_rms"]
    assert 0.4 < ratio < 0.6


def test_phantom_gamma_phi_is_read_in_the_printed_order_of_phi0() -> None:
    sim, _, _ = main_run("paper-phantom")
    # φ(0) printed [φ1, φ3, φ2, −φ4]; Γ_φ printed [1e-3, 1e-3, 1e-2, 1e-2] in that order
    np.testing.assert_array_equal(sim.gains["Gamma_phi"], [1e-3, 1e-2, 1e-3, 1e-2])
    _, _, other = preset_sim("paper-phantom", "gamma-phi-as-printed")
    assert not failed(other)
