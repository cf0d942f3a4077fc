"""One sampled step of the closed loop whose controller (or observer) is Python code
outside the kernel: a student's controller (:mod:`afe_lab.exercises`).

The timing is the sampled mode of :mod:`.closed_loop` (a digital controller at 1/dt Hz):
at t_k the controller reads the measurement (q, q̇ + the held noise sample, at the
encoders' side), its torque τ_k is held over [t_k, t_k + dt) while RK4 integrates the
plant and the comparison observers, and its own state advances however it likes (the
built-in law: by Euler, dt × its rate at the sample, then F̂_N clamped to its sign).

:func:`external_step` takes one such step with τ_k given (``builtin = False``) or
computed by the built-in law (``builtin = True``: a student's *observer* beside the
built-in controller).  The log row at t_k is the built-in one, column for column
(:func:`~afe_lab.loop.layout.log_columns`), with the estimates the Python controller
reported for t_k (F̂, Ξ̂_N, φ̂, p_dN: the state it used for τ_k) written into the
controller part of the state first, so that the row, the divergence checks and the
trace read them exactly where they read the built-in controller's.  The controller part
of x is then held (its rate is zero) over the step.  The step ends with the
measurement at t_k + dt, which the Python side hands to the controller next.

Status codes (as :func:`~afe_lab.loop.closed_loop.advance`): 0 stepped, 2 diverged
(cause 1–4 of :data:`~afe_lab.loop.closed_loop.DIVERGENCE_CAUSES`, +10 in the state
after the step); and cause 5: the controller's τ is not finite, 6: an estimate it
reported is not finite.  Nothing of the controller's is integrated here.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.arrays import RobotArrays
from ..model.jit import njit_kernel, njit_leaf, take
from ..model.kinematics import take_frames, to_urdf_into, tool_frames_into
from ..model.smallmat import copy_into
from .closed_loop import (
    LoopOutputs,
    StepSettings,
    Truth,
    advance_scratch_size,
    closed_loop_rhs_into,
    keep_peak_into,
    log_row_into,
    rk4_state_into,
    stage_state_into,
    take_outputs,
)
from .controller import REFERENCE_JOINT, ControllerArrays, clamp_controller_state
from .environment import EnvironmentArrays
from .layout import LogColumns, StateLayout
from .observers import ObserverArrays
from .plant import PlantArrays, measured_state
from .signals import eval_signal

#: Causes of a stop that are the external controller's fault, not the dynamics'.
EXTERNAL_CAUSES = {
    5: "the controller's torque is not finite",
    6: "an estimate the controller reported is not finite",
}


def external_scratch_size(rb: RobotArrays, lay: StateLayout, param_rows: int) -> int:
    """Floats of scratch :func:`external_step` needs: the built-in step's and room for the
    held controller rate."""
    return int(advance_scratch_size(rb, lay, param_rows)) + lay.n_ctrl


@njit_leaf
def _diverged(x: np.ndarray, force: np.ndarray, lay: StateLayout,
              settings: StepSettings) -> int:
    """0, or the divergence cause of a state and its force (as the built-in loop's)."""
    for v in x:
        if not math.isfinite(v):
            return 1
    for i in range(lay.n, 2 * lay.n):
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
def _desired_into(t: float, x: np.ndarray, rb: RobotArrays, lay: StateLayout,
                  ct: ControllerArrays, scratch: np.ndarray, p_des: np.ndarray,
                  f_des: np.ndarray) -> None:
    """p_d and F_dN at t for the log, as the built-in law reports them: p_dN (the
    controller's state) on the force axes, the desired signal elsewhere; with the joint
    reference p(q_d(t))."""
    m = lay.m
    if ct.reference == REFERENCE_JOINT:
        n = lay.n
        qdes, c = take(scratch, 0, n)
        qdes_u, c = take(scratch, c, rb.n_joints)
        fr, c = take_frames(rb, scratch, c)
        for i in range(n):
            qdes[i] = eval_signal(ct.joint_signals[i], t)[0]
        to_urdf_into(rb, qdes, qdes_u)
        tool_frames_into(rb, qdes_u, fr)
        copy_into(fr.p, p_des)
    else:
        for a in range(m):
            p_des[a] = eval_signal(ct.position_signals[a], t)[0]
    i_z = lay.n_plant
    for k in range(lay.n_force):
        f_des[k] = eval_signal(ct.force_signals[k], t)[0]
        p_des[ct.force_axes[k]] = x[i_z + lay.p_dn + k]


@njit_leaf
def _write_row(row: np.ndarray, cols: LogColumns, t: float, x: np.ndarray,
               lay: StateLayout, out: LoopOutputs, truth: Truth, contact: bool,
               ob: ObserverArrays, obs_cols: np.ndarray, obs_f_hat: np.ndarray) -> None:
    """The log row at t: the built-in row (:func:`~.closed_loop.log_row_into`), then a
    Python observer's F̂ in ``obs_cols`` (none: empty)."""
    log_row_into(row, cols, t, x, lay, out, truth, contact, ob)
    for a in range(obs_cols.shape[0]):
        row[obs_cols[a]] = obs_f_hat[a]


@njit_kernel
def external_step(
    x: np.ndarray, k: int, dt: float, builtin: bool, integrate: bool, tau: np.ndarray,
    f_hat: np.ndarray, xi_hat: np.ndarray, phi_hat: np.ndarray, p_dn: np.ndarray,
    obs_cols: np.ndarray, obs_f_hat: np.ndarray, rb: RobotArrays, pl: PlantArrays,
    env: EnvironmentArrays, ct: ControllerArrays, ob: ObserverArrays, lay: StateLayout,
    settings: StepSettings, noise: np.ndarray, noise_k0: int, noise_rate: float,
    log_row: np.ndarray, cols: LogColumns, truth: Truth, peak_tau: np.ndarray,
    scratch: np.ndarray, q_meas: np.ndarray, qd_meas: np.ndarray,
) -> tuple[int, int, int]:
    """Step k (t = k·dt) with the torque held; returns (status, rows logged, cause).

    ``builtin = False``: τ is ``tau`` (the Python controller's), and F̂, Ξ̂_N, φ̂, p_dN
    (the estimates it reported for t_k) are written into x first.  ``builtin = True``:
    the built-in law computes τ into ``tau`` and advances its state (Euler, clamp).
    A row is written into ``log_row`` when k is a multiple of ``settings.log_every``.
    ``integrate = False`` evaluates and logs only (the last row, at the end time).
    Ends with the measurement at t + dt in ``q_meas``, ``qd_meas``.
    """
    n, n_p, n_c = lay.n, lay.n_plant, lay.n_ctrl
    n_x = x.shape[0]
    t = k * dt
    k1, c = take(scratch, 0, n_x)
    k2, c = take(scratch, c, n_x)
    k3, c = take(scratch, c, n_x)
    k4, c = take(scratch, c, n_x)
    xs, c = take(scratch, c, n_x)
    x_new, c = take(scratch, c, n_x)
    first, c = take_outputs(scratch, c, k1, lay)
    later, c = take_outputs(scratch, c, k2, lay)
    zero_noise, c = take(scratch, c, n)
    held_dz, c = take(scratch, c, n_c)
    rest = scratch[c:]
    for i in range(n):
        zero_noise[i] = 0.0
    for i in range(n_c):
        held_dz[i] = 0.0
    if settings.noise:
        nz = noise[int(math.floor(t * noise_rate + 1e-9)) - noise_k0]
        nz_mid = noise[int(math.floor((t + 0.5 * dt) * noise_rate + 1e-9)) - noise_k0]
        nz_end = noise[int(math.floor((t + dt) * noise_rate - 1e-9)) - noise_k0]
        nz_next = noise[int(math.floor((t + dt) * noise_rate + 1e-9)) - noise_k0]
    else:
        nz = zero_noise
        nz_mid = zero_noise
        nz_end = zero_noise
        nz_next = zero_noise
    out3 = LoopOutputs(k3, later.tau, later.dz, later.p, later.p_des, later.force,
                       later.f_des, later.f_mob, later.f_dob)
    out4 = LoopOutputs(k4, later.tau, later.dz, later.p, later.p_des, later.force,
                       later.f_des, later.f_mob, later.f_dob)
    i_z = n_p
    if not builtin:
        for i in range(n):
            if not math.isfinite(tau[i]):
                return 2, 0, 5
        for a in range(lay.m):
            x[i_z + lay.f_hat + a] = f_hat[a]
        for j in range(lay.n_force):
            x[i_z + lay.xi_hat + j] = xi_hat[j]
            x[i_z + lay.p_dn + j] = p_dn[j]
        for j in range(lay.n_phi):
            x[i_z + lay.phi_hat + j] = phi_hat[j]
        for i in range(n_p, n_p + n_c):
            if not math.isfinite(x[i]):
                return 2, 0, 6
    for a in range(obs_f_hat.shape[0]):
        if not math.isfinite(obs_f_hat[a]):
            return 2, 0, 6
    dz = first.dz if builtin else held_dz
    half = 0.5 * dt
    rows = 0
    # one call site, as in closed_loop.advance, where closed_loop_rhs_into is inlined
    for stage in range(4):
        if stage == 0:
            t_s, x_s, nz_s, out, held_z, hold = t, x, nz, first, held_dz, not builtin
        elif stage == 1:
            t_s, x_s, nz_s, out, held_z, hold = t + half, xs, nz_mid, later, dz, True
        elif stage == 2:
            t_s, x_s, nz_s, out, held_z, hold = t + half, xs, nz_mid, out3, dz, True
        else:
            t_s, x_s, nz_s, out, held_z, hold = t + dt, xs, nz_end, out4, dz, True
        in_contact = closed_loop_rhs_into(t_s, x_s, nz_s, rb, pl, env, ct, ob, lay, tau,
                                          held_z, hold, rest, out)
        if stage == 0:
            if builtin:
                copy_into(first.tau, tau)
            else:
                copy_into(tau, first.tau)
                _desired_into(t, x, rb, lay, ct, rest, first.p_des, first.f_des)
            cause = _diverged(x, first.force, lay, settings)
            if cause:
                return 2, 0, cause
            if k % settings.log_every == 0 or not integrate:
                _write_row(log_row, cols, t, x, lay, first, truth, in_contact, ob, obs_cols,
                           obs_f_hat)
                rows = 1
            if not integrate:
                return 0, rows, 0
            keep_peak_into(peak_tau, tau)
        if stage < 3:  # the next stage's state, from this stage's rate
            stage_state_into(xs, x, dt if stage == 2 else half, out.dx)
    rk4_state_into(x_new, x, dt, k1, k2, k3, k4)
    if builtin:
        for i in range(n_p, n_p + n_c):
            x_new[i] = x[i] + dt * first.dz[i - n_p]
        clamp_controller_state(x_new[n_p : n_p + n_c], lay, ct)
    else:
        for i in range(n_p, n_p + n_c):
            x_new[i] = x[i]
    cause = _diverged(x_new, first.force[:0], lay, settings)
    if cause:
        return 2, rows, cause + 10
    copy_into(x_new, x)
    q, qd = measured_state(x, pl, n)
    for i in range(n):
        q_meas[i] = q[i]
        qd_meas[i] = qd[i] + nz_next[i]
    return 0, rows, 0
