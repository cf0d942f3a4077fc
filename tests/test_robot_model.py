"""The SCARA model against eq. (35), finite differences and the skew-symmetry of
Ṁ − 2C; the compiled dynamics against pinocchio; the plant's energy and contact."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.loop.environment import environment_arrays, environment_force
from afe_lab.loop.plant import plant_arrays, plant_rhs
from afe_lab.model import arrays, kinematics, rnea
from afe_lab.model.robot import RobotModel, load_robot, point_mass_parameters

L1 = L2 = 1.0
M1, M2 = 2.3, 0.8
RNG = np.random.default_rng(20150209)


@pytest.fixture(scope="module")
def scara() -> RobotModel:
    return RobotModel(load_robot("scara"))


def states(k: int = 8, n: int = 2):
    for _ in range(k):
        yield tuple(RNG.uniform(-2.0, 2.0, n) for _ in range(4))


def paper_mass(q: np.ndarray) -> np.ndarray:
    """Eq. (35)."""
    c2 = np.cos(q[1])
    m11 = (M1 + M2) * L1**2 + M2 * L2**2 + 2 * M2 * L1 * L2 * c2
    m12 = M2 * L2**2 + M2 * L1 * L2 * c2
    return np.array([[m11, m12], [m12, M2 * L2**2]])


def paper_coriolis_times_qd(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """C(q, q̇) q̇ of eq. (35): [−m2 l1 l2 (2 q̇1 q̇2 + q̇2²) s2, m2 l1 l2 s2 q̇1²]."""
    s2 = np.sin(q[1])
    return np.array([-M2 * L1 * L2 * (2 * qd[0] * qd[1] + qd[1] ** 2) * s2,
                     M2 * L1 * L2 * s2 * qd[0] ** 2])


def test_scara_mass_matrix_is_eq_35(scara):
    for q, *_ in states():
        assert np.allclose(scara.mass_matrix(q), paper_mass(q), atol=1e-12)


def test_scara_coriolis_is_eq_35(scara):
    for q, qd, *_ in states():
        assert np.allclose(scara.coriolis_matrix(q, qd) @ qd, paper_coriolis_times_qd(q, qd),
                           atol=1e-12)
        assert np.allclose(scara.gravity_torque(q), 0.0, atol=1e-12)  # horizontal plane


def test_mdot_minus_2c_is_skew_symmetric(scara):
    h = 1e-6
    for q, qd, *_ in states():
        mdot = (scara.mass_matrix(q + h * qd) - scara.mass_matrix(q - h * qd)) / (2 * h)
        n = mdot - 2 * scara.coriolis_matrix(q, qd)
        assert np.allclose(n, -n.T, atol=1e-7)


def test_slotine_li_regressor_against_closed_form(scara):
    """Y(q, q̇, q̇_r, q̈_r) π = M q̈_r + C(q, q̇) q̇_r + g with q̇_r ≠ q̇, and the split
    τ_known + Y_φ φ with the paper's m2 = 0.8 kg."""
    for q, qd, qd_r, qdd_r in states():
        # C of eq. (35) in Christoffel form: h = m2 l1 l2 s2
        hh = M2 * L1 * L2 * np.sin(q[1])
        c = np.array([[-hh * qd[1], -hh * (qd[0] + qd[1])], [hh * qd[0], 0.0]])
        expected = paper_mass(q) @ qdd_r + c @ qd_r
        y = scara.slotine_li_regressor(q, qd, qd_r, qdd_r)
        assert np.allclose(y @ scara.pi_urdf, expected, atol=1e-10)
        tau_known, y_phi = scara.adapted_regressor(q, qd, qd_r, qdd_r)
        assert np.allclose(tau_known + y_phi @ np.array([M2]), expected, atol=1e-10)
        # the m2 column is the m2-part of the model alone: point mass at the tip
        m2_part = np.array([[L1**2 + L2**2 + 2 * L1 * L2 * np.cos(q[1]),
                             L2**2 + L1 * L2 * np.cos(q[1])],
                            [L2**2 + L1 * L2 * np.cos(q[1]), L2**2]])
        assert np.allclose(y_phi[:, 0], m2_part @ qdd_r + c / M2 @ qd_r, atol=1e-10)


def test_pinocchio_torque_regressor_is_a_different_object(scara):
    """computeJointTorqueRegressor(q, q̇_r, q̈_r) is not the Slotine–Li regressor."""
    import pinocchio as pin

    q, qd, qd_r, qdd_r = next(states())
    y_pin = pin.computeJointTorqueRegressor(scara.model, scara.data, q, qd_r, qdd_r)
    y_sl = scara.slotine_li_regressor(q, qd, qd_r, qdd_r)
    assert not np.allclose(y_pin @ scara.pi_urdf, y_sl @ scara.pi_urdf, atol=1e-6)


def test_jacobian_and_its_rate_against_finite_differences(scara):
    h = 1e-6
    for q, qd, *_ in states():
        jac = scara.jacobian(q)
        fd = np.column_stack([(scara.tool_position(q + h * e) - scara.tool_position(q - h * e))
                              / (2 * h) for e in np.eye(2)])
        assert np.allclose(jac, fd, atol=1e-8)
        jdot_fd = (scara.jacobian(q + h * qd) - scara.jacobian(q - h * qd)) / (2 * h)
        assert np.allclose(scara.jacobian_dot(q, qd), jdot_fd, atol=1e-7)


