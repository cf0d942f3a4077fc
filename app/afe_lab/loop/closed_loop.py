"""The closed loop as one compiled ODE, and its fixed-step RK4 integrator.

State x = [plant | controller | observers].  :func:`closed_loop_rhs` measures the plant
(q, q̇ with noise), runs the controller on that measurement, applies its torque to the
plant, and runs the observers on the same measurement and torque.

:func:`advance` takes up to ``n_steps`` classical Runge–Kutta steps of size dt:

* continuous control (the paper's simulations): the controller is evaluated at each
  of the four stages and its adaptive states are integrated with the plant;
* sampled control: the torque and the controller's state rates of the first stage
  are held over the step (zero-order hold; the controller state advances by Euler).

It logs a row every ``log_every`` steps from the first-stage evaluation (the state at
the start of the step, the controller's outputs there, the true force), keeps the
peak |τ| per joint, and stops on divergence before writing a bad state: a non-finite
state, |q̇| > max_joint_speed, or |F|, |F̂| > max_force.

Status codes: 0 running (n_steps done), 1 reached t_end, 2 diverged (cause: 1 non-finite,
2 joint speed, 3 force estimate, 4 contact force; +10 when found in the state after the
step), 3 the log buffer is full.  Velocity noise is a held sample: each stage uses the
sample in force at its time (the left limit at t + dt).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.jit import njit_kernel, njit_leaf, take
from ..model.kinematics import frames_size, take_frames, to_urdf_into, tool_frames_into
from ..model.smallmat import copy_into
from .controller import clamp_controller_state, control_law_into
from .layout import scratch_size
from .observers import observers_rhs_into
from .plant import measured_state, plant_rhs_into

DIVERGENCE_CAUSES = {
    1: "non-finite state",
    2: "joint speed exceeds sim.max_joint_speed",
    3: "force estimate exceeds sim.max_force",
    4: "contact force exceeds sim.max_force",
}


@njit_kernel
def closed_loop_rhs_into(
    t: float, x: np.ndarray, noise: np.ndarray, rb: tuple, pl: tuple, env: tuple,  # type: ignore[type-arg]
    ct: tuple, ob: tuple, sizes: np.ndarray, held_tau: np.ndarray, held_dz: np.ndarray,  # type: ignore[type-arg]
    use_held: bool, scratch: np.ndarray, outs: tuple,  # type: ignore[type-arg]
) -> bool:
    """The closed loop's right-hand side at (t, x); returns whether the tool is in contact.

    Writes ``outs`` = (dx/dt, τ, dz_controller/dt, p, p_d, F, F_d, F̂_mob, F̂_dob).  With
    ``use_held`` the torque and the controller's rates are ``held_tau`` and ``held_dz``
    (zero-order hold) and τ, dz, p_d, F_d in ``outs`` are left as they are.
    """
    dx, tau, dzc, p, p_des, force, fd, f_mob, f_dob = outs
    n, n_p, n_c = sizes[0], sizes[1], sizes[2]
    nj = rb[1].shape[0]
    q, qd = measured_state(x, pl, n)
    qd_meas, c = take(scratch, 0, n)
    qu, c = take(scratch, c, nj)
    fr, c = take_frames(rb, scratch, c)
    rest = scratch[c:]
    for i in range(n):
        qd_meas[i] = qd[i] + noise[i]
    to_urdf_into(rb, q, qu)
    tool_frames_into(rb, qu, fr)
    copy_into(fr[0], p)
    link_side = not (pl[1][0] and pl[1][1])
    dx_c = dx[n_p : n_p + n_c]
    if use_held:
        torque = held_tau
        copy_into(held_dz, dx_c)
    else:
        control_law_into(t, q, qd_meas, x[n_p : n_p + n_c], rb, ct, fr, rest, tau, dx_c,
                         p_des, fd)
        copy_into(dx_c, dzc)
        torque = tau
    contact = plant_rhs_into(t, x[:n_p], torque, rb, pl, env, fr, link_side, rest, dx[:n_p],
                             force)
    observers_rhs_into(q, qd_meas, torque, x[n_p + n_c :], rb, ob, rest, dx[n_p + n_c :],
                       f_mob, f_dob)
    return contact


@njit_leaf
def _take_outputs(scratch: np.ndarray, c: int, dx: np.ndarray, sizes: np.ndarray,
                  n_n: int) -> tuple:  # type: ignore[type-arg]
    """Room for :func:`closed_loop_rhs_into`'s outputs (dx given), from scratch."""
    n, n_c, m = sizes[0], sizes[2], sizes[3]
    tau, c = take(scratch, c, n)
    dzc, c = take(scratch, c, n_c)
    p, c = take(scratch, c, m)
    p_des, c = take(scratch, c, m)
    force, c = take(scratch, c, m)
    fd, c = take(scratch, c, n_n)
    f_mob, c = take(scratch, c, m)
    f_dob, c = take(scratch, c, m)
    return (dx, tau, dzc, p, p_des, force, fd, f_mob, f_dob), c


