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

Encoded for the compiled loop as (ints [type, axis, side, friction], floats
[position, stiffness, c0, c1], signal rows (m × ROW_WIDTH)).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..model.jit import njit, njit_kernel
from .signals import ROW_WIDTH, eval_signal

ENV_NONE, ENV_WALL, ENV_SPRING, ENV_FORCE = 0, 1, 2, 3
ENV_CODES = {"none": ENV_NONE, "wall": ENV_WALL, "spring": ENV_SPRING, "force": ENV_FORCE}


def environment_arrays(
    kind: str, axis: int, side: int, friction: bool, position: float, stiffness: float,
    c0: float, c1: float, signal_rows: list[list[float]] | None, n_task: int,
) -> tuple[Any, ...]:
    rows = np.zeros((n_task, ROW_WIDTH))  # constant 0 by default
    if signal_rows:
        rows[:] = np.array(signal_rows)
    return (
        np.array([ENV_CODES[kind], axis, side, 1 if friction else 0], dtype=np.int64),
        np.array([position, stiffness, c0, c1], dtype=float),
        rows,
    )


def compliance(kind: str, stiffness: float) -> float:
    """Ξ = 1/K [m/N] of a wall or spring; 0 where there is no compliance."""
    return 1.0 / stiffness if kind in ("wall", "spring") else 0.0


@njit_kernel
def environment_force_into(
    t: float, p: np.ndarray, pdot: np.ndarray, env: tuple, force: np.ndarray,  # type: ignore[type-arg]
) -> bool:
    """force = F [N] per task axis at tool position p [m] and velocity ṗ [m/s]; returns
    whether the tool is in contact."""
    ints, floats, rows = env[0], env[1], env[2]
    kind, a, side, friction = ints[0], ints[1], ints[2], ints[3]
    m = p.shape[0]
    for k in range(m):
        force[k] = 0.0
    if kind == ENV_WALL:
        penetration = side * (p[a] - floats[0])
        if penetration <= 0.0:
            return False
        force[a] = side * floats[1] * penetration
        if friction:
            c0, c1 = floats[2], floats[3]
            for k in range(m):
                if k != a:
                    v = pdot[k]
                    if v > 0.0:
                        force[k] = c0 + c1 * v
                    elif v < 0.0:
                        force[k] = -c0 + c1 * v
        return True
    if kind == ENV_SPRING:
        force[a] = floats[1] * (p[a] - floats[0])
        return True
    if kind == ENV_FORCE:
        contact = False
        for k in range(m):
            force[k] = eval_signal(rows[k], t)[0]
            if force[k] != 0.0:
                contact = True
        return contact
    return False


@njit
def environment_force(
    t: float, p: np.ndarray, pdot: np.ndarray, env: tuple  # type: ignore[type-arg]
) -> tuple[np.ndarray, bool]:
    """(F [N] per task axis, in contact) at tool position p [m] and velocity ṗ [m/s]."""
    force = np.empty(p.shape[0])
    contact = environment_force_into(t, p, pdot, env, force)
    return force, contact
