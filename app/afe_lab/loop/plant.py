"""The true world: the robot with its true parameters, the environment, joint
flexibility and the velocity sensor.  The controller never reads any of this; only the
integrator (to advance it) and the log (to plot the truth) do.

Rigid plant, eq. (1):  M(q) q̈ + C(q, q̇) q̇ + g(q) + Jᵀ F = τ.

Flexible joints, eq. (36), with its signs made consistent.  The printed motor equation
I_m q̈_m + B_m(q̇ − q̇_m) + K_m(q − q_m) = τ has the joint spring pushing the motor away
from the link (unstable for any K_m > 0), while the printed link equation's K(q − q_m)
has the physical sign; the code uses the physical sign on both sides, and the
damping on the deflection rate on both sides, so the joint dissipates energy:

    M q̈ + C q̇ + g + Jᵀ F + K_m (q − q_m) + B_m (q̇ − q̇_m) = 0
    I_m q̈_m + K_m (q_m − q) + B_m (q̇_m − q̇) = τ

The encoders read the motor side (``measured = "motor"``, as on a real arm) or the link.

Velocity noise: white, standard deviation σ, sampled at ``rate`` and held for 1/rate;
the k-th sample is a pure function of (seed, k), so a run is deterministic whatever the
step size or how the run is cut into chunks.

Encoded for the compiled loop as ``pl`` = (π_true, flex ints [enabled, motor-side],
flex floats [K_m (n), B_m (n), I_m (n)]).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.jit import njit, njit_kernel, njit_leaf, take
from ..model.kinematics import take_frames, to_urdf_into, tool_frames_into
from ..model.linalg import solve_spd_into
from ..model.rnea import mass_and_bias_into
from ..model.smallmat import mtv_into, mv_into
from .environment import environment_force_into
from .layout import scratch_size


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


@njit
def plant_state_size(pl: tuple, n: int) -> int:  # type: ignore[type-arg]
    return 4 * n if pl[1][0] else 2 * n


@njit_kernel
def plant_rhs_into(
    t: float, x: np.ndarray, tau: np.ndarray, rb: tuple, pl: tuple, env: tuple,  # type: ignore[type-arg]
    frames: tuple, have_frames: bool, scratch: np.ndarray, dx: np.ndarray,  # type: ignore[type-arg]
    force: np.ndarray,
) -> bool:
    """dx = dx/dt and force = F [N] of the plant state x under joint torques τ [N·m];
    returns whether the tool is in contact.

    ``frames`` (:func:`~afe_lab.dynamics.tool_frames_into` at the link angles) is reused
    when ``have_frames``: the controller's measurement is the link side, the same q.
    """
    n = rb[9].shape[1]
    nj = rb[1].shape[0]
    pi_true, flex_i, flex_f = pl[0], pl[1], pl[2]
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
    p, jac, rrel = fr[0], fr[1], fr[2]
    m = p.shape[0]
    qdu, c = take(scratch, c, nj)
    pdot, c = take(scratch, c, m)
    mass, c = take(scratch, c, n * n)
    mass = mass.reshape((n, n))
    bias, c = take(scratch, c, n)
    jtf, c = take(scratch, c, n)
    rhs, c = take(scratch, c, n)
    rest = scratch[c:]
    to_urdf_into(rb, qd, qdu)
    mv_into(jac, qd, pdot)
    contact = environment_force_into(t, p, pdot, env, force)
    mass_and_bias_into(rb, rrel, qdu, pi_true, rest, mass, bias)
    mtv_into(jac, force, jtf)
    for i in range(n):
        dx[i] = qd[i]
    if flex_i[0]:
        for i in range(n):
            # spring = K_m (q_m − q) + B_m (q̇_m − q̇)
            spring = flex_f[i] * (x[2 * n + i] - q[i]) + flex_f[n + i] * (x[3 * n + i] - qd[i])
            rhs[i] = spring - jtf[i] - bias[i]
            dx[2 * n + i] = x[3 * n + i]
            dx[3 * n + i] = (tau[i] - spring) / flex_f[2 * n + i]
    else:
        for i in range(n):
            rhs[i] = tau[i] - jtf[i] - bias[i]
    solve_spd_into(mass, rhs, rest, dx[n : 2 * n])
    return contact


@njit
def plant_rhs(
    t: float, x: np.ndarray, tau: np.ndarray, rb: tuple, pl: tuple, env: tuple,  # type: ignore[type-arg]
    frames: tuple, have_frames: bool,  # type: ignore[type-arg]
) -> tuple[np.ndarray, np.ndarray, bool]:
    """(dx/dt, F [N], in contact): :func:`plant_rhs_into`, in new arrays."""
    dx = np.empty(x.shape[0])
    force = np.empty(rb[8].shape[0])
    contact = plant_rhs_into(t, x, tau, rb, pl, env, frames, have_frames,
                             np.empty(scratch_size(rb, 1)), dx, force)
    return dx, force, contact


@njit_leaf
def measured_state(x: np.ndarray, pl: tuple, n: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[type-arg]
    """(q, q̇) where the encoders are: link side, or motor side with flexible joints."""
    if pl[1][0] and pl[1][1]:
        return x[2 * n : 3 * n], x[3 * n : 4 * n]
    return x[:n], x[n : 2 * n]
