"""The environment (loop/environment.py): the wall of eq. (3) is unilateral, its contact
friction points along the sliding velocity, the attached spring is bilateral."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.loop.environment import environment_arrays, environment_force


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
