"""The closed loop as one compiled ODE, and its fixed-step RK4 integrator.

State x = [plant | controller | observers] (:mod:`.layout`).  :func:`closed_loop_rhs_into`
measures the plant (q, q̇ with noise), runs the controller on that measurement, applies
its torque to the plant, and runs the observers on the same measurement and torque.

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
from typing import NamedTuple

import numpy as np

from ..model.arrays import RobotArrays
from ..model.jit import njit_inline, njit_kernel, njit_leaf, take
from ..model.kinematics import frames_size, take_frames, to_urdf_into, tool_frames_into
from ..model.smallmat import copy_into
from .controller import ControllerArrays, clamp_controller_state, control_law_into
from .environment import EnvironmentArrays
from .layout import LogColumns, StateLayout, scratch_size
from .observers import ObserverArrays, observers_rhs_into
from .plant import PlantArrays, measured_state, plant_rhs_into

DIVERGENCE_CAUSES = {
    1: "non-finite state",
    2: "joint speed exceeds sim.max_joint_speed",
    3: "force estimate exceeds sim.max_force",
    4: "contact force exceeds sim.max_force",
}


class StepSettings(NamedTuple):
    """How :func:`advance` steps and when it stops."""

    sampled: bool
    """A digital controller: τ and the controller's rates held over each step (ZOH)."""
    log_every: int
    """Log one row every this many steps."""
    noise: bool
    """Add the held velocity-noise samples to the measured q̇."""
    max_joint_speed: float
    """Divergence: |q̇| above this [rad/s]."""
    max_force: float
    """Divergence: |F| or |F̂| above this [N]."""


class Truth(NamedTuple):
    """The true values the log shows beside the estimates (the controller never sees
    them)."""

    compliance: np.ndarray
    """(n_N,): Ξ = 1/K_e per force axis [m/N]."""
    phi: np.ndarray
    """(n_φ,): the true adapted parameters φ."""


class LoopOutputs(NamedTuple):
    """What one evaluation of the closed loop's right-hand side writes."""

    dx: np.ndarray
    """dx/dt, the whole state's rate."""
    tau: np.ndarray
    """τ [N·m], the controller's torque."""
    dz: np.ndarray
    """The controller state's rate."""
    p: np.ndarray
    """p [m], the measured tool position."""
    p_des: np.ndarray
    """p_d [m]."""
    force: np.ndarray
    """F [N], the true contact force."""
    f_des: np.ndarray
    """F_dN [N]."""
    f_mob: np.ndarray
    """The momentum observer's F̂ [N]."""
    f_dob: np.ndarray
    """The disturbance observer's F̂ [N]."""


@njit_inline
def closed_loop_rhs_into(
    t: float, x: np.ndarray, noise: np.ndarray, rb: RobotArrays, pl: PlantArrays,
    env: EnvironmentArrays, ct: ControllerArrays, ob: ObserverArrays, lay: StateLayout,
    held_tau: np.ndarray, held_dz: np.ndarray, use_held: bool, scratch: np.ndarray,
    outs: LoopOutputs,
) -> bool:
    """The closed loop's right-hand side at (t, x); returns whether the tool is in contact.

    Writes ``outs``.  With ``use_held`` the torque and the controller's rates are
    ``held_tau`` and ``held_dz`` (zero-order hold) and τ, dz, p_d, F_d in ``outs`` are
    left as they are.
    """
    dx = outs.dx
    n, n_p, n_c = lay.n, lay.n_plant, lay.n_ctrl
    q, qd = measured_state(x, pl, n)
    qd_meas, c = take(scratch, 0, n)
    qu, c = take(scratch, c, rb.n_joints)
    fr, c = take_frames(rb, scratch, c)
    rest = scratch[c:]
    for i in range(n):
        qd_meas[i] = qd[i] + noise[i]
    to_urdf_into(rb, q, qu)
    tool_frames_into(rb, qu, fr)
    copy_into(fr.p, outs.p)
    link_side = not (pl.flexible and pl.motor_side)
    dx_c = dx[n_p : n_p + n_c]
    if use_held:
        torque = held_tau
        copy_into(held_dz, dx_c)
    else:
        control_law_into(t, q, qd_meas, x[n_p : n_p + n_c], rb, lay, ct, fr, rest, outs.tau,
                         dx_c, outs.p_des, outs.f_des)
        copy_into(dx_c, outs.dz)
        torque = outs.tau
    contact = plant_rhs_into(t, x[:n_p], torque, rb, pl, env, fr, link_side, rest, dx[:n_p],
                             outs.force)
    if ob.momentum or ob.disturbance:
        observers_rhs_into(q, qd_meas, torque, x[n_p + n_c :], rb, ob, rest, dx[n_p + n_c :],
                           outs.f_mob, outs.f_dob)
    else:  # no observer, no state of theirs: not a compiled call that passes ~20 arrays
        for a in range(lay.m):
            outs.f_mob[a] = 0.0
            outs.f_dob[a] = 0.0
    return contact


