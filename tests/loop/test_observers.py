"""The comparison observers (loop/observers.py) against numpy with M, C, g from pinocchio
(RobotModel with the observer's own inertial parameters), at reproducible random states:

* momentum observer: dI/dt = τ + Cᵀ(q, q̇) q̇ − g + r,  r = K_O (M q̇ − I),  F̂ = −J⁻ᵀ r;
* disturbance observer: ż = −L z + L (C q̇ + g − τ − p),  L = γ M̄ M⁻¹,  p = γ M̄ q̇,
  d̂ = z + p,  F̂ = −J⁻ᵀ d̂.

The SCARA of lesson "estimators" (both observers, φ̂(0) models) and variants with one
observer; the PHANToM (coupled, with gravity) with both.  Also: C(q, q̇) by polarisation
of RNEA is pinocchio's, and Simulation.reset starts both observers at a zero estimate.
"""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab import Simulation
from afe_lab.loop.observers import coriolis_matrix_into, observers_rhs_into
from afe_lab.model.kinematics import tool_frames
from afe_lab.model.robot import RobotModel
from kernel_inputs import (
    SCENARIOS,
    assert_close,
    assert_differs,
    random_controller_input,
    simulation,
)

SEEDS = (1, 2, 3)
CASES = ("scara-observers", "scara-momentum", "scara-disturbance-exact", "phantom-observers")
MOMENTUM_CASES = ("scara-observers", "scara-momentum", "phantom-observers")
DISTURBANCE_CASES = ("scara-observers", "scara-disturbance-exact", "phantom-observers")


def observer_model(sim, pi: np.ndarray) -> RobotModel:
    """A pinocchio model of the robot with the observer's inertial parameters."""
    model = RobotModel(sim.definition)
    model.set_inertial_parameters(pi)
    return model


def observer_inputs(sim, seed):
    inp = random_controller_input(sim, seed)
    rng = np.random.default_rng(seed + 500)
    tau = rng.normal(0.0, 2.0, sim.n)
    zo = rng.normal(0.0, 0.5, sim.layout.n_obs)
    return inp.q, inp.qd, tau, zo


def run_observers(sim, q, qd, tau, zo):
    dz = np.full(sim.layout.n_obs, np.nan)
    f_mob, f_dob = np.full(sim.m, np.nan), np.full(sim.m, np.nan)
    observers_rhs_into(q, qd, tau, zo, sim.rb, sim.ob, np.empty(4096), dz, f_mob, f_dob)
    return dz, f_mob, f_dob


def test_the_scenarios_run_the_observers_they_say():
    for case in CASES:
        lay = simulation(case).layout
        assert lay.momentum == (case in MOMENTUM_CASES), case
        assert lay.disturbance == (case in DISTURBANCE_CASES), case
    exact = simulation("scara-disturbance-exact")
    assert np.array_equal(exact.ob.pi_disturbance, exact.true_model.inertial_parameters())
    estimate = simulation("scara-observers")  # φ̂(0) = 0.8 kg, the plant's m2 differs
    assert not np.allclose(estimate.ob.pi_momentum, estimate.true_model.inertial_parameters())