def test_scara_kinematics_closed_form(scara):
    for q, *_ in states():
        p = scara.tool_position(q)
        assert np.allclose(p, [np.cos(q[0]) + np.cos(q[0] + q[1]),
                               np.sin(q[0]) + np.sin(q[0] + q[1])], atol=1e-12)


def test_point_mass_parameters():
    pi = point_mass_parameters(2.0, np.array([1.0, 2.0, 3.0]))
    assert pi[0] == 2.0 and np.allclose(pi[1:4], [2.0, 4.0, 6.0])
    # inertia about the origin of a point mass: m (|c|² I − c cᵀ)
    c = np.array([1.0, 2.0, 3.0])
    inertia = 2.0 * (c @ c * np.eye(3) - np.outer(c, c))
    assert np.allclose(pi[4:], [inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2],
                                inertia[1, 2], inertia[2, 2]])


@pytest.mark.parametrize("name", ["scara", "phantom", "one-link"])
def test_compiled_dynamics_equal_pinocchio(name):
    model = RobotModel(load_robot(name))
    rb = arrays.robot_arrays(model)
    g = model.coupling
    pi = model.inertial_parameters()
    for q, qd, qd_r, qdd_r in states(6, model.n):
        p, jac, jdot, rrel = kinematics.tool_kinematics(rb, g @ q, g @ qd, True)
        p_ref, jac_ref = model.kinematics(q)
        assert np.allclose(p, p_ref, atol=1e-12)
        assert np.allclose(jac, jac_ref, atol=1e-12)
        assert np.allclose(jdot, model.jacobian_dot(q, qd), atol=1e-12)
        mass, bias = rnea.mass_and_bias(rb, rrel, g @ qd, pi)
        assert np.allclose(mass, model.mass_matrix(q), atol=1e-12)
        assert np.allclose(bias, model.nonlinear_effects(q, qd), atol=1e-12)
        tau = g.T @ rnea.slotine_li_torque(rb, rrel, g @ qd, g @ qd_r, g @ qdd_r, pi)
        ref = (model.mass_matrix(q) @ qdd_r + model.coriolis_matrix(q, qd) @ qd_r
               + model.gravity_torque(q))
        assert np.allclose(tau, ref, atol=1e-12)


def _free_plant_energy(name: str, seconds: float = 2.0, dt: float = 1e-3) -> np.ndarray:
    model = RobotModel(load_robot(name))
    rb = arrays.robot_arrays(model)
    pl = plant_arrays(model.inertial_parameters(), model.n)
    env = environment_arrays("none", 0, 1, False, 0.0, 1.0, 0.0, 0.0, None, model.m)
    frames = kinematics.tool_frames(rb, model.coupling @ model.home)
    x = np.concatenate([model.home, 1.5 * np.ones(model.n)])
    tau = np.zeros(model.n)
    energy = []
    for _ in range(int(seconds / dt)):
        q, qd = x[: model.n], x[model.n :]
        energy.append(model.kinetic_energy(q, qd) + model.potential_energy(q))

        def f(xx):
            return plant_rhs(0.0, xx, tau, rb, pl, env, frames, False)[0]

        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(energy)


@pytest.mark.parametrize("name", ["scara", "phantom", "one-link"])
def test_free_plant_conserves_energy(name):
    energy = _free_plant_energy(name)
    assert np.ptp(energy) < 1e-6 * max(abs(energy).max(), 1e-3)


def test_wall_force_sign_and_unilateral_contact():
    wall = environment_arrays("wall", 0, 1, False, 0.8, 1500.0, 1.0, 2.0, None, 2)
    f, contact = environment_force(0.0, np.array([0.81, 0.2]), np.zeros(2), wall)
    assert contact and f[0] == pytest.approx(15.0) and f[1] == 0.0  # pushes into +x
    f, contact = environment_force(0.0, np.array([0.79, 0.2]), np.zeros(2), wall)
    assert not contact and np.all(f == 0.0)  # never pulls
    mirrored = environment_arrays("wall", 0, -1, False, 0.8, 1500.0, 1.0, 2.0, None, 2)
    f, contact = environment_force(0.0, np.array([0.79, 0.2]), np.zeros(2), mirrored)
    assert contact and f[0] == pytest.approx(-15.0)


def test_contact_friction_points_along_the_sliding_velocity():
    wall = environment_arrays("wall", 0, 1, True, 0.8, 1500.0, 1.0, 2.0, None, 2)
    f, _ = environment_force(0.0, np.array([0.81, 0.0]), np.array([0.0, 0.5]), wall)
    assert f[1] == pytest.approx(1.0 + 2.0 * 0.5)
    f, _ = environment_force(0.0, np.array([0.81, 0.0]), np.array([0.0, -0.5]), wall)
    assert f[1] == pytest.approx(-(1.0 + 2.0 * 0.5))
    f, _ = environment_force(0.0, np.array([0.79, 0.0]), np.array([0.0, 0.5]), wall)
    assert f[1] == 0.0  # no friction out of contact


def test_attached_spring_is_bilateral():
    spring = environment_arrays("spring", 1, 1, False, 0.0, 150.0, 0.0, 0.0, None, 2)
    f, _ = environment_force(0.0, np.array([0.0, 0.02]), np.zeros(2), spring)
    assert f[1] == pytest.approx(3.0)
    f, _ = environment_force(0.0, np.array([0.0, -0.02]), np.zeros(2), spring)
    assert f[1] == pytest.approx(-3.0)