@njit_leaf
def take_outputs(scratch: np.ndarray, c: int, dx: np.ndarray,
                  lay: StateLayout) -> tuple[LoopOutputs, int]:
    """Room for :func:`closed_loop_rhs_into`'s outputs (dx given), from scratch."""
    n, n_c, m = lay.n, lay.n_ctrl, lay.m
    tau, c = take(scratch, c, n)
    dzc, c = take(scratch, c, n_c)
    p, c = take(scratch, c, m)
    p_des, c = take(scratch, c, m)
    force, c = take(scratch, c, m)
    fd, c = take(scratch, c, lay.n_force)
    f_mob, c = take(scratch, c, m)
    f_dob, c = take(scratch, c, m)
    return LoopOutputs(dx, tau, dzc, p, p_des, force, fd, f_mob, f_dob), c


def advance_scratch_size(rb: RobotArrays, lay: StateLayout, param_rows: int) -> int:
    """Floats of scratch :func:`advance` needs (``param_rows`` rows of Slotine–Li
    parameters)."""
    outputs = lay.n + lay.n_ctrl + 5 * lay.m + lay.n_force
    # the sizes' Python bodies: calling the compiled ones from here would load more
    # overloads from numba's cache at every start-up, for a few integer products
    frames = int(getattr(frames_size, "py_func", frames_size)(rb))
    kernels = getattr(scratch_size, "py_func", scratch_size)(rb, param_rows, frames)
    return (6 * lay.size + 2 * outputs + lay.n + 2 * lay.n + rb.n_joints
            + frames + int(kernels))


@njit_leaf
def _check(x: np.ndarray, force: np.ndarray, lay: StateLayout, settings: StepSettings) -> int:
    """0, or the divergence cause (:data:`DIVERGENCE_CAUSES`) of a state and its force."""
    n = lay.n
    for v in x:
        if not math.isfinite(v):
            return 1
    for i in range(n, 2 * n):
        if abs(x[i]) > settings.max_joint_speed:
            return 2
    i_f = lay.n_plant + lay.f_hat
    for a in range(lay.m):
        if abs(x[i_f + a]) > settings.max_force:
            return 3
    for v in force:
        if abs(v) > settings.max_force:
            return 4
    return 0


@njit_leaf
def log_row_into(row: np.ndarray, cols: LogColumns, t: float, x: np.ndarray, lay: StateLayout,
             out: LoopOutputs, truth: Truth, contact: bool, ob: ObserverArrays) -> None:
    """One log row (the columns of :func:`~afe_lab.loop.layout.log_columns`) at the start
    of a step (also the row of :mod:`.external`'s sampled loop)."""
    i_z = lay.n_plant
    row[cols.t] = t
    for a in range(lay.m):
        row[cols.p[a]] = out.p[a]
        row[cols.p_des[a]] = out.p_des[a]
        row[cols.force[a]] = out.force[a]
        row[cols.f_hat[a]] = x[i_z + lay.f_hat + a]
    for j in range(lay.n_force):
        row[cols.f_des[j]] = out.f_des[j]
        row[cols.xi_hat[j]] = x[i_z + lay.xi_hat + j]
        row[cols.xi_true[j]] = truth.compliance[j]
    for j in range(lay.n_phi):
        row[cols.phi_hat[j]] = x[i_z + lay.phi_hat + j]
        row[cols.phi_true[j]] = truth.phi[j]
    row[cols.contact] = 1.0 if contact else 0.0
    for i in range(lay.n):
        row[cols.q[i]] = x[i]
        row[cols.qd[i]] = x[lay.n + i]
        row[cols.tau[i]] = out.tau[i]
    if ob.momentum:
        for a in range(lay.m):
            row[cols.f_mob[a]] = out.f_mob[a]
    if ob.disturbance:
        for a in range(lay.m):
            row[cols.f_dob[a]] = out.f_dob[a]


@njit_leaf
def stage_state_into(xs: np.ndarray, x: np.ndarray, h: float, k: np.ndarray) -> None:
    """xs = x + h·k: the state at which the next RK4 stage is evaluated."""
    for i in range(x.shape[0]):
        xs[i] = x[i] + h * k[i]


