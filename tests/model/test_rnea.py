"""The compiled Newton–Euler dynamics (model/rnea.py) against pinocchio: M, C q̇ + g and
the Slotine–Li torque M q̈_r + C(q, q̇) q̇_r + g, for the SCARA and the coupled PHANToM."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.model import arrays, kinematics, rnea
from afe_lab.model.robot import RobotModel, load_robot

RNG = np.random.default_rng(20150209)


def states(k: int = 8, n: int = 2):
    for _ in range(k):
        yield tuple(RNG.uniform(-2.0, 2.0, n) for _ in range(4))


@pytest.mark.parametrize("name", ["scara", "phantom", "one-link"])
def test_compiled_dynamics_equal_pinocchio(name):
    model = RobotModel(load_robot(name))
    rb = arrays.robot_arrays(model)
    g = model.coupling
    pi = model.inertial_parameters()
    for q, qd, qd_r, qdd_r in states(6, model.n):
        _, _, _, rrel = kinematics.tool_kinematics(rb, g @ q, g @ qd, True)
        mass, bias = rnea.mass_and_bias(rb, rrel, g @ qd, pi)
        assert np.allclose(mass, model.mass_matrix(q), atol=1e-12)
        assert np.allclose(bias, model.nonlinear_effects(q, qd), atol=1e-12)
        tau = g.T @ rnea.slotine_li_torque(rb, rrel, g @ qd, g @ qd_r, g @ qdd_r, pi)
        ref = (model.mass_matrix(q) @ qdd_r + model.coriolis_matrix(q, qd) @ qd_r
               + model.gravity_torque(q))
        assert np.allclose(tau, ref, atol=1e-12)
