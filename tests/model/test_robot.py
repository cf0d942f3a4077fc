"""The SCARA's pinocchio model (model/robot.py) against eq. (35) and the skew-symmetry
of Ṁ − 2C; the Slotine–Li regressor of eq. (5) and its split τ_known + Y_φ φ."""

from __future__ import annotations

import numpy as np

from afe_lab.model.robot import point_mass_parameters

L1 = L2 = 1.0
M1, M2 = 2.3, 0.8
RNG = np.random.default_rng(20150209)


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


def test_point_mass_parameters():
    pi = point_mass_parameters(2.0, np.array([1.0, 2.0, 3.0]))
    assert pi[0] == 2.0 and np.allclose(pi[1:4], [2.0, 4.0, 6.0])
    # inertia about the origin of a point mass: m (|c|² I − c cᵀ)
    c = np.array([1.0, 2.0, 3.0])
    inertia = 2.0 * (c @ c * np.eye(3) - np.outer(c, c))
    assert np.allclose(pi[4:], [inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2],
                                inertia[1, 2], inertia[2, 2]])
