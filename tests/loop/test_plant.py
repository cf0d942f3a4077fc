"""The rigid plant (loop/plant.py), eq. (1) with F = 0: a free robot keeps its energy."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.loop.environment import environment_arrays
from afe_lab.loop.plant import plant_arrays, plant_rhs
from afe_lab.model import arrays, kinematics
from afe_lab.model.robot import RobotModel, load_robot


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
