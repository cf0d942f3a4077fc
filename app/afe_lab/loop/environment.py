"""The environment the tool touches: the force F the robot exerts on it.

F is the force the robot exerts on the environment, in task coordinates, as in eq. (1)
(the environment pushes back on the robot with −F, which enters the plant as −Jᵀ F).

* wall — a unilateral spring, eq. (3): along task axis a, F_a = side·K_e·d while the
  tool penetrates by d = side·(p_a − x_e) > 0, else 0 (side = +1: the wall fills
  p_a > x_e).  With contact friction, while in contact every other task axis t carries
  F_t = sgn(ṗ_t)(c0 + c1 |ṗ_t|) (the paper's Simulation 2: c0 = 1 N, c1 = 2 N·s/m): the
  friction on the robot opposes its sliding velocity, so the force the robot exerts on
  the surface points along it.  sgn(0) = 0.
* spring — a bilateral spring fixed to the tool (the PHANToM experiment):
  F_a = K (p_a − p0) on its axis, always "in contact".
* force — a prescribed force F(t) per task axis (the AFE step test, the singular
  trajectory of Fig. 11): one signal row per axis.
* none — free space, F = 0.

The compiled loop reads the environment from :class:`EnvironmentArrays`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..model.jit import njit, njit_leaf
from .signals import ROW_WIDTH, eval_signal

ENV_NONE, ENV_WALL, ENV_SPRING, ENV_FORCE = 0, 1, 2, 3
ENV_CODES = {"none": ENV_NONE, "wall": ENV_WALL, "spring": ENV_SPRING, "force": ENV_FORCE}


class EnvironmentArrays(NamedTuple):
    """The environment: part of the true world, never read by the controller."""

    kind: int
    """ENV_NONE, ENV_WALL, ENV_SPRING or ENV_FORCE."""
    axis: int
    """The task axis normal to the wall / along the spring."""
    side: int
    """+1: the wall fills p_axis > position; −1: p_axis < position."""
    friction: bool
    """Contact friction tangential to the wall."""
    position: float
    """x_e [m]: the wall's surface, or the spring's rest position."""
    stiffness: float
    """K_e [N/m]."""
    coulomb: float
    """c0 [N] of the contact friction sgn(v)(c0 + c1|v|)."""
    viscous: float
    """c1 [N·s/m]."""
    applied: np.ndarray
    """(m, ROW_WIDTH): the prescribed force per task axis (kind ENV_FORCE), signal rows."""


def environment_arrays(
    kind: str, axis: int, side: int, friction: bool, position: float, stiffness: float,
    c0: float, c1: float, signal_rows: list[list[float]] | None, n_task: int,
) -> EnvironmentArrays:
    """:class:`EnvironmentArrays` of an environment ``kind`` ("none", "wall", "spring",
    "force"); ``signal_rows`` the applied force per task axis (default 0)."""
    rows = np.zeros((n_task, ROW_WIDTH))  # constant 0 by default
    if signal_rows:
        rows[:] = np.array(signal_rows)
    return EnvironmentArrays(ENV_CODES[kind], int(axis), int(side), bool(friction),
                             float(position), float(stiffness), float(c0), float(c1), rows)


def compliance(kind: str, stiffness: float) -> float:
    """Ξ = 1/K [m/N] of a wall or spring; 0 where there is no compliance."""
    return 1.0 / stiffness if kind in ("wall", "spring") else 0.0


@njit_leaf
def environment_force_into(
    t: float, p: np.ndarray, pdot: np.ndarray, env: EnvironmentArrays, force: np.ndarray,
) -> bool:
    """force = F [N] per task axis at tool position p [m] and velocity ṗ [m/s]; returns
    whether the tool is in contact."""
    kind, a, side = env.kind, env.axis, env.side
    m = p.shape[0]
    for k in range(m):
        force[k] = 0.0
    if kind == ENV_WALL:
        penetration = side * (p[a] - env.position)
        if penetration <= 0.0:
            return False
        force[a] = side * env.stiffness * penetration
        if env.friction:
            c0, c1 = env.coulomb, env.viscous
            for k in range(m):
                if k != a:
                    v = pdot[k]
                    if v > 0.0:
                        force[k] = c0 + c1 * v
                    elif v < 0.0:
                        force[k] = -c0 + c1 * v
        return True
    if kind == ENV_SPRING:
        force[a] = env.stiffness * (p[a] - env.position)
        return True
    if kind == ENV_FORCE:
        contact = False
        for k in range(m):
            force[k] = eval_signal(env.applied[k], t)[0]
            if force[k] != 0.0:
                contact = True
        return contact
    return False


@njit
def environment_force(
    t: float, p: np.ndarray, pdot: np.ndarray, env: EnvironmentArrays
) -> tuple[np.ndarray, bool]:
    """(F [N] per task axis, in contact) at tool position p [m] and velocity ṗ [m/s]."""
    force = np.empty(p.shape[0])
    contact = environment_force_into(t, p, pdot, env, force)
    return force, contact
