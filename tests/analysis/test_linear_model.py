"""Linear predictions (analysis.linear): the corrected (32)–(33), the linearised loop
against the simulator, the signs of the flexible joint (36)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import afe_lab
from afe_lab.analysis import linear
from lesson_runs import main_run


def test_linear_model_reduces_to_the_corrected_32_33() -> None:
    sim, _, _ = main_run("paper-afe-bandwidth")
    model = linear.linear_model(sim.scenario, sim.q0, kind="afe")
    true = afe_lab.RobotModel(sim.definition, phi={"m2": 0.8})
    M, J = true.mass_matrix(sim.q0), true.jacobian(sim.q0)
    alpha, beta = linear.afe_alpha_beta(M, J, np.full(2, 150.0), np.full(2, 150.0),
                                           np.full(2, 5e4))
    w = np.logspace(0, 3.5, 40)
    reduced = np.array([np.linalg.solve(-x * x * np.eye(2) + 1j * x * beta + alpha, alpha)[0, 0]
                        for x in w])
    assert np.allclose(model.frequency_response(w, "f_x", "f_x_hat"), reduced, atol=1e-9)
    # the printed α (without Γ_F) would be three orders of magnitude slower
    assert np.sqrt(np.linalg.eigvals(alpha / 5e4)).real.max() < 2.0


def test_linear_model_step_matches_the_simulation() -> None:
    sim, trace, _ = main_run("paper-afe-bandwidth")
    d = trace.as_dict()
    k = d["t"] >= 0.5
    model = linear.linear_model(sim.scenario, sim.q0, kind="afe")
    predicted = model.step_response(d["t"][k] - 0.5, "f_x", "f_x_hat")
    assert np.max(np.abs(predicted - d["f_x_hat"][k])) < 0.03  # a 1 N step, logged at 1 kHz


def test_flexible_joint_signs() -> None:
    m = np.array([[2.8, 0.26], [0.26, 0.8]])
    k, b = np.full(2, 1e4), np.full(2, 10.0)
    assert linear.flexible_joint_eigenvalues(m, k, b, np.ones(2), printed=True).real.max() > 50
    assert linear.flexible_joint_eigenvalues(m, k, b, np.ones(2), printed=False).real.max() < 0
    # one joint, link inertia 1, motor inertia 1: physical mode √(K(1/M + 1/I_m)) = √(2K)
    ev = linear.flexible_joint_eigenvalues(np.eye(1), np.array([100.0]), np.zeros(1),
                                              np.ones(1), printed=False)
    assert np.allclose(np.sort(ev.imag), [-math.sqrt(200.0), math.sqrt(200.0)])


def _printed_36_full(M: np.ndarray, K: np.ndarray, B: np.ndarray, I_m: np.ndarray) -> np.ndarray:
    """The state matrix of (36) exactly as printed, in (q, q_m, q̇, q̇_m) at rest, τ = 0:
    M q̈ + K(q − q_m) = 0 (no damper on the link side) and
    I_m q̈_m + B(q̇ − q̇_m) + K(q − q_m) = 0."""
    n = M.shape[0]
    minv, iinv = np.linalg.inv(M), np.diag(1.0 / I_m)
    k, b = np.diag(K), np.diag(B)
    A = np.zeros((4 * n, 4 * n))
    A[: 2 * n, 2 * n:] = np.eye(2 * n)
    A[2 * n: 3 * n, :n] = -minv @ k
    A[2 * n: 3 * n, n: 2 * n] = minv @ k
    A[3 * n:, :n] = -iinv @ k
    A[3 * n:, n: 2 * n] = iinv @ k
    A[3 * n:, 2 * n: 3 * n] = -iinv @ b
    A[3 * n:, 3 * n:] = iinv @ b
    return A


def test_printed_36_taken_literally_is_anti_damped_even_with_heavy_motors() -> None:
    sim = afe_lab.Simulation("paper-sim1", {"sim.duration": 1e-3})
    M = sim.true_model.mass_matrix(sim.q0)  # Simulation 1's starting pose
    K, B = np.full(2, 1e4), np.full(2, 10.0)
    for i_m in (1.0, 10.0):
        I_m = np.full(2, i_m)
        ev = linear.flexible_joint_eigenvalues(M, K, B, I_m, printed=True)
        full = np.linalg.eigvals(_printed_36_full(M, K, B, I_m))
        # the deflection's eigenvalues are the full model's non-zero ones
        nonzero = np.sort_complex(full[np.abs(full) > 1e-3])
        np.testing.assert_allclose(np.sort_complex(ev), nonzero, rtol=1e-8)
        physical = linear.flexible_joint_eigenvalues(M, K, B, I_m, printed=False)
        assert physical.real.max() < 0
    heavy = linear.flexible_joint_eigenvalues(M, K, B, np.full(2, 10.0), printed=True)
    # motors heavier than the links: no exponential instability, but anti-damped at
    # +B/(2 I_m) = +0.5 1/s
    assert heavy.real.max() == pytest.approx(0.5, abs=1e-9)
    light = linear.flexible_joint_eigenvalues(M, K, B, np.ones(2), printed=True)
    assert light.real.max() == pytest.approx(85.68, abs=0.01)
    undamped = linear.flexible_joint_eigenvalues(M, K, np.zeros(2), np.full(2, 10.0),
                                                 printed=True)
    assert abs(undamped.real).max() < 1e-9  # only then is the printed one not unstable


def test_flexible_linearisation_predicts_the_flexible_step() -> None:
    """With the joints of lesson paper-flex-noise the estimator and the force loop slow
    down, and the linearisation with (36) predicts by how much."""
    flex = {"disturbances.flexibility.enabled": True}
    afe = afe_lab.Simulation("paper-afe-bandwidth", flex)
    from afe_lab.analysis.summary import summarize

    m = summarize(afe, afe.run())["metrics"]
    assert 150 < m["afe_bandwidth_rad_s"] < 165  # rigid: 210
    assert m["afe_bandwidth_prediction_error"] < 0.01
    loop = afe_lab.Simulation("paper-force-bandwidth", {**flex, "environment.stiffness": 7000.0})
    m = summarize(loop, loop.run())["metrics"]
    assert 18.5 < m["force_loop_bandwidth_rad_s"] < 20  # rigid: 30
    assert m["force_loop_bandwidth_prediction_error"] < 0.01
    # to first order: the joint springs in series with the wall, seen by the motor encoders
    J = loop.true_model.jacobian(loop.q0)
    k_eff = linear.series_stiffness(7000.0, J, np.full(2, 1e4), 0)
    assert k_eff == pytest.approx(4244, rel=1e-3)
    ratio = m["force_loop_bandwidth_rad_s"] / (k_eff * 4e-3)
    assert 1.0 < ratio < 1.15  # as the rigid loop's 1.07 × K_e K_F


def test_viscous_friction_enters_the_linearisation() -> None:
    afe = afe_lab.Simulation("paper-afe-bandwidth", {"plant.friction.viscous": 3.0})
    from afe_lab.analysis.summary import summarize

    m = summarize(afe, afe.run())["metrics"]
    assert m["afe_bandwidth_prediction_error"] < 0.005
    rigid = linear.linear_model(afe.scenario.with_overrides({"plant.friction.viscous": 0.0}),
                                afe.q0, kind="afe").bandwidth("f_x", "f_x_hat")
    assert m["afe_bandwidth_predicted_rad_s"] < rigid - 1.0
