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

from .controller import clamp_controller_state, control_law
from .dynamics import to_urdf, tool_frames
from .jit import njit, njit_leaf
from .observers import observers_rhs
from .plant import measured_state, plant_rhs

DIVERGENCE_CAUSES = {
    1: "non-finite state",
    2: "joint speed exceeds sim.max_joint_speed",
    3: "force estimate exceeds sim.max_force",
    4: "contact force exceeds sim.max_force",
}


@njit
def closed_loop_rhs(
    t: float, x: np.ndarray, noise: np.ndarray, rb: tuple, pl: tuple, env: tuple,  # type: ignore[type-arg]
    ct: tuple, ob: tuple, sizes: np.ndarray, held_tau: np.ndarray, held_dz: np.ndarray,  # type: ignore[type-arg]
    use_held: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool,
           np.ndarray, np.ndarray, np.ndarray]:
    """(dx/dt, τ, dz_controller, p, p_d, F, contact, F_d, F̂_mob, F̂_dob)."""
    n, n_p, n_c = sizes[0], sizes[1], sizes[2]
    q, qd = measured_state(x, pl, n)
    qd_meas = qd + noise
    zc = x[n_p : n_p + n_c]
    link_side = not (pl[1][0] and pl[1][1])
    frames = tool_frames(rb, to_urdf(rb, q))
    if use_held:
        tau = held_tau
        dzc = held_dz
        m = sizes[3]
        p = np.zeros(m)
        p_des = np.zeros(m)
        fd = np.zeros(0)
    else:
        tau, dzc, p, p_des, fd = control_law(t, q, qd_meas, zc, rb, ct, frames)
    dxp, force, contact = plant_rhs(t, x[:n_p], tau, rb, pl, env, frames, link_side)
    dx = np.empty(x.shape[0])
    dx[:n_p] = dxp
    dx[n_p : n_p + n_c] = dzc
    dzo, f_mob, f_dob = observers_rhs(q, qd_meas, tau, x[n_p + n_c :], rb, ob)
    dx[n_p + n_c :] = dzo
    return dx, tau, dzc, p, p_des, force, contact, fd, f_mob, f_dob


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


@njit
def advance(
    x: np.ndarray, step0: int, n_steps: int, dt: float, t_end: float, rb: tuple, pl: tuple,  # type: ignore[type-arg]
    env: tuple, ct: tuple, ob: tuple, sizes: np.ndarray, flags: np.ndarray,  # type: ignore[type-arg]
    limits: np.ndarray, noise: np.ndarray, noise_k0: int, noise_rate: float,
    log: np.ndarray, log_pos: int, truth: np.ndarray, peak_tau: np.ndarray,
) -> tuple[int, int, int, int]:
    """Integrate in place; returns (status, steps taken, rows logged, divergence cause).

    ``flags`` = [sampled, log_every, noise on]; ``truth`` = [Ξ per force axis, φ true];
    ``log`` is written from row ``log_pos``.  Time of step k is k·dt (no drift).
    """
    n, n_p, n_c, m = sizes[0], sizes[1], sizes[2], sizes[3]
    n_n = ct[0][1]
    n_phi = ct[0][5]
    i_f = n_p + n_phi
    sampled = flags[0] == 1
    log_every = flags[1]
    noise_on = flags[2] == 1
    empty = np.zeros(0)
    zero_noise = np.zeros(n)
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
        k1, tau, dzc, p, p_des, force, contact, fd, f_mob, f_dob = closed_loop_rhs(
            t, x, nz, rb, pl, env, ct, ob, sizes, empty, empty, False)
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
        k2 = closed_loop_rhs(t + 0.5 * dt, x + (0.5 * dt) * k1, nz_mid, rb, pl, env, ct, ob,
                             sizes, tau, dzc, sampled)[0]
        k3 = closed_loop_rhs(t + 0.5 * dt, x + (0.5 * dt) * k2, nz_mid, rb, pl, env, ct, ob,
                             sizes, tau, dzc, sampled)[0]
        k4 = closed_loop_rhs(t + dt, x + dt * k3, nz_end, rb, pl, env, ct, ob,
                             sizes, tau, dzc, sampled)[0]
        x_new = x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if sampled:
            x_new[n_p : n_p + n_c] = x[n_p : n_p + n_c] + dt * dzc
        zc = x_new[n_p : n_p + n_c]
        clamp_controller_state(zc, ct, m)
        x_new[n_p : n_p + n_c] = zc
        cause = _check(x_new, empty, sizes, limits)
        if cause:
            return 2, s, rows, cause + 10  # +10: found in the state at t + dt
        x[:] = x_new
    return 0, n_steps, rows, 0
