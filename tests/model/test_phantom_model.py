"""The PHANToM Premium 1.5 model (robots/phantom) against the closed form of the notes.

With θ3 locked at 0 (the paper's experiment) Çavuşoğlu's model is exactly

    τ1 = (φ1 + φ3 cos 2θ2) θ̈1 − 2 φ3 sin 2θ2 θ̇1 θ̇2
    τ2 = φ2 θ̈2 + φ3 sin 2θ2 θ̇1² + φ4 cos θ2

with φ1..φ4 lumped from the body values (shared notes, phantom.md).  These tests check
that pinocchio's model of the URDF + coupling reproduces it, that the lumped parameters of
robot.toml are φ and make the dynamics exactly Y_φ φ, and the kinematics.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

_APP = Path(__file__).resolve().parents[2] / "app"
if str(_APP) not in sys.path:
    sys.path.insert(0, str(_APP))

from afe_lab.model.robot import RobotModel, load_robot  # noqa: E402

G = 9.81
L1, L2, L3, L5, L6 = 0.215, 0.170, 0.0325, -0.0368, 0.0527

# Çavuşoğlu et al. 2002 (inertias: a, c about the centre; be, df about the pivot).
CAVUSOGLU = dict(
    ma=0.0202, mc=0.0249, mbe=0.2359, mdf=0.1906,
    Ia=(0.4864e-4, 0.001843e-4, 0.4864e-4),
    Ic=(0.959e-4, 0.959e-4, 0.0051e-4),
    Ibe=(11.09e-4, 10.06e-4, 0.591e-4),
    Idf=(7.11e-4, 0.629e-4, 6.246e-4),
    Ibase_yy=11.87e-4,
)
# The URDF (true plant): CAD masses of mahilab/Phantom, Çavuşoğlu's inertia tensors.
URDF_VALUES = dict(CAVUSOGLU, ma=0.02622, mc=0.026146, mbe=0.26784, mdf=0.21542)

PHI_CAVUSOGLU_NOTES = np.array([2.4416e-3, 2.4264e-3, 1.1319e-3, -1.6298e-2])
# The paper's φ̂(0), in its order [φ1, φ3, φ2, −φ4].
PHI_HAT0_PAPER = 1e-3 * np.array([2.4, 1.132, 2.4, 16.28])
PHI_HAT0 = np.array([2.4e-3, 2.4e-3, 1.132e-3, -16.28e-3])  # [φ1, φ2, φ3, φ4]

WORKSPACE_THETA1 = np.radians(60.0)
WORKSPACE_THETA2 = np.radians([-55.0, 65.0])


def phi_from_values(v: dict) -> np.ndarray:
    """φ1..φ4 of the notes from body values (kg, kg·m²)."""
    ma, mc, mbe = v["ma"], v["mc"], v["mbe"]
    ia, ic, ibe, idf = v["Ia"], v["Ic"], v["Ibe"], v["Idf"]
    k = L1**2 * ma + 0.25 * L1**2 * mc
    phi1 = v["Ibase_yy"] + ia[1] + idf[1] + 0.5 * (ibe[1] + ibe[2] + ic[1] + ic[2] + k)
    phi2 = ibe[0] + ic[0] + k
    phi3 = 0.5 * (ibe[1] - ibe[2] + ic[1] - ic[2] + k)
    phi4 = G * (L1 * ma + L5 * mbe + 0.5 * L1 * mc)
    return np.array([phi1, phi2, phi3, phi4])


PHI_TRUE = phi_from_values(URDF_VALUES)


def closed_form(phi, q, qd, qdd):
    """(M, C q̇, g) of the notes' closed form."""
    p1, p2, p3, p4 = phi
    s2, c2 = np.sin(2 * q[1]), np.cos(2 * q[1])
    mass = np.diag([p1 + p3 * c2, p2])
    cqd = np.array([-2 * p3 * s2 * qd[0] * qd[1], p3 * s2 * qd[0] ** 2])
    grav = np.array([0.0, p4 * np.cos(q[1])])
    return mass, cqd, grav


def closed_form_regressor(q, qd, qd_r, qdd_r):
    """Y_φ of the closed form: Y_φ φ = M q̈_r + C(q, q̇) q̇_r + g, with the Christoffel C."""
    s2, c2 = np.sin(2 * q[1]), np.cos(2 * q[1])
    # Christoffel C of M = diag(φ1 + φ3 cos 2θ2, φ2): only φ3 terms.
    c_phi3 = np.array([
        [-s2 * qd[1], -s2 * qd[0]],
        [s2 * qd[0], 0.0],
    ])
    y = np.zeros((2, 4))
    y[0, 0] = qdd_r[0]
    y[1, 1] = qdd_r[1]
    y[:, 2] = np.array([c2 * qdd_r[0], 0.0]) + c_phi3 @ qd_r
    y[1, 3] = np.cos(q[1])
    return y


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel(load_robot("phantom"))


def random_states(n=20, seed=1):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.array([rng.uniform(-1.4, 1.4), rng.uniform(-1.4, 1.4)])
        yield q, rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.uniform(-10, 10, 2)


