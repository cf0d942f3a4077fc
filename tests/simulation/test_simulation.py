"""The Simulation object: determinism, live changes, divergence, ring buffer, and the
compiled loop against an independent pinocchio + numpy implementation."""

from __future__ import annotations

import numpy as np
import pytest

import afe_lab
from afe_lab import ConfigError, Simulation
from reference_loop import ReferenceLoop


def test_compiled_loop_matches_an_independent_implementation():
    """1.5 s of Simulation 2 (contact and friction start at ~0.3 s) by both codes."""
    sim = Simulation("paper-sim2-friction", {"sim.duration": 1.5})
    ref = ReferenceLoop(sim).run(1.5, 1e-3)
    trace = sim.run()
    n = len(ref["t"])
    assert np.max(ref["f_x"]) > 5.0  # the run includes contact
    for column in ("f_x", "f_x_hat", "phi_m2_hat", "xi_x_hat", "x_des"):
        scale = max(np.max(np.abs(ref[column])), 1e-12)
        assert np.max(np.abs(trace[column][:n] - ref[column])) < 1e-8 * scale, column


def test_deterministic_and_chunk_independent_with_noise():
    over = {"sim.duration": 1.0, "disturbances.noise.enabled": True,
            "disturbances.noise.sigma": 1e-3, "disturbances.noise.seed": 7}
    a = Simulation("paper-sim1", over)
    a.run(chunk=1000)
    b = Simulation("paper-sim1", over)
    b.run(chunk=37)
    assert np.array_equal(a.trace.array(), b.trace.array())
    c = Simulation("paper-sim1", {**over, "disturbances.noise.seed": 8})
    c.run()
    assert not np.array_equal(a.trace.array(), c.trace.array())


def test_time_grid_and_final_row():
    sim = Simulation("paper-sim1", {"sim.duration": 0.5})
    trace = sim.run()
    assert sim.state.status == "completed"
    assert len(trace) == 501
    assert np.allclose(np.diff(trace.t), 1e-3)
    assert trace.t[-1] == pytest.approx(0.5)


def test_live_gain_change_keeps_state():
    sim = Simulation("paper-sim1", {"sim.duration": 4.0})
    sim.step(2000)
    x_before = sim.x.copy()
    assert sim.apply({"gains.K_F": 8e-3}) == "live"
    assert np.array_equal(sim.x, x_before) and sim.t == pytest.approx(2.0)
    assert sim.gains["K_F"][0] == 8e-3
    sim.run()
    # the same run with K_F changed from the start differs only after t = 2 s
    ref = Simulation("paper-sim1", {"sim.duration": 4.0})
    ref.run()
    t = sim.trace.t
    early, late = t < 2.0 - 1e-9, t > 2.5
    assert np.array_equal(sim.trace["f_x"][early], ref.trace["f_x"][early])
    assert not np.allclose(sim.trace["x_des"][late], ref.trace["x_des"][late])


def test_live_stiffness_change_and_bad_value():
    sim = Simulation("paper-sim1", {"sim.duration": 3.0})
    sim.step(1000)
    assert sim.apply({"environment.stiffness": 3000.0}) == "live"
    sim.step(10)
    assert sim.trace.last()["xi_x_true"] == pytest.approx(1 / 3000.0)
    with pytest.raises(ConfigError, match=r"environment\.stiffness"):
        sim.apply({"environment.stiffness": -5.0})
    assert sim.scenario.get("environment.stiffness") == 3000.0  # unchanged


def test_structural_change_resets():
    sim = Simulation("paper-sim1", {"sim.duration": 2.0})
    sim.step(500)
    assert sim.apply({"controller.estimate_axes": ["x"]}) == "reset"
    assert sim.t == 0.0 and sim.estimate_axes == [0]
    assert sim.apply({"initial.phi_hat": {"m2": 0.7}}) == "next-reset"
    sim.reset()
    assert sim.controller_state()["phi_hat"] == [0.7]


def test_divergence_is_reported_with_time_and_cause():
    sim = Simulation("paper-sim1", {"sim.duration": 5.0, "gains.K_V": 0.5, "gains.K_p": 0.1,
                                    "gains.Gamma_F": 5e6})
    trace = sim.run()
    assert sim.state.status == "diverged"
    assert sim.state.cause and sim.state.t_diverged < 5.0
    assert np.isfinite(trace.array()).all()
    assert trace.t[-1] <= sim.state.t_diverged


