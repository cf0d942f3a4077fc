"""Kinematics: the SCARA's pinocchio p(q), J(q), J̇(q, q̇) against the closed form and
finite differences; the compiled kinematics (model/kinematics.py) against pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.model import arrays, kinematics
from afe_lab.model.robot import RobotModel, load_robot

RNG = np.random.default_rng(20150209)


def states(k: int = 8, n: int = 2):
    for _ in range(k):
        yield tuple(RNG.uniform(-2.0, 2.0, n) for _ in range(4))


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


@pytest.mark.parametrize("name", ["scara", "phantom", "one-link"])
def test_compiled_kinematics_equal_pinocchio(name):
    model = RobotModel(load_robot(name))
    rb = arrays.robot_arrays(model)
    g = model.coupling
    for q, qd, _, _ in states(6, model.n):
        p, jac, jdot, _ = kinematics.tool_kinematics(rb, g @ q, g @ qd, True)
        p_ref, jac_ref = model.kinematics(q)
        assert np.allclose(p, p_ref, atol=1e-12)
        assert np.allclose(jac, jac_ref, atol=1e-12)
        assert np.allclose(jdot, model.jacobian_dot(q, qd), atol=1e-12)