def advance_scratch_size(rb: tuple, sizes: np.ndarray, n_x: int, n_force: int,  # type: ignore[type-arg]
                         param_rows: int) -> int:
    """Floats of scratch :func:`advance` needs (``n_force`` force-controlled axes,
    ``param_rows`` rows of Slotine–Li parameters)."""
    n, n_c, m = int(sizes[0]), int(sizes[2]), int(sizes[3])
    nj = rb[1].shape[0]
    outputs = n + n_c + 5 * m + n_force
    return (6 * n_x + 2 * outputs + n + 2 * n + nj + int(frames_size(rb))
            + int(scratch_size(rb, param_rows)))
@njit_leaf
def _check(x: np.ndarray, force: np.ndarray, sizes: np.ndarray, limits: np.ndarray) -> int:
    n, n_p = sizes[0], sizes[1]
    for v in x:
        if not math.isfinite(v):
            return 1
    for i in range(n, 2 * n):
        if abs(x[i]) > limits[0]:
            return 2
    i_f = n_p + sizes[4]
    for a in range(sizes[3]):
        if abs(x[i_f + a]) > limits[1]:
            return 3
    for v in force:
        if abs(v) > limits[1]:
            return 4
    return 0


@njit_kernel
def advance(
    x: np.ndarray, step0: int, n_steps: int, dt: float, t_end: float, rb: tuple, pl: tuple,  # type: ignore[type-arg]
    env: tuple, ct: tuple, ob: tuple, sizes: np.ndarray, flags: np.ndarray,  # type: ignore[type-arg]
    limits: np.ndarray, noise: np.ndarray, noise_k0: int, noise_rate: float,
    log: np.ndarray, log_pos: int, truth: np.ndarray, peak_tau: np.ndarray,
    scratch: np.ndarray,
) -> tuple[int, int, int, int]:
    """Integrate in place; returns (status, steps taken, rows logged, divergence cause).

    ``flags`` = [sampled, log_every, noise on]; ``truth`` = [Ξ per force axis, φ true];
    ``log`` is written from row ``log_pos``; ``scratch`` holds every temporary
    (:func:`advance_scratch_size` floats).  Time of step k is k·dt (no drift).
    """
    n, n_p, n_c, m = sizes[0], sizes[1], sizes[2], sizes[3]
    n_x = x.shape[0]
    n_n = ct[0][1]
    n_phi = ct[0][5]
    i_f = n_p + n_phi
    sampled = flags[0] == 1
    log_every = flags[1]
    noise_on = flags[2] == 1
    k1, c = take(scratch, 0, n_x)
    k2, c = take(scratch, c, n_x)
    k3, c = take(scratch, c, n_x)
    k4, c = take(scratch, c, n_x)
    xs, c = take(scratch, c, n_x)
    x_new, c = take(scratch, c, n_x)
    first, c = _take_outputs(scratch, c, k1, sizes, n_n)
    later, c = _take_outputs(scratch, c, k2, sizes, n_n)
    zero_noise, c = take(scratch, c, n)
    nothing, c = take(scratch, c, 0)
    rest = scratch[c:]
    for i in range(n):
        zero_noise[i] = 0.0
    tau, dzc, p, p_des, force, fd, f_mob, f_dob = (
        first[1], first[2], first[3], first[4], first[5], first[6], first[7], first[8])
    out2 = later
    out3 = (k3, later[1], later[2], later[3], later[4], later[5], later[6], later[7], later[8])
    out4 = (k4, later[1], later[2], later[3], later[4], later[5], later[6], later[7], later[8])
    rows = 0
    for s in range(n_steps):
        k = step0 + s
        t = k * dt
        if t >= t_end - 1e-9 * dt:
            return 1, s, rows, 0
        if noise_on:
            idx = int(math.floor(t * noise_rate + 1e-9)) - noise_k0
            nz = noise[idx]
            idx_mid = int(math.floor((t + 0.5 * dt) * noise_rate + 1e-9)) - noise_k0
            nz_mid = noise[idx_mid]
            idx_end = int(math.floor((t + dt) * noise_rate - 1e-9)) - noise_k0  # left limit
            nz_end = noise[idx_end]
        else:
            nz = zero_noise
            nz_mid = zero_noise
            nz_end = zero_noise
        contact = closed_loop_rhs_into(t, x, nz, rb, pl, env, ct, ob, sizes, nothing, nothing,
                                       False, rest, first)
        cause = _check(x, force, sizes, limits)
        if cause:
            return 2, s, rows, cause
        if k % log_every == 0:
            if log_pos + rows >= log.shape[0]:
                return 3, s, rows, 0
            row = log[log_pos + rows]
            c = 0
            row[c] = t
            c += 1
            for a in range(m):
                row[c] = p[a]
                row[c + 1] = p_des[a]
                row[c + 2] = force[a]
                row[c + 3] = x[i_f + a]
                c += 4
            for j in range(n_n):
                row[c] = fd[j]
                row[c + 1] = x[n_p + n_phi + m + j]
                row[c + 2] = truth[j]
                c += 3
            for j in range(n_phi):
                row[c] = x[n_p + j]
                row[c + 1] = truth[n_n + j]
                c += 2
            row[c] = 1.0 if contact else 0.0
            c += 1
            for i in range(n):
                row[c] = x[i]
                row[c + 1] = x[n + i]
                row[c + 2] = tau[i]
                c += 3
            if ob[0][0]:
                for a in range(m):
                    row[c] = f_mob[a]
                    c += 1
            if ob[0][1]:
                for a in range(m):
                    row[c] = f_dob[a]
                    c += 1
            rows += 1
        for i in range(n):
            if abs(tau[i]) > peak_tau[i]:
                peak_tau[i] = abs(tau[i])
        half = 0.5 * dt
        for i in range(n_x):
            xs[i] = x[i] + half * k1[i]
        closed_loop_rhs_into(t + half, xs, nz_mid, rb, pl, env, ct, ob, sizes, tau, dzc,
                             sampled, rest, out2)
        for i in range(n_x):
            xs[i] = x[i] + half * k2[i]
        closed_loop_rhs_into(t + half, xs, nz_mid, rb, pl, env, ct, ob, sizes, tau, dzc,
                             sampled, rest, out3)
        for i in range(n_x):
            xs[i] = x[i] + dt * k3[i]
        closed_loop_rhs_into(t + dt, xs, nz_end, rb, pl, env, ct, ob, sizes, tau, dzc,
                             sampled, rest, out4)
        sixth = dt / 6.0
        for i in range(n_x):
            x_new[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        if sampled:
            for i in range(n_p, n_p + n_c):
                x_new[i] = x[i] + dt * dzc[i - n_p]
        clamp_controller_state(x_new[n_p : n_p + n_c], ct, m)
        cause = _check(x_new, nothing, sizes, limits)
        if cause:
            return 2, s, rows, cause + 10  # +10: found in the state at t + dt
        copy_into(x_new, x)
    return 0, n_steps, rows, 0