def test_a_blow_up_in_the_first_steps_suggests_a_smaller_step():
    # K_F = 0.1 diverges at dt = 1 ms within a few steps (the discrete force loop), and
    # completes at dt = 0.1 ms: the message must point at sim.dt, and only then.
    fast = Simulation("paper-sim1", {"sim.duration": 0.5, "gains.K_F": 0.1})
    fast.run()
    assert fast.state.status == "diverged"
    assert "sim.dt = 0.0001" in fast.state.message and "of the start" in fast.state.message
    fine = Simulation("paper-sim1", {"sim.duration": 0.5, "gains.K_F": 0.1, "sim.dt": 1e-4})
    fine.run()
    assert fine.state.status == "completed"
    # the printed sign of (10) runs away after seconds: a wrong law, not a coarse step
    late = Simulation("paper-sim1", {"sim.duration": 5.0, "controller.force_update": "printed"})
    late.run()
    assert late.state.status == "diverged" and late.state.t_diverged > 1.0
    assert "sim.dt" not in late.state.message


def test_ring_buffer_keeps_the_newest_rows():
    sim = Simulation("paper-sim1", {"sim.duration": 3.0}, ring_capacity=1000)
    sim.run()
    t = sim.trace.t
    assert len(t) == 1000 and np.all(np.diff(t) > 0)
    assert t[-1] == pytest.approx(3.0)
    full = Simulation("paper-sim1", {"sim.duration": 3.0})
    full.run()
    assert np.array_equal(sim.trace.array(), full.trace.array()[-1000:])


def test_sampled_control_is_close_to_continuous():
    a = afe_lab.run("paper-sim1", **{"sim.duration": 5.0})
    b = afe_lab.run("paper-sim1", **{"sim.duration": 5.0, "sim.control": "sampled"})
    w = a.t > 3.0
    assert np.max(np.abs(a["f_x"][w] - b["f_x"][w])) < 0.2
    assert not np.array_equal(a["f_x"], b["f_x"])


def test_flexible_joints_and_noise_still_track():
    trace = afe_lab.run("paper-sim1", **{
        "sim.duration": 6.0, "disturbances.flexibility.enabled": True,
        "disturbances.noise.enabled": True})
    assert trace.meta["status"] == "completed"
    w = trace.t > 4.0
    assert np.sqrt(np.mean((trace["f_x"][w] - trace["f_x_des"][w]) ** 2)) < 1.5
    assert np.sqrt(np.mean((trace["f_x_hat"][w] - trace["f_x"][w]) ** 2)) < 1.0


def test_estimate_only_in_force_direction_is_zero_elsewhere():
    trace = afe_lab.run("paper-sim2-friction", **{"sim.duration": 2.0,
                                                  "controller.estimate_axes": ["x"]})
    assert np.all(trace["f_y_hat"] == 0.0)
    assert np.max(np.abs(trace["f_y"])) > 0.5  # the friction is there, unestimated


def test_force_estimate_is_kept_nonnegative():
    trace = afe_lab.run("paper-sim1", **{"sim.duration": 2.0})
    assert np.min(trace["f_x_hat"]) >= 0.0


def test_observers_estimate_a_known_force_with_the_exact_model():
    trace = afe_lab.run("paper-sim1", **{
        "sim.duration": 2.0, "environment.type": "force", "controller.force_axes": [],
        "signals.applied.x": {"type": "step", "offset": 0.0, "amplitude": 1.0, "t0": 0.5},
        "signals.position.x": {"type": "constant", "value": 0.75},
        "signals.position.y": {"type": "constant", "value": 0.28},
        "observers.momentum.enabled": True, "observers.momentum.model": "exact",
        "observers.disturbance.enabled": True, "observers.disturbance.model": "exact"})
    w = trace.t > 1.5
    for col in ("f_x_hat", "f_x_hat_mob", "f_x_hat_dob"):
        assert np.allclose(trace[col][w], 1.0, atol=0.02), col
    assert np.allclose(trace["f_y_hat_mob"][w], 0.0, atol=0.02)
