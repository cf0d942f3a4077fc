"""Where everything sits, defined once: the closed loop's state vector
(:class:`StateLayout`), its log's columns (:class:`LogColumns`, with their names), and
the size of the scratch array the compiled step takes its temporaries from.

The state is x = [plant | controller | observers]:

* plant: q, q̇ (n each), and with flexible joints also q_m, q̇_m (eq. (36));
* controller, z: φ̂ (n_φ), F̂ (m), Ξ̂_N (n_N), p_dN (n_N), and q̇_f (n) with the
  velocity filter on;
* observers: the momentum observer's integral (n), the disturbance observer's z (n),
  each when it is on.

A log row holds, in this order: t; per task axis a: a, a_des, f_a, f_a_hat; per force
axis: f_a_des, xi_a_hat, xi_a_true; per adapted parameter k: phi_k_hat, phi_k_true;
contact; per joint i: q_i, qd_i, tau_i; then F̂ of the momentum and disturbance
observers per task axis when they are on.  :func:`log_columns` gives the names and the
compiled step's column indices from the same loop, so the two cannot disagree.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..model.arrays import RobotArrays
from ..model.jit import njit_leaf


class StateLayout(NamedTuple):
    """Sizes and offsets of the closed loop's state (see the module docstring)."""

    n: int
    """Actuated joints."""
    m: int
    """Task coordinates."""
    n_phi: int
    """Adapted parameters φ."""
    n_force: int
    """Force-controlled axes N."""
    flexible: bool
    """Joint flexibility (36): the plant state has the motors' q_m, q̇_m too."""
    filtered: bool
    """The controller low-passes the measured q̇ (its state has q̇_f)."""
    momentum: bool
    """The momentum observer runs (n states)."""
    disturbance: bool
    """The disturbance observer runs (n states)."""
    n_plant: int
    n_ctrl: int
    n_obs: int
    size: int
    """Length of x."""
    phi_hat: int
    """Offset of φ̂ in the controller state z (and so on for the fields below)."""
    f_hat: int
    xi_hat: int
    p_dn: int
    qd_filtered: int


def state_layout(n: int, m: int, n_phi: int, n_force: int, *, flexible: bool,
                 filtered: bool, momentum: bool, disturbance: bool) -> StateLayout:
    """The :class:`StateLayout` of a closed loop of these sizes."""
    n_plant = 4 * n if flexible else 2 * n
    n_ctrl = n_phi + m + 2 * n_force + (n if filtered else 0)
    n_obs = n * (int(momentum) + int(disturbance))
    return StateLayout(
        n=n, m=m, n_phi=n_phi, n_force=n_force, flexible=bool(flexible),
        filtered=bool(filtered), momentum=bool(momentum), disturbance=bool(disturbance),
        n_plant=n_plant, n_ctrl=n_ctrl, n_obs=n_obs, size=n_plant + n_ctrl + n_obs,
        phi_hat=0, f_hat=n_phi, xi_hat=n_phi + m, p_dn=n_phi + m + n_force,
        qd_filtered=n_phi + m + 2 * n_force,
    )


class LogColumns(NamedTuple):
    """The column of each logged quantity in a log row (see the module docstring)."""

    width: int
    t: int
    p: np.ndarray
    """(m,): the tool position p per task axis [m]."""
    p_des: np.ndarray
    """(m,): the desired position p_d [m]."""
    force: np.ndarray
    """(m,): the true force F [N]."""
    f_hat: np.ndarray
    """(m,): the AFE's estimate F̂ [N]."""
    f_des: np.ndarray
    """(n_N,): the desired force F_d [N]."""
    xi_hat: np.ndarray
    """(n_N,): the compliance estimate Ξ̂ [m/N]."""
    xi_true: np.ndarray
    """(n_N,): the true compliance 1/K_e [m/N]."""
    phi_hat: np.ndarray
    """(n_φ,): the parameter estimates φ̂."""
    phi_true: np.ndarray
    """(n_φ,): the true parameters φ."""
    contact: int
    q: np.ndarray
    """(n,): joint angles [rad]."""
    qd: np.ndarray
    """(n,): joint velocities [rad/s]."""
    tau: np.ndarray
    """(n,): joint torques τ [N·m]."""
    f_mob: np.ndarray
    """(m,) or (0,): the momentum observer's F̂ [N]."""
    f_dob: np.ndarray
    """(m,) or (0,): the disturbance observer's F̂ [N]."""


def log_columns(task_axes: Sequence[str], force_axes: Sequence[int],
                adapted_names: Sequence[str], n: int, momentum: bool,
                disturbance: bool) -> tuple[list[str], LogColumns]:
    """(column names, :class:`LogColumns`) of a closed loop's log."""
    names: list[str] = []

    def add(*new: str) -> list[int]:
        start = len(names)
        names.extend(new)
        return list(range(start, len(names)))

    def ints(values: list[int]) -> np.ndarray:
        return np.array(values, dtype=np.int64)

    t = add("t")[0]
    p: list[int] = []
    p_des: list[int] = []
    force: list[int] = []
    f_hat: list[int] = []
    for a in task_axes:
        for column, i in zip((p, p_des, force, f_hat),
                             add(a, f"{a}_des", f"f_{a}", f"f_{a}_hat"), strict=True):
            column.append(i)
    f_des: list[int] = []
    xi_hat: list[int] = []
    xi_true: list[int] = []
    for k in force_axes:
        a = task_axes[k]
        for column, i in zip((f_des, xi_hat, xi_true),
                             add(f"f_{a}_des", f"xi_{a}_hat", f"xi_{a}_true"), strict=True):
            column.append(i)
    phi_hat: list[int] = []
    phi_true: list[int] = []
    for name in adapted_names:
        for column, i in zip((phi_hat, phi_true),
                             add(f"phi_{name}_hat", f"phi_{name}_true"), strict=True):
            column.append(i)
    contact = add("contact")[0]
    q: list[int] = []
    qd: list[int] = []
    tau: list[int] = []
    for j in range(1, n + 1):
        for column, i in zip((q, qd, tau), add(f"q_{j}", f"qd_{j}", f"tau_{j}"),
                             strict=True):
            column.append(i)
    f_mob = add(*[f"f_{a}_hat_mob" for a in task_axes]) if momentum else []
    f_dob = add(*[f"f_{a}_hat_dob" for a in task_axes]) if disturbance else []
    return names, LogColumns(
        width=len(names), t=t, p=ints(p), p_des=ints(p_des), force=ints(force),
        f_hat=ints(f_hat), f_des=ints(f_des), xi_hat=ints(xi_hat), xi_true=ints(xi_true),
        phi_hat=ints(phi_hat), phi_true=ints(phi_true), contact=contact, q=ints(q),
        qd=ints(qd), tau=ints(tau), f_mob=ints(f_mob), f_dob=ints(f_dob))


@njit_leaf
def scratch_size(rb: RobotArrays, param_rows: int, frames: int) -> int:
    """Floats of scratch enough for one evaluation of the closed loop's right-hand side
    (controller, plant, observers) of this robot with ``param_rows`` rows of Slotine–Li
    parameters, ``frames`` the robot's :func:`~afe_lab.model.kinematics.frames_size`
    (an argument: Python calls this function's body, and a compiled call inside it
    would load a function from numba's cache at every start); generous, the kernels
    need about a third of it.  :func:`~afe_lab.model.jit.take` raises if it is ever too
    small."""
    nj = rb.n_joints
    n = rb.n
    m = rb.m
    big = nj + n + m + 3
    return 1024 + 4 * frames + 48 * big * big + 4 * param_rows * (nj + n)