# ------------------------------------------------------------------ parameters
def test_formulas_reproduce_the_notes_cavusoglu_phi():
    phi = phi_from_values(CAVUSOGLU)
    np.testing.assert_allclose(phi, PHI_CAVUSOGLU_NOTES, rtol=2e-4)


def test_paper_phi_hat0_is_cavusoglu_phi_reordered():
    # paper order [φ1, φ3, φ2, −φ4] → [φ1, φ2, φ3, φ4]
    p = PHI_HAT0_PAPER
    np.testing.assert_allclose([p[0], p[2], p[1], -p[3]], PHI_HAT0, rtol=1e-12)
    # printed to 2–4 digits: 2.4 vs 2.4416 and 2.4264
    np.testing.assert_allclose(PHI_HAT0, phi_from_values(CAVUSOGLU), rtol=2e-2)


def test_model_phi_is_the_notes_phi_of_the_urdf(model):
    assert model.adapted_names == ("phi1", "phi2", "phi3", "phi4")
    np.testing.assert_allclose(model.phi, PHI_TRUE, rtol=1e-9, atol=0)
    np.testing.assert_allclose(model.phi_urdf, PHI_TRUE, rtol=1e-9, atol=0)
    # the true plant differs visibly from φ̂(0)
    assert np.all(np.abs(model.phi - PHI_HAT0) / np.abs(PHI_HAT0) > 0.05)


def test_urdf_pivot_inertias_are_the_notes_values(model):
    # π about each joint frame: be and df at their pivots, rod c at the crank tip.
    pi = dict(zip(model.urdf_joint_names, np.split(model.inertial_parameters(), 5), strict=True))
    v = URDF_VALUES
    be, df, c, a = pi["theta2"], pi["theta3"], pi["rod"], pi["elbow"]
    np.testing.assert_allclose(be[[4, 6, 9]], v["Ibe"], rtol=1e-9)
    np.testing.assert_allclose(df[[4, 6, 9]], v["Idf"], rtol=1e-9)
    np.testing.assert_allclose(be[[0, 3]], [v["mbe"], v["mbe"] * L5], rtol=1e-12)
    np.testing.assert_allclose(df[[0, 2]], [v["mdf"], -v["mdf"] * L6], rtol=1e-12)
    np.testing.assert_allclose(c[[0, 3]], [v["mc"], v["mc"] * L1 / 2], rtol=1e-12)
    assert a[0] == pytest.approx(v["ma"], rel=1e-12)
    assert a[6] == pytest.approx(v["Ia"][1], rel=1e-9)
    assert pi["theta1"][6] == pytest.approx(v["Ibase_yy"], rel=1e-9)


# -------------------------------------------------------------------- dynamics
def test_dynamics_equal_the_closed_form(model):
    for q, qd, _, qdd in random_states():
        mass, cqd, grav = closed_form(PHI_TRUE, q, qd, qdd)
        np.testing.assert_allclose(model.mass_matrix(q), mass, atol=1e-12)
        np.testing.assert_allclose(model.gravity_torque(q), grav, atol=1e-12)
        np.testing.assert_allclose(model.nonlinear_effects(q, qd), cqd + grav, atol=1e-12)
        np.testing.assert_allclose(model.coriolis_matrix(q, qd) @ qd, cqd, atol=1e-12)
        tau = mass @ qdd + cqd + grav
        np.testing.assert_allclose(model.forward_dynamics(q, qd, tau), qdd, atol=1e-8)


def test_adapted_regressor_is_exact_and_complete(model):
    for q, qd, qd_r, qdd_r in random_states(seed=2):
        tau_known, y_phi = model.adapted_regressor(q, qd, qd_r, qdd_r)
        expected = (
            model.mass_matrix(q) @ qdd_r + model.coriolis_matrix(q, qd) @ qd_r
            + model.gravity_torque(q)
        )
        np.testing.assert_allclose(tau_known + y_phi @ model.phi, expected, atol=1e-12)
        np.testing.assert_allclose(tau_known, 0.0, atol=1e-12)
        np.testing.assert_allclose(y_phi, closed_form_regressor(q, qd, qd_r, qdd_r), atol=1e-10)


def test_plant_with_other_phi_keeps_the_closed_form():
    # set_phi moves π along D: the model stays exactly the closed form with the new φ.
    names = ("phi1", "phi2", "phi3", "phi4")
    plant = RobotModel(load_robot("phantom"), phi=dict(zip(names, PHI_HAT0, strict=True)))
    np.testing.assert_allclose(plant.phi, PHI_HAT0, rtol=1e-9)
    for q, qd, qd_r, qdd_r in random_states(n=5, seed=3):
        mass, cqd, grav = closed_form(PHI_HAT0, q, qd, qdd_r)
        np.testing.assert_allclose(plant.mass_matrix(q), mass, atol=1e-12)
        np.testing.assert_allclose(plant.nonlinear_effects(q, qd), cqd + grav, atol=1e-12)
        tau_known, y_phi = plant.adapted_regressor(q, qd, qd_r, qdd_r)
        np.testing.assert_allclose(tau_known, 0.0, atol=1e-12)
        np.testing.assert_allclose(y_phi, closed_form_regressor(q, qd, qd_r, qdd_r), atol=1e-10)


