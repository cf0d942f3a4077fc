"""The bridge lesson's robot ``one-link``: one revolute joint about z, a point mass m at
radius r on the link along x, the task axis y.  By hand:

    p_y = r sin q,  J = r cos q,  J̇ = −r sin q · q̇,  M = I = m r²,  C = 0,  g = 0,
    m_task = (J M⁻¹ Jᵀ)⁻¹ = I / (r² cos² q).

The model (pinocchio) and the compiled kernel must both give exactly these, and the
Slotine–Li regressor of the tool mass must be r² q̈_r (pinocchio hands back vectors, not
1 × n matrices, for a one-joint model: the shapes are part of the test).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from afe_lab.model import arrays, kinematics, rnea
from afe_lab.model.robot import RobotModel, available_robots, load_robot

MASS, RADIUS = 1.0, 0.5  # kg, m: robots/one-link/one-link.urdf


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel(load_robot("one-link"))


def test_it_is_shipped_and_loads(model: RobotModel) -> None:
    assert "one-link" in available_robots()
    assert (model.n, model.m) == (1, 1)
    assert model.definition.task_axes == ("y",)
    assert model.adapted_names == ("m",) and model.phi == pytest.approx([MASS])
    assert np.allclose(model.home, [0.0])


@pytest.mark.parametrize("q", [0.0, 0.05, -0.3, 0.9])
def test_kinematics_and_dynamics_by_hand(model: RobotModel, q: float) -> None:
    qv, qd = np.array([q]), np.array([0.7])
    p, jac = model.kinematics(qv)
    assert p.shape == (1,) and jac.shape == (1, 1)
    assert p[0] == pytest.approx(RADIUS * math.sin(q), abs=1e-15)
    assert jac[0, 0] == pytest.approx(RADIUS * math.cos(q), abs=1e-15)
    assert model.jacobian_dot(qv, qd)[0, 0] == pytest.approx(-RADIUS * math.sin(q) * 0.7,
                                                             abs=1e-15)
    inertia = MASS * RADIUS**2
    assert model.mass_matrix(qv).shape == (1, 1)
    assert model.mass_matrix(qv)[0, 0] == pytest.approx(inertia, abs=1e-15)
    assert model.nonlinear_effects(qv, qd) == pytest.approx([0.0], abs=1e-15)
    m_task = 1.0 / float((jac @ np.linalg.inv(model.mass_matrix(qv)) @ jac.T)[0, 0])
    assert m_task == pytest.approx(inertia / (RADIUS**2 * math.cos(q) ** 2), rel=1e-12)


def test_the_tool_is_a_one_kilogram_mass_near_q_0(model: RobotModel) -> None:
    for q in (0.0, 0.005, 0.05):
        jac = model.jacobian(np.array([q]))
        m_task = float(model.mass_matrix(np.array([q]))[0, 0] / jac[0, 0] ** 2)
        assert m_task == pytest.approx(MASS, rel=3e-3)  # 0.25 % at q = 0.05 rad


def test_regressor_of_the_tool_mass(model: RobotModel) -> None:
    qv, qd, qd_r, qdd_r = np.array([0.2]), np.array([0.3]), np.array([-0.4]), np.array([1.5])
    tau_known, y_phi = model.adapted_regressor(qv, qd, qd_r, qdd_r)
    assert tau_known.shape == (1,) and y_phi.shape == (1, 1)
    assert tau_known == pytest.approx([0.0], abs=1e-15)  # the link itself has no mass
    assert y_phi[0, 0] == pytest.approx(RADIUS**2 * 1.5, rel=1e-12)


@pytest.mark.parametrize("q", [0.0, 0.4, -1.1])
def test_compiled_kernel_equals_the_hand_computation(model: RobotModel, q: float) -> None:
    rb = arrays.robot_arrays(model)
    qd, qd_r, qdd_r = np.array([0.7]), np.array([0.2]), np.array([-2.0])
    p, jac, jdot, rrel = kinematics.tool_kinematics(rb, np.array([q]), qd, True)
    assert p[0] == pytest.approx(RADIUS * math.sin(q), abs=1e-15)
    assert jac[0, 0] == pytest.approx(RADIUS * math.cos(q), abs=1e-15)
    assert jdot[0, 0] == pytest.approx(-RADIUS * math.sin(q) * 0.7, abs=1e-15)
    pi = model.inertial_parameters()
    mass, bias = rnea.mass_and_bias(rb, rrel, qd, pi)
    assert mass[0, 0] == pytest.approx(MASS * RADIUS**2, abs=1e-15)
    assert bias[0] == pytest.approx(0.0, abs=1e-15)
    tau = rnea.slotine_li_torque(rb, rrel, qd, qd_r, qdd_r, pi)
    assert tau[0] == pytest.approx(MASS * RADIUS**2 * -2.0, rel=1e-12)
