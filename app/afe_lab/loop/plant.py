"""The true world: the robot with its true parameters, the environment, joint
flexibility and the velocity sensor.  The controller never reads any of this; only the
integrator (to advance it) and the log (to plot the truth) do.

Rigid plant, eq. (1):  M(q) q̈ + C(q, q̇) q̇ + g(q) + B(q̇) + Jᵀ F = τ,

with the joint friction B(q̇) of (1), viscous + Coulomb per joint (:mod:`.friction`:
B_i = B_v,i q̇_i + B_c,i sgn(q̇_i), sgn(0) = 0, no smoothing; zero by default), acting on
the link side, where (36) puts it too.

Flexible joints, eq. (36), with its signs made consistent.  The printed motor equation
I_m q̈_m + B_m(q̇ − q̇_m) + K_m(q − q_m) = τ has the joint spring (and damper) pushing the
motor away from the link, while the printed link equation's K(q − q_m) has the physical
sign and no damper: taken literally the joint deflection is unstable, or at best
anti-damped (:func:`afe_lab.analysis.linear.flexible_joint_eigenvalues`).  The code
uses the physical sign on both sides, and the damping on the deflection rate on both
sides, so the joint dissipates energy:

    M q̈ + C q̇ + g + B(q̇) + Jᵀ F + K_m (q − q_m) + B_m (q̇ − q̇_m) = 0
    I_m q̈_m + K_m (q_m − q) + B_m (q̇_m − q̇) = τ

The encoders read the motor side (``measured = "motor"``, as on a real arm) or the link.

Velocity noise: white, standard deviation σ, sampled at ``rate`` and held for 1/rate;
the k-th sample is a pure function of (seed, k), so a run is deterministic whatever the
step size or how the run is cut into chunks.

The compiled loop reads the plant from :class:`PlantArrays`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..model.arrays import RobotArrays
from ..model.jit import c_view, njit, njit_kernel, njit_leaf, take
from ..model.kinematics import ToolFrames, frames_size, take_frames, to_urdf_into, tool_frames_into
from ..model.linalg import solve_spd_into
from ..model.rnea import mass_and_bias_into
from ..model.smallmat import mtv_into, mv_into
from .environment import EnvironmentArrays, environment_force_into
from .friction import joint_friction
from .layout import scratch_size


class PlantArrays(NamedTuple):
    """The true plant: what only the integrator and the log may read."""

    pi: np.ndarray
    """The true inertial parameters, 10 per URDF body (pinocchio's order)."""
    flexible: bool
    """Joint flexibility, eq. (36)."""
    motor_side: bool
    """The encoders read the motor angles q_m (else the link angles q)."""
    K_m: np.ndarray
    """(n,) joint stiffness [N·m/rad]."""
    B_m: np.ndarray
    """(n,) joint damping [N·m·s/rad]."""
    I_m: np.ndarray
    """(n,) motor inertia [kg·m²]."""
    friction: bool
    """Joint friction B(q̇) of (1) (some coefficient non-zero)."""
    B_v: np.ndarray
    """(n,) viscous joint friction [N·m·s/rad]."""
    B_c: np.ndarray
    """(n,) Coulomb joint friction [N·m]."""


def plant_arrays(pi: np.ndarray, n: int, flexible: bool = False, motor_side: bool = True,
                 K_m: np.ndarray | None = None, B_m: np.ndarray | None = None,
                 I_m: np.ndarray | None = None, B_v: np.ndarray | None = None,
                 B_c: np.ndarray | None = None) -> PlantArrays:
    """:class:`PlantArrays`: rigid (the flexibility's arrays zero) or flexible, with the
    joint friction B_v, B_c (default none)."""
    zero = np.zeros(n)
    b_v = zero.copy() if B_v is None else np.asarray(B_v, dtype=float)
    b_c = zero.copy() if B_c is None else np.asarray(B_c, dtype=float)
    friction = bool(np.any(b_v != 0.0) or np.any(b_c != 0.0))
    if not flexible:
        return PlantArrays(np.asarray(pi, dtype=float), False, False, zero, zero.copy(),
                           zero.copy(), friction, b_v, b_c)
    return PlantArrays(np.asarray(pi, dtype=float), True, bool(motor_side),
                       np.asarray(K_m, dtype=float), np.asarray(B_m, dtype=float),
                       np.asarray(I_m, dtype=float), friction, b_v, b_c)


def noise_samples(sigma: float, seed: int, k0: int, count: int, n: int,
                  chunk: int = 4096) -> np.ndarray:
    """Samples k0 … k0+count−1 of the white velocity noise [rad/s] (count × n)."""
    out = np.empty((count, n))
    k = k0
    filled = 0
    while filled < count:
        c, i = divmod(k, chunk)
        block = sigma * np.random.default_rng([seed, c]).standard_normal((chunk, n))
        take = min(chunk - i, count - filled)
        out[filled : filled + take] = block[i : i + take]
        filled += take
        k += take
    return out


def noise_index(t: float, rate: float) -> int:
    return int(math.floor(t * rate + 1e-9))


@njit_kernel
def plant_rhs_into(
    t: float, x: np.ndarray, tau: np.ndarray, rb: RobotArrays, pl: PlantArrays,
    env: EnvironmentArrays, frames: ToolFrames, have_frames: bool, scratch: np.ndarray,
    dx: np.ndarray, force: np.ndarray,
) -> bool:
    """dx = dx/dt and force = F [N] of the plant state x under joint torques τ [N·m];
    returns whether the tool is in contact.

    ``frames`` (:func:`~afe_lab.model.kinematics.tool_frames_into` at the link angles) is reused
    when ``have_frames``: the controller's measurement is the link side, the same q.
    """
    n = rb.n
    nj = rb.n_joints
    q = x[:n]
    qd = x[n : 2 * n]
    c = 0
    if have_frames:
        fr = frames
    else:
        fr, c = take_frames(rb, scratch, c)
        qu, c = take(scratch, c, nj)
        to_urdf_into(rb, q, qu)
        tool_frames_into(rb, qu, fr)
    p, jac, rrel = fr.p, fr.jacobian, fr.rotations
    m = p.shape[0]
    qdu, c = take(scratch, c, nj)
    pdot, c = take(scratch, c, m)
    mass, c = take(scratch, c, n * n)
    mass = c_view(mass, (n, n))
    bias, c = take(scratch, c, n)
    jtf, c = take(scratch, c, n)
    rhs, c = take(scratch, c, n)
    rest = scratch[c:]
    to_urdf_into(rb, qd, qdu)
    mv_into(jac, qd, pdot)
    contact = environment_force_into(t, p, pdot, env, force)
    mass_and_bias_into(rb, rrel, qdu, pl.pi, rest, mass, bias)
    mtv_into(jac, force, jtf)
    for i in range(n):
        dx[i] = qd[i]
    if pl.flexible:
        for i in range(n):
            # spring = K_m (q_m − q) + B_m (q̇_m − q̇)
            spring = pl.K_m[i] * (x[2 * n + i] - q[i]) + pl.B_m[i] * (x[3 * n + i] - qd[i])
            rhs[i] = spring - jtf[i] - bias[i]
            dx[2 * n + i] = x[3 * n + i]
            dx[3 * n + i] = (tau[i] - spring) / pl.I_m[i]
    else:
        for i in range(n):
            rhs[i] = tau[i] - jtf[i] - bias[i]
    if pl.friction:
        for i in range(n):
            rhs[i] -= joint_friction(pl.B_v[i], pl.B_c[i], qd[i])  # B(q̇) of (1)
    solve_spd_into(mass, rhs, rest, dx[n : 2 * n])
    return contact


@njit
def plant_rhs(
    t: float, x: np.ndarray, tau: np.ndarray, rb: RobotArrays, pl: PlantArrays,
    env: EnvironmentArrays, frames: ToolFrames, have_frames: bool,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """(dx/dt, F [N], in contact): :func:`plant_rhs_into`, in new arrays."""
    dx = np.empty(x.shape[0])
    force = np.empty(rb.m)
    contact = plant_rhs_into(t, x, tau, rb, pl, env, frames, have_frames,
                             np.empty(scratch_size(rb, 1, frames_size(rb))), dx, force)
    return dx, force, contact


@njit_leaf
def measured_state(x: np.ndarray, pl: PlantArrays, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) where the encoders are: link side, or motor side with flexible joints."""
    if pl.flexible and pl.motor_side:
        return x[2 * n : 3 * n], x[3 * n : 4 * n]
    return x[:n], x[n : 2 * n]