def test_mdot_minus_2c_is_skew_symmetric(model):
    h = 1e-6
    for q, qd, _, _ in random_states(seed=4):
        mdot = (model.mass_matrix(q + h * qd) - model.mass_matrix(q - h * qd)) / (2 * h)
        n = mdot - 2 * model.coriolis_matrix(q, qd)
        np.testing.assert_allclose(n + n.T, 0.0, atol=1e-8)


# ------------------------------------------------------------------ kinematics
def notes_position(t1, t2, t3=0.0):
    r = L1 * np.cos(t2) + L2 * np.sin(t3)
    return np.array([np.sin(t1) * r, L2 - L2 * np.cos(t3) + L1 * np.sin(t2),
                     -L1 + np.cos(t1) * r])


def notes_jacobian_xy(t1, t2):
    return np.array([
        [L1 * np.cos(t1) * np.cos(t2), -L1 * np.sin(t1) * np.sin(t2)],
        [0.0, L1 * np.cos(t2)],
    ])


def test_tool_position_is_the_notes_kinematics(model):
    np.testing.assert_allclose(model.tool_position_3d(np.zeros(2)), 0.0, atol=1e-15)
    for q, _, _, _ in random_states(seed=5):
        p = notes_position(*q)
        np.testing.assert_allclose(model.tool_position_3d(q), p, atol=1e-14)
        np.testing.assert_allclose(
            model.tool_position(q), [L1 * np.sin(q[0]) * np.cos(q[1]), L1 * np.sin(q[1])],
            atol=1e-14,
        )


def test_jacobian_against_finite_differences_and_notes(model):
    h = 1e-6
    for q, qd, _, _ in random_states(seed=6):
        jac = model.jacobian(q)
        fd = np.column_stack([
            (model.tool_position(q + h * e) - model.tool_position(q - h * e)) / (2 * h)
            for e in np.eye(2)
        ])
        np.testing.assert_allclose(jac, fd, atol=1e-9)
        np.testing.assert_allclose(jac, notes_jacobian_xy(*q), atol=1e-14)
        jdot_fd = (model.jacobian(q + h * qd) - model.jacobian(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(model.jacobian_dot(q, qd), jdot_fd, atol=1e-8)


def test_singularities(model):
    def det(t1, t2):
        return np.linalg.det(model.jacobian(np.array([t1, t2])))

    for q, _, _, _ in random_states(seed=7):
        assert det(*q) == pytest.approx(L1**2 * np.cos(q[0]) * np.cos(q[1]) ** 2, abs=1e-14)
    for t in np.linspace(-1.0, 1.0, 7):
        for s in (1.0, -1.0):
            assert abs(det(s * np.pi / 2, t)) < 1e-15
            assert abs(det(t, s * np.pi / 2)) < 1e-15
    t1, t2 = np.meshgrid(
        np.linspace(-WORKSPACE_THETA1, WORKSPACE_THETA1, 25), np.linspace(*WORKSPACE_THETA2, 25)
    )
    dets = np.array([det(a, b) for a, b in zip(t1.ravel(), t2.ravel(), strict=True)])
    bound = L1**2 * np.cos(WORKSPACE_THETA1) * np.cos(WORKSPACE_THETA2[1]) ** 2
    assert dets.min() >= bound * (1 - 1e-9) > 4e-3


def test_definition_fields(model):
    d = model.definition
    assert d.gravity == (0.0, -9.81, 0.0)
    assert d.task_axes == ("x", "y")
    assert d.joint_names == ("theta1", "theta2")
    assert d.tool_frame == "tool"
    assert d.torque_limits == (1.44, 1.44)
    assert model.n == 2 and model.m == 2
    assert np.all(np.abs(model.home) < 0.2)
    assert abs(np.linalg.det(model.jacobian(model.home))) > 1e-2


def test_parallelogram_closes(model):
    # The open tree + coupling keeps the loop closed: the top of the forearm (l3 above
    # the elbow) is the far end of rod c (l1 from the crank tip), and the forearm stays
    # vertical (θ3 = 0).
    fa, rc = model.model.getFrameId("forearm_a"), model.model.getFrameId("rod_c")
    for q, _, _, _ in random_states(seed=8):
        pin.framesForwardKinematics(model.model, model.data, model.coupling @ q)
        top = model.data.oMf[fa].act(np.array([0.0, L3, 0.0]))
        end = model.data.oMf[rc].act(np.array([0.0, 0.0, L1]))
        np.testing.assert_allclose(top, end, atol=1e-14)
        down = model.data.oMf[fa].rotation @ np.array([0.0, -1.0, 0.0])
        np.testing.assert_allclose(down, [0.0, -1.0, 0.0], atol=1e-14)
