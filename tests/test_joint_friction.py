"""Joint friction B(q̇) = B_v q̇ + B_c sgn(q̇) of eqs. (1), (5): in the plant, and in the
controller's model as known or adapted coefficients.

* the plant's acceleration with friction against a numpy + pinocchio evaluation,
  sgn(0) = 0 included;
* the controller's torque and parameter rates against a numpy evaluation of (7) and
  (9) with B's regressor columns;
* the whole loop against the independent implementation of tests/reference_loop.py;
* zero by default: no column, no state, the plant and the controller untouched;
* what it does: uncompensated friction spoils Simulation 1, its exact model restores it.
"""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab import ConfigError, Simulation
from afe_lab.loop.controller import control_law_into
from afe_lab.loop.layout import scratch_size
from afe_lab.loop.plant import plant_rhs
from afe_lab.model import kinematics
from reference_loop import ReferenceLoop

FRICTION = {"plant.friction.viscous": [2.0, 1.5], "plant.friction.coulomb": [1.0, 0.5]}


def _controller_outputs(sim: Simulation, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(τ, dz/dt) of the compiled control law at the simulation's initial state with
    the measured velocity ``qd``."""
    lay = sim.layout
    q = sim.q0
    frames = kinematics.tool_frames(sim.rb, sim.nominal_model.coupling @ q)
    z = sim.x[lay.n_plant:lay.n_plant + lay.n_ctrl].copy()
    tau, dz = np.zeros(lay.n), np.zeros(lay.n_ctrl)
    p_des, fd = np.zeros(lay.m), np.zeros(lay.n_force)
    scratch = np.empty(scratch_size(sim.rb, sim.ct.slotine_li_parameters.shape[0],
                                    kinematics.frames_size(sim.rb)))
    control_law_into(0.0, q, qd, z, sim.rb, lay, sim.ct, frames, scratch, tau, dz, p_des, fd)
    return tau, dz


def test_default_has_no_friction_anywhere() -> None:
    sim = Simulation("paper-sim1", {"sim.duration": 0.01})
    assert sim.pl.friction is False
    assert not sim.ct.friction_known and sim.ct.friction_columns.shape == (0, 2)
    assert sim.friction_names == [] and sim.n_phi == 1
    assert not any("viscous" in c or "coulomb" in c for c in sim.columns)


def test_plant_acceleration_with_friction_against_numpy() -> None:
    sim = Simulation("paper-sim1", {**FRICTION, "sim.duration": 0.01})
    model = sim.true_model
    q = sim.q0
    tau = np.array([3.0, -1.0])
    frames = kinematics.tool_frames(sim.rb, model.coupling @ q)
    for qd in (np.array([0.4, -0.3]), np.array([-0.2, 0.0])):  # joint 2 at rest: sgn 0
        x = np.concatenate([q, qd])
        dx, force, _ = plant_rhs(0.0, x, tau, sim.rb, sim.pl, sim.env, frames, False)
        friction = np.array([2.0, 1.5]) * qd + np.array([1.0, 0.5]) * np.sign(qd)
        expected = np.linalg.solve(model.mass_matrix(q), tau - model.nonlinear_effects(q, qd)
                                   - model.jacobian(q).T @ force - friction)
        np.testing.assert_allclose(dx[2:], expected, rtol=1e-10, atol=1e-12)


def test_known_friction_adds_its_torque_and_nothing_else() -> None:
    qd = np.array([0.3, -0.2])
    none = Simulation("paper-sim1", {**FRICTION, "sim.duration": 0.01})
    known = Simulation("paper-sim1", {**FRICTION, "sim.duration": 0.01,
                                      "controller.friction.model": "known",
                                      "controller.friction.viscous": [1.8, 1.2],
                                      "controller.friction.coulomb": [0.9, 0.7]})
    tau0, dz0 = _controller_outputs(none, qd)
    tau1, dz1 = _controller_outputs(known, qd)
    b_hat = np.array([1.8, 1.2]) * qd + np.array([0.9, 0.7]) * np.sign(qd)
    np.testing.assert_allclose(tau1 - tau0, b_hat, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(dz1, dz0)


def test_adapted_friction_is_in_the_regressor_of_7_and_9() -> None:
    # the joint reference of Fig. 11: S = q̇_d + Λ(q_d − q) − q̇ is easy to write down
    over = {**FRICTION, "sim.duration": 0.01, "controller.friction.model": "adapted",
            "controller.friction.viscous": [0.5, 0.25], "controller.friction.coulomb": [0.2, 0.1],
            "gains.Gamma_friction": [10.0, 20.0, 30.0, 40.0]}
    adapted = Simulation("paper-singular", over)
    plain = Simulation("paper-singular", {**FRICTION, "sim.duration": 0.01})
    assert adapted.friction_names == ["viscous_1", "viscous_2", "coulomb_1", "coulomb_2"]
    qd = np.array([0.3, 0.0])  # joint 2 at rest: its Coulomb column is 0
    tau1, dz1 = _controller_outputs(adapted, qd)
    tau0, dz0 = _controller_outputs(plain, qd)
    y_b = np.array([[qd[0], 0.0, np.sign(qd[0]), 0.0], [0.0, qd[1], 0.0, np.sign(qd[1])]])
    phi_b = np.array([0.5, 0.25, 0.2, 0.1])
    np.testing.assert_allclose(tau1 - tau0, y_b @ phi_b, rtol=1e-12, atol=1e-12)
    # dφ̂_B/dt = Γ Y_Bᵀ S with the joint reference's S at t = 0
    lam = adapted.gains["Lambda"]
    q_d, qd_d = [], []
    for spec in adapted.scenario.get("signals.joints"):
        q_d.append(spec["offset"] + spec["amplitude"])  # cos 0 = 1
        qd_d.append(0.0)
    s = np.array(qd_d) + lam * (np.array(q_d) - adapted.q0) - qd
    lay = adapted.layout
    rates = dz1[lay.phi_hat + 1:lay.phi_hat + 5]
    np.testing.assert_allclose(rates, np.array([10.0, 20.0, 30.0, 40.0]) * (y_b.T @ s),
                               rtol=1e-10, atol=1e-14)
    # the inertial parameter's rate is unchanged by the friction columns
    assert dz1[lay.phi_hat] == pytest.approx(dz0[lay.phi_hat], rel=1e-12)


def test_whole_loop_against_the_independent_implementation() -> None:
    over = {**FRICTION, "sim.duration": 1.0, "controller.friction.model": "adapted",
            "gains.Gamma_friction": 50.0, "controller.friction.viscous": 1.0}
    sim = Simulation("paper-sim2-friction", over)
    ref = ReferenceLoop(sim).run(1.0, 1e-3)
    trace = sim.run()
    n = len(ref["t"])
    for column in ("f_x", "f_x_hat", "phi_m2_hat", "phi_viscous_1_hat", "phi_coulomb_2_hat"):
        scale = max(np.max(np.abs(ref[column])), 1e-12)
        assert np.max(np.abs(trace[column][:n] - ref[column])) < 1e-8 * scale, column
    # the log shows the truth beside each estimate
    assert np.all(trace["phi_viscous_2_true"] == 1.5)
    assert np.all(trace["phi_coulomb_1_true"] == 1.0)
    assert abs(trace["phi_coulomb_2_hat"][-1]) > 1e-3  # it did adapt


def test_uncompensated_friction_spoils_simulation_1_and_its_model_restores_it() -> None:
    plain = Simulation("paper-sim1").run()
    with_friction = Simulation("paper-sim1", FRICTION).run()
    known = Simulation("paper-sim1", {**FRICTION, "controller.friction.model": "known",
                                      "controller.friction.viscous": [2.0, 1.5],
                                      "controller.friction.coulomb": [1.0, 0.5]}).run()

    def force_error(tr) -> float:
        k = tr["t"] >= 15.0
        return float(np.max(np.abs(tr["f_x"][k] - tr["f_x_des"][k])))

    assert force_error(plain) < 0.15
    assert force_error(with_friction) > 1.0  # the AFE lumps the joint friction into F̂
    assert force_error(known) == pytest.approx(force_error(plain), rel=1e-6)


def test_bad_friction_settings_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"plant\.friction\.viscous"):
        Simulation("paper-sim1", {"plant.friction.viscous": -1.0})
    with pytest.raises(ConfigError, match=r"gains\.Gamma_friction"):
        Simulation("paper-sim1", {"controller.friction.model": "adapted",
                                  "gains.Gamma_friction": [1.0, 2.0]})