@pytest.mark.parametrize("case", MOMENTUM_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_momentum_observer(case, seed):
    sim = simulation(case)
    q, qd, tau, zo = observer_inputs(sim, seed)
    dz, f_mob, _ = run_observers(sim, q, qd, tau, zo)
    model = observer_model(sim, sim.ob.pi_momentum)
    n = sim.n
    mass, cor, grav = model.mass_matrix(q), model.coriolis_matrix(q, qd), model.gravity_torque(q)
    integral = zo[:n]  # the momentum observer's state comes first
    r = sim.ob.K_O * (mass @ qd - integral)
    assert_close(dz[:n], tau + cor.T @ qd - grav + r)
    assert_close(f_mob, -np.linalg.solve(sim.nominal_model.jacobian(q).T, r))
    # Cᵀ q̇, not C q̇: the two differ at this state
    assert_differs(dz[:n], tau + cor @ qd - grav + r)


@pytest.mark.parametrize("case", DISTURBANCE_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_disturbance_observer(case, seed):
    sim = simulation(case)
    lay = sim.layout
    q, qd, tau, zo = observer_inputs(sim, seed)
    dz, _, f_dob = run_observers(sim, q, qd, tau, zo)
    model = observer_model(sim, sim.ob.pi_disturbance)
    n = sim.n
    j = n if lay.momentum else 0  # after the momentum observer's state
    z = zo[j : j + n]
    mass, cor, grav = model.mass_matrix(q), model.coriolis_matrix(q, qd), model.gravity_torque(q)
    gamma, m_bar = sim.ob.gamma, sim.ob.M_bar
    assert_close(m_bar, model.mass_matrix(sim.q0))  # M̄ = M(q0) of the observer's model
    gain = gamma * m_bar @ np.linalg.inv(mass)  # L(q)
    p = gamma * m_bar @ qd
    assert_close(dz[j : j + n], -gain @ z + gain @ (cor @ qd + grav - tau - p))
    assert_close(f_dob, -np.linalg.solve(sim.nominal_model.jacobian(q).T, z + p))
    # L = γ M̄ M⁻¹, not γ M⁻¹ M̄: they differ away from q0 (unless M̄ and M commute, as
    # the PHANToM's diagonal ones do)
    other = gamma * np.linalg.inv(mass) @ m_bar
    if not np.allclose(gain, other, rtol=1e-6, atol=0.0):
        assert_differs(dz[j : j + n], -other @ z + other @ (cor @ qd + grav - tau - p))
    # the sign of F̂: the robot's push on the environment, −J⁻ᵀ d̂
    assert_differs(f_dob, np.linalg.solve(sim.nominal_model.jacobian(q).T, z + p))


@pytest.mark.parametrize("case", CASES)
def test_an_absent_observer_gives_zero(case):
    sim = simulation(case)
    q, qd, tau, zo = observer_inputs(sim, 1)
    _, f_mob, f_dob = run_observers(sim, q, qd, tau, zo)
    if not sim.layout.momentum:
        assert np.all(f_mob == 0.0)
    if not sim.layout.disturbance:
        assert np.all(f_dob == 0.0)


def test_no_observers_write_nothing_but_zeros():
    sim = simulation("scara")
    assert sim.layout.n_obs == 0
    q, qd, tau, _ = observer_inputs(sim, 2)
    dz, f_mob, f_dob = run_observers(sim, q, qd, tau, np.zeros(0))
    assert dz.shape == (0,) and np.all(f_mob == 0.0) and np.all(f_dob == 0.0)


@pytest.mark.parametrize("case", ["scara-observers", "phantom-observers"])
@pytest.mark.parametrize("seed", SEEDS)
def test_coriolis_matrix_is_pinocchios(case, seed):
    """C(q, q̇) by polarisation of RNEA is pinocchio's Christoffel C (so Ṁ − 2C is
    skew-symmetric), for the URDF tree and through the PHANToM's coupling."""
    sim = simulation(case)
    q, qd, _, _ = observer_inputs(sim, seed)
    rb = sim.rb
    frames = tool_frames(rb, rb.coupling @ q)
    cor = np.full((sim.n, sim.n), np.nan)
    coriolis_matrix_into(rb, frames.rotations, rb.coupling @ qd, sim.ob.pi_momentum,
                         np.empty(4096), cor)
    assert_close(cor, observer_model(sim, sim.ob.pi_momentum).coriolis_matrix(q, qd))


@pytest.mark.parametrize("case", ["scara-observers", "phantom-observers"])
def test_both_observers_start_at_a_zero_estimate(case):
    """Simulation.reset sets I(0) = M(q0) q̇0 and z(0) = −γ M̄ q̇0: r(0) = 0 and d̂(0) = 0,
    also when the robot starts moving."""
    name, overrides = SCENARIOS[case]
    sim = Simulation(name, {**overrides, "initial.qd": [0.3, -0.2]})
    lay = sim.layout
    zo = sim.x[lay.n_plant + lay.n_ctrl :]
    assert np.any(zo != 0.0)
    _, f_mob, f_dob = run_observers(sim, sim.q0, sim.qd0, np.zeros(sim.n), zo)
    np.testing.assert_allclose(f_mob, 0.0, atol=1e-9)
    np.testing.assert_allclose(f_dob, 0.0, atol=1e-9)