@njit_leaf
def rk4_state_into(x_new: np.ndarray, x: np.ndarray, dt: float, k1: np.ndarray,
                   k2: np.ndarray, k3: np.ndarray, k4: np.ndarray) -> None:
    """x_new = x + dt/6 · (k1 + 2 (k2 + k3) + k4): the classical RK4 step."""
    sixth = dt / 6.0
    for i in range(x.shape[0]):
        x_new[i] = x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@njit_leaf
def keep_peak_into(peak: np.ndarray, tau: np.ndarray) -> None:
    """peak = max(peak, |τ|), joint by joint."""
    for i in range(peak.shape[0]):
        if abs(tau[i]) > peak[i]:
            peak[i] = abs(tau[i])


@njit_kernel
def advance(
    x: np.ndarray, step0: int, n_steps: int, dt: float, t_end: float, rb: RobotArrays,
    pl: PlantArrays, env: EnvironmentArrays, ct: ControllerArrays, ob: ObserverArrays,
    lay: StateLayout, settings: StepSettings, noise: np.ndarray, noise_k0: int,
    noise_rate: float, log: np.ndarray, log_pos: int, cols: LogColumns, truth: Truth,
    peak_tau: np.ndarray, scratch: np.ndarray,
) -> tuple[int, int, int, int]:
    """Integrate in place; returns (status, steps taken, rows logged, divergence cause).

    ``log`` is written from row ``log_pos``; ``scratch`` holds every temporary
    (:func:`advance_scratch_size` floats).  Time of step k is k·dt (no drift).
    """
    n, n_p, n_c = lay.n, lay.n_plant, lay.n_ctrl
    n_x = x.shape[0]
    sampled = settings.sampled
    log_every = settings.log_every
    k1, c = take(scratch, 0, n_x)
    k2, c = take(scratch, c, n_x)
    k3, c = take(scratch, c, n_x)
    k4, c = take(scratch, c, n_x)
    xs, c = take(scratch, c, n_x)
    x_new, c = take(scratch, c, n_x)
    first, c = take_outputs(scratch, c, k1, lay)
    later, c = take_outputs(scratch, c, k2, lay)
    zero_noise, c = take(scratch, c, n)
    nothing, c = take(scratch, c, 0)
    rest = scratch[c:]
    for i in range(n):
        zero_noise[i] = 0.0
    tau, dzc, force = first.tau, first.dz, first.force
    out2 = later
    # stages 2–4 share every output but their own k
    out3 = LoopOutputs(k3, later.tau, later.dz, later.p, later.p_des, later.force,
                       later.f_des, later.f_mob, later.f_dob)
    out4 = LoopOutputs(k4, later.tau, later.dz, later.p, later.p_des, later.force,
                       later.f_des, later.f_mob, later.f_dob)
    rows = 0
    for s in range(n_steps):
        k = step0 + s
        t = k * dt
        if t >= t_end - 1e-9 * dt:
            return 1, s, rows, 0
        if settings.noise:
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
        half = 0.5 * dt
        # the four stages through one call site, where closed_loop_rhs_into is inlined
        for stage in range(4):
            if stage == 0:
                t_s, x_s, nz_s, out = t, x, nz, first
                held_tau, held_dz, hold = nothing, nothing, False  # never held
            else:
                held_tau, held_dz, hold = tau, dzc, sampled
                if stage == 1:
                    t_s, x_s, nz_s, out = t + half, xs, nz_mid, out2
                elif stage == 2:
                    t_s, x_s, nz_s, out = t + half, xs, nz_mid, out3
                else:
                    t_s, x_s, nz_s, out = t + dt, xs, nz_end, out4
            in_contact = closed_loop_rhs_into(t_s, x_s, nz_s, rb, pl, env, ct, ob, lay,
                                              held_tau, held_dz, hold, rest, out)
            if stage == 0:
                cause = _check(x, force, lay, settings)
                if cause:
                    return 2, s, rows, cause
                if k % log_every == 0:
                    if log_pos + rows >= log.shape[0]:
                        return 3, s, rows, 0
                    log_row_into(log[log_pos + rows], cols, t, x, lay, first, truth,
                                 in_contact, ob)
                    rows += 1
                keep_peak_into(peak_tau, tau)
            if stage < 3:  # the next stage's state, from this stage's rate
                stage_state_into(xs, x, dt if stage == 2 else half, out.dx)
        rk4_state_into(x_new, x, dt, k1, k2, k3, k4)
        if sampled:
            for i in range(n_p, n_p + n_c):
                x_new[i] = x[i] + dt * dzc[i - n_p]
        clamp_controller_state(x_new[n_p : n_p + n_c], lay, ct)
        cause = _check(x_new, nothing, lay, settings)
        if cause:
            return 2, s, rows, cause + 10  # +10: found in the state at t + dt
        copy_into(x_new, x)
    return 0, n_steps, rows, 0
