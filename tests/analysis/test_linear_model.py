"""Linear predictions (analysis.linear): the corrected (32)–(33), the linearised loop
against the simulator, the signs of the flexible joint (36)."""

from __future__ import annotations

import math

import numpy as np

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
