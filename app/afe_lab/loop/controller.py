"""The AFE-based adaptive hybrid force/position controller, eqs. (7)–(11).

Notation (the paper's): task coordinates p ∈ Rᵐ split into force-controlled axes N
and position-controlled axes T.  With e_p = p_d − p,

    q̇_r = J†(Λ e_p + ṗ_d),   S = q̇_r − q̇,   S_p = Λ e_p + ė_p   (= J S for square J)

    τ        = Y(q, q̇, q̇_r, q̈_r) φ̂ + K_V S + Jᵀ (F̂ + K_p S_p)        (7)
    ṗ_dN     = Ξ̂_N Ḟ_dN + K_F e_FN,   e_FN = F_dN − F̂_N                (8)
    dφ̂/dt   = Γ_φ Yᵀ S                                                (9)
    dF̂/dt   = + Γ_F S_p        (printed: −Γ_F S_p — see below)        (10)
    dΞ̂_N/dt = Γ_Ξ e_FN Ḟ_dN                                           (11)

Where the code departs from the printed text, and why.  Substituting (7) into the
plant (1), M q̈ + C q̇ + g + Jᵀ F = τ, gives the closed loop (13):

    M Ṡ = Y φ̃ − C S − K_V S + Jᵀ F̃ − Jᵀ K_p S_p,   φ̃ = φ − φ̂,  F̃ = F − F̂.

The Lyapunov function (16) contains ½ SᵀMS + ½ F̃ᵀ Γ_F⁻¹ F̃.  Along (13) its
derivative contains Sᵀ Jᵀ F̃ = S_pᵀ F̃ and, with F constant as the proof assumes
(dF̃/dt = −dF̂/dt), the term −(dF̂/dt)ᵀ Γ_F⁻¹ F̃.  They cancel only if
dF̂/dt = +Γ_F S_p.  The printed (10) has a minus sign; with it the two terms add,
and in simulation the estimate runs away: a robot pushed back by the wall lags its
reference, so S_p grows along F, and the printed law drives F̂ the other way.  The
same cancellations confirm (9) as printed (Sᵀ Y φ̃ against −(dφ̂/dt)ᵀ Γ_φ⁻¹ φ̃) and
(11) as printed (Ḟ_dᵀ Ξ̃ᵀ e_F against −trace(Ξ̃ᵀ Γ_Ξ⁻¹ dΞ̂/dt), Ξ̃ = Ξ − Ξ̂).
``controller.force_update = "printed"`` keeps the printed sign, for the regression
test and the errata lesson.

q̈_r is analytic: J q̇_r = v_r = Λ e_p + ṗ_d, so J q̈_r = Λ ė_p + p̈_d − J̇ q̇_r, with
p̈_dN = (dΞ̂/dt) Ḟ_dN + Ξ̂ F̈_dN + K_F (Ḟ_dN − dF̂_N/dt) from (8), (10), (11).  No
finite differences.  (For a wide J the null-space term of d(J†)/dt is omitted; every
shipped robot is square.)

Joint-space reference (the singular trajectory of Fig. 11): q̇_r = q̇_d + Λ(q_d − q),
q̈_r = q̈_d + Λ(q̇_d − q̇), S_p = J S — no Jacobian inverse anywhere.

F̂ is estimated in a chosen set of task axes (Remark 1); elsewhere F̂ ≡ 0.  In the
force-controlled axes F̂ can be kept on one side of zero (``force_estimate_sign``), as
Section 5 does ("the estimated force is limited to positive values"): the rate is
set to zero when it would push F̂ across, and the state is clamped after each step.

The controller reads measured q and q̇ (noisy when noise is on) and nothing else
from the plant; its model is the nominal one: π̂ = π_known + D φ̂, plus the joint friction
B̂(q̇) of (5) when ``controller.friction.model`` asks for it: known coefficients, or
adapted ones whose regressor columns (q̇_i and sgn q̇_i of joint i, at the measured q̇)
join Y in (7) and (9) (the paper compensates the PHANToM's kinetic friction "through the
dynamic model").

State z = [φ̂ (n_φ: the inertial parameters, then the adapted friction coefficients),
F̂ (m), Ξ̂_N (n_N), p_dN (n_N), q̇_f (n, with a velocity filter)],
where q̇_f is the first-order low-pass dq̇_f/dt = ω_c (q̇_meas − q̇_f) (de-noising).

The pieces, each beside its equation: :func:`filtered_velocity_into` (the de-noising
filter), :func:`force_loop_into` (8), :func:`task_reference_into` (q̇_r, S, S_p),
:func:`afe_rate_into` (10) with its projection, :func:`compliance_rate_into` (11) and
p̈_dN, :func:`reference_acceleration_into` (q̈_r), :func:`joint_reference_into` (the
joint-space reference), :func:`adaptive_torque_into` (7) with (9) and
:func:`joint_friction_into` (the friction B(q̇) of (5): known, or adapted with its
regressor columns in Y); :func:`control_law_into` runs them in that order.  The arrays are
:class:`ControllerArrays`, built by :class:`~afe_lab.simulation.Simulation`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..model.arrays import RobotArrays
from ..model.jit import c_view, njit_kernel, njit_leaf, take
from ..model.kinematics import (
    ToolFrames,
    take_frames,
    to_actuated_into,
    to_urdf_into,
    tool_frames_into,
    tool_jacobian_dot_into,
)
from ..model.linalg import pinv_solve_into
from ..model.rnea import slotine_li_torques_into
from ..model.smallmat import copy_into, dot, mtv_into, mv_into
from .friction import friction_regressor, joint_friction
from .layout import StateLayout
from .signals import eval_signal

REFERENCE_TASK = 0
REFERENCE_JOINT = 1


class ControllerArrays(NamedTuple):
    """What the controller knows: its gains, the desired signals and the nominal model.
    Nothing of the true plant."""

    reference: int
    """REFERENCE_TASK: q̇_r = J†(Λe_p + ṗ_d); REFERENCE_JOINT: q̇_r = q̇_d + Λ(q_d − q)."""
    force_sign: int
    """Keep force_sign·F̂_N ≥ 0 (Section 5: "limited to positive values"); 0: free."""
    update_sign: float
    """+1: dF̂/dt = +Γ_F S_p (derived from (16)); −1: the printed (10)."""
    force_axes: np.ndarray
    """(n_N,) int: the task axes of N (force-controlled)."""
    estimate_mask: np.ndarray
    """(m,): 1 on the task axes where F̂ is estimated (Remark 1), else 0."""
    Lambda: np.ndarray
    """Λ [1/s], per task axis (per joint with the joint reference)."""
    K_V: np.ndarray
    """K_V [N·m·s/rad], per joint."""
    K_p: np.ndarray
    """K_p [N·s/m], per task axis."""
    Gamma_phi: np.ndarray
    """Γ_φ, per adapted parameter."""
    Gamma_F: np.ndarray
    """Γ_F [N/m], per task axis."""
    K_F: np.ndarray
    """K_F [m/(N·s)], per force axis."""
    Gamma_Xi: np.ndarray
    """Γ_Ξ, per force axis."""
    filter_cutoff: float
    """ω_c [rad/s] of the de-noising filter on q̇ (0: no filter)."""
    pinv_damping: float
    """λ of the damped least-squares J† at an exact singularity."""
    force_signals: np.ndarray
    """(n_N, ROW_WIDTH): F_d per force axis (signal rows)."""
    position_signals: np.ndarray
    """(m, ROW_WIDTH): p_d per task axis (unused on force axes: (8) sets p_dN)."""
    joint_signals: np.ndarray
    """(n, ROW_WIDTH): q_d per joint (the joint reference)."""
    slotine_li_parameters: np.ndarray
    """(1 + n_π, 10·nj): [π_known; D columns] of the n_π adapted inertial parameters:
    Y π̂ = Y π_known + Σ_k (Y D_k) φ̂_k."""
    friction_known: bool
    """The model has a known joint friction B̂(q̇) (``controller.friction.model =
    "known"``): ``friction_viscous``, ``friction_coulomb``."""
    friction_viscous: np.ndarray
    """(n,): B̂_v [N·m·s/rad] of the known friction model."""
    friction_coulomb: np.ndarray
    """(n,): B̂_c [N·m] of the known friction model."""
    friction_columns: np.ndarray
    """(n_B, 2) int: [joint, kind] of each adapted friction coefficient (kind
    :data:`~.friction.FRICTION_VISCOUS` or :data:`~.friction.FRICTION_COULOMB`); they are
    the last n_B entries of φ̂ (after the n_π inertial ones)."""


@njit_leaf
def filtered_velocity_into(qd_meas: np.ndarray, z: np.ndarray, lay: StateLayout,
                           cutoff: float, qd: np.ndarray, dz: np.ndarray) -> None:
    """qd = the velocity the controller uses: q̇_f, low-passed at ω_c (dq̇_f/dt =
    ω_c (q̇_meas − q̇_f)), with the velocity filter on; the measured q̇ otherwise."""
    if lay.filtered:
        i_vf = lay.qd_filtered
        for i in range(qd.shape[0]):
            qd[i] = z[i_vf + i]
            dz[i_vf + i] = cutoff * (qd_meas[i] - qd[i])
    else:
        copy_into(qd_meas, qd)


@njit_leaf
def force_loop_into(t: float, z: np.ndarray, lay: StateLayout, ct: ControllerArrays,
                    f_hat: np.ndarray, xi_hat: np.ndarray, fd: np.ndarray, dfd: np.ndarray,
                    ddfd: np.ndarray, e_f: np.ndarray, p_des: np.ndarray,
                    pd_des: np.ndarray, dz: np.ndarray) -> None:
    """The outer force loop, eq. (8), on each force axis a of N:

        e_FN = F_dN − F̂_N,   ṗ_dN = Ξ̂_N Ḟ_dN + K_F e_FN;

    F_d, Ḟ_d, F̈_d into fd, dfd, ddfd; e_F into e_f; p_dN (a state) and ṗ_dN into
    p_des[a], pd_des[a] and its rate into dz."""
    for k in range(lay.n_force):
        a = ct.force_axes[k]
        fd[k], dfd[k], ddfd[k] = eval_signal(ct.force_signals[k], t)
        p_des[a] = z[lay.p_dn + k]
        e_f[k] = fd[k] - f_hat[a]
        pd_des[a] = xi_hat[k] * dfd[k] + ct.K_F[k] * e_f[k]  # (8)
        dz[lay.p_dn + k] = pd_des[a]


@njit_leaf
def task_reference_into(rb: RobotArrays, jac: np.ndarray, p: np.ndarray, qd: np.ndarray,
                        ct: ControllerArrays, p_des: np.ndarray, pd_des: np.ndarray,
                        scratch: np.ndarray, e_p: np.ndarray, ed_p: np.ndarray,
                        qd_r: np.ndarray, s: np.ndarray, s_p: np.ndarray) -> None:
    """The Slotine–Li reference in task space and the sliding variables:

        e_p = p_d − p,   ė_p = ṗ_d − J q̇,   q̇_r = J†(Λ e_p + ṗ_d),
        S = q̇_r − q̇,   S_p = Λ e_p + ė_p   (= J S for a square J)."""
    m = p.shape[0]
    jv, c = take(scratch, 0, m)
    v_r, c = take(scratch, c, m)
    mv_into(jac, qd, jv)
    for a in range(m):
        e_p[a] = p_des[a] - p[a]
        ed_p[a] = pd_des[a] - jv[a]
        v_r[a] = ct.Lambda[a] * e_p[a] + pd_des[a]
    pinv_solve_into(jac, v_r, ct.pinv_damping, scratch[c:], qd_r)
    for i in range(qd.shape[0]):
        s[i] = qd_r[i] - qd[i]
    for a in range(m):
        s_p[a] = ct.Lambda[a] * e_p[a] + ed_p[a]


@njit_leaf
def afe_rate_into(ct: ControllerArrays, s_p: np.ndarray, f_hat: np.ndarray,
                  df_hat: np.ndarray) -> None:
    """The adaptive force estimator, eq. (10) with its sign derived from (16):

        dF̂/dt = +Γ_F S_p   on the estimated axes (0 elsewhere),

    then the projection that keeps force_sign·F̂_N ≥ 0: the rate stops at zero instead
    of crossing it."""
    for a in range(s_p.shape[0]):
        df_hat[a] = ct.update_sign * ct.Gamma_F[a] * s_p[a] * ct.estimate_mask[a]  # (10)
    sign = ct.force_sign
    if sign == 0:
        return
    for k in range(ct.force_axes.shape[0]):
        a = ct.force_axes[k]
        if sign * f_hat[a] <= 0.0 and sign * df_hat[a] < 0.0:
            df_hat[a] = 0.0


@njit_leaf
def compliance_rate_into(lay: StateLayout, ct: ControllerArrays, xi_hat: np.ndarray,
                         e_f: np.ndarray, dfd: np.ndarray, ddfd: np.ndarray,
                         df_hat: np.ndarray, pdd_des: np.ndarray, dz: np.ndarray) -> None:
    """The compliance update, eq. (11), and p̈_dN, the derivative of (8):

        dΞ̂_N/dt = Γ_Ξ e_FN Ḟ_dN,
        p̈_dN = (dΞ̂_N/dt) Ḟ_dN + Ξ̂_N F̈_dN + K_F (Ḟ_dN − dF̂_N/dt)."""
    for k in range(lay.n_force):
        a = ct.force_axes[k]
        dxi = ct.Gamma_Xi[k] * e_f[k] * dfd[k]  # (11)
        dz[lay.xi_hat + k] = dxi
        pdd_des[a] = dxi * dfd[k] + xi_hat[k] * ddfd[k] + ct.K_F[k] * (dfd[k] - df_hat[a])


@njit_leaf
def reference_acceleration_into(rb: RobotArrays, frames: ToolFrames, qdu: np.ndarray,
                                ct: ControllerArrays, ed_p: np.ndarray, pdd_des: np.ndarray,
                                qd_r: np.ndarray, scratch: np.ndarray,
                                qdd_r: np.ndarray) -> None:
    """q̈_r, analytic: J q̇_r = Λ e_p + ṗ_d gives J q̈_r = Λ ė_p + p̈_d − J̇ q̇_r, so
    q̈_r = J†(Λ ė_p + p̈_d − J̇ q̇_r)."""
    m, n = frames.jacobian.shape
    jdot, c = take(scratch, 0, m * n)
    jdot = c_view(jdot, (m, n))
    jv, c = take(scratch, c, m)
    v_r, c = take(scratch, c, m)
    tool_jacobian_dot_into(rb, frames, qdu, scratch[c:], jdot)
    mv_into(jdot, qd_r, jv)
    for a in range(m):
        v_r[a] = ct.Lambda[a] * ed_p[a] + pdd_des[a] - jv[a]
    pinv_solve_into(frames.jacobian, v_r, ct.pinv_damping, scratch[c:], qdd_r)


@njit_leaf
def joint_reference_into(t: float, rb: RobotArrays, q: np.ndarray, qd: np.ndarray,
                         jac: np.ndarray, ct: ControllerArrays, scratch: np.ndarray,
                         qd_r: np.ndarray, qdd_r: np.ndarray, s: np.ndarray,
                         s_p: np.ndarray, p_des: np.ndarray) -> None:
    """The joint-space reference (the singular trajectory of Fig. 11), no Jacobian
    inverse anywhere:

        q̇_r = q̇_d + Λ(q_d − q),  q̈_r = q̈_d + Λ(q̇_d − q̇),  S = q̇_r − q̇,  S_p = J S;

    p_des = p(q_d), for the log."""
    n = q.shape[0]
    for i in range(n):
        v, dv, ddv = eval_signal(ct.joint_signals[i], t)
        qd_r[i] = dv + ct.Lambda[i] * (v - q[i])
        qdd_r[i] = ddv + ct.Lambda[i] * (dv - qd[i])
        s[i] = qd_r[i] - qd[i]
    mv_into(jac, s, s_p)
    qdes, c = take(scratch, 0, n)
    qdes_u, c = take(scratch, c, rb.n_joints)
    fr_des, c = take_frames(rb, scratch, c)
    for i in range(n):
        qdes[i] = eval_signal(ct.joint_signals[i], t)[0]
    to_urdf_into(rb, qdes, qdes_u)
    tool_frames_into(rb, qdes_u, fr_des)
    copy_into(fr_des.p, p_des)


@njit_leaf
def adaptive_torque_into(rb: RobotArrays, frames: ToolFrames, qdu: np.ndarray,
                         qd_r: np.ndarray, qdd_r: np.ndarray, s: np.ndarray,
                         s_p: np.ndarray, phi_hat: np.ndarray, f_hat: np.ndarray,
                         lay: StateLayout, ct: ControllerArrays, scratch: np.ndarray,
                         tau: np.ndarray, dz: np.ndarray) -> None:
    """The adaptive torque, eq. (7), and the parameter update, eq. (9):

        τ = Y(q, q̇, q̇_r, q̈_r) φ̂ + K_V S + Jᵀ (F̂ + K_p S_p),   dφ̂/dt = Γ_φ Yᵀ S,

    with Y φ̂ = τ_known + Σ_k Y_k φ̂_k: the Slotine–Li torques M q̈_r + C(q, q̇) q̇_r + g
    of π_known and of each direction D_k of the adapted parameters."""
    n = s.shape[0]
    nj = rb.n_joints
    m = s_p.shape[0]
    pis = ct.slotine_li_parameters
    k_rows = pis.shape[0]
    qd_ru, c = take(scratch, 0, nj)
    qdd_ru, c = take(scratch, c, nj)
    ys, c = take(scratch, c, k_rows * nj)
    ys = c_view(ys, (k_rows, nj))
    y_k, c = take(scratch, c, n)
    jtf, c = take(scratch, c, n)
    v_m, c = take(scratch, c, m)
    to_urdf_into(rb, qd_r, qd_ru)
    to_urdf_into(rb, qdd_r, qdd_ru)
    slotine_li_torques_into(rb, frames.rotations, qdu, qd_ru, qdd_ru, pis, scratch[c:], ys)
    to_actuated_into(rb, ys[0], tau)
    for k in range(k_rows - 1):  # the inertial parameters (friction: joint_friction_into)
        to_actuated_into(rb, ys[k + 1], y_k)
        for i in range(n):
            tau[i] += y_k[i] * phi_hat[k]
        dz[lay.phi_hat + k] = ct.Gamma_phi[k] * dot(y_k, s)  # (9)
    for a in range(m):
        v_m[a] = f_hat[a] + ct.K_p[a] * s_p[a]
    mtv_into(frames.jacobian, v_m, jtf)
    for i in range(n):
        tau[i] += ct.K_V[i] * s[i] + jtf[i]  # (7)


@njit_leaf
def joint_friction_into(ct: ControllerArrays, qd: np.ndarray, s: np.ndarray,
                        phi_hat: np.ndarray, lay: StateLayout, tau: np.ndarray,
                        dz: np.ndarray) -> None:
    """The joint friction B(q̇) of (5) in the model, at the measured q̇ (:mod:`.friction`):

        τ += B̂(q̇) = B̂_v q̇ + B̂_c sgn(q̇)          (known coefficients), or
        τ += Y_B(q̇) φ̂_B,   dφ̂_B/dt = Γ_φ Y_Bᵀ S     (adapted: (7) and (9) with B's
                                                    regressor columns in Y)."""
    if ct.friction_known:
        for i in range(qd.shape[0]):
            tau[i] += joint_friction(ct.friction_viscous[i], ct.friction_coulomb[i], qd[i])
    n_b = ct.friction_columns.shape[0]
    first = lay.n_phi - n_b
    for j in range(n_b):
        i = ct.friction_columns[j, 0]
        y = friction_regressor(ct.friction_columns[j, 1], qd[i])
        k = first + j
        tau[i] += y * phi_hat[k]  # (7)
        dz[lay.phi_hat + k] = ct.Gamma_phi[k] * y * s[i]  # (9)


@njit_kernel
def control_law_into(
    t: float, q: np.ndarray, qd_meas: np.ndarray, z: np.ndarray, rb: RobotArrays,
    lay: StateLayout, ct: ControllerArrays, frames: ToolFrames, scratch: np.ndarray,
    tau: np.ndarray, dz: np.ndarray, p_des: np.ndarray, fd: np.ndarray,
) -> None:
    """τ [N·m], dz/dt, p_d [m] and F_dN [N] (written into tau, dz, p_des, fd) from the
    measured q, q̇ and the controller state z.

    ``frames`` = :func:`~afe_lab.model.kinematics.tool_frames_into` at the measured q
    (the caller computes it once per stage; it depends on q alone).
    """
    n = q.shape[0]
    m = lay.m
    n_n = lay.n_force
    for i in range(dz.shape[0]):
        dz[i] = 0.0
    qd, c = take(scratch, 0, n)
    qdu, c = take(scratch, c, rb.n_joints)
    qd_r, c = take(scratch, c, n)
    qdd_r, c = take(scratch, c, n)
    s, c = take(scratch, c, n)
    s_p, c = take(scratch, c, m)
    df_hat, c = take(scratch, c, m)
    filtered_velocity_into(qd_meas, z, lay, ct.filter_cutoff, qd, dz)
    to_urdf_into(rb, qd, qdu)
    phi_hat = z[lay.phi_hat : lay.phi_hat + lay.n_phi]
    f_hat = z[lay.f_hat : lay.f_hat + m]
    xi_hat = z[lay.xi_hat : lay.xi_hat + n_n]
    for k in range(n_n):
        fd[k] = 0.0
    for a in range(m):
        p_des[a] = 0.0
        df_hat[a] = 0.0
    if ct.reference == REFERENCE_JOINT:
        joint_reference_into(t, rb, q, qd, frames.jacobian, ct, scratch[c:], qd_r, qdd_r, s,
                             s_p, p_des)
        afe_rate_into(ct, s_p, f_hat, df_hat)
    else:
        pd_des, c2 = take(scratch, c, m)
        pdd_des, c2 = take(scratch, c2, m)
        e_p, c2 = take(scratch, c2, m)
        ed_p, c2 = take(scratch, c2, m)
        dfd, c2 = take(scratch, c2, n_n)
        ddfd, c2 = take(scratch, c2, n_n)
        e_f, c2 = take(scratch, c2, n_n)
        rest = scratch[c2:]
        for a in range(m):
            p_des[a], pd_des[a], pdd_des[a] = eval_signal(ct.position_signals[a], t)
        force_loop_into(t, z, lay, ct, f_hat, xi_hat, fd, dfd, ddfd, e_f, p_des, pd_des, dz)
        task_reference_into(rb, frames.jacobian, frames.p, qd, ct, p_des, pd_des, rest, e_p,
                            ed_p, qd_r, s, s_p)
        afe_rate_into(ct, s_p, f_hat, df_hat)
        compliance_rate_into(lay, ct, xi_hat, e_f, dfd, ddfd, df_hat, pdd_des, dz)
        reference_acceleration_into(rb, frames, qdu, ct, ed_p, pdd_des, qd_r, rest, qdd_r)
    for a in range(m):
        dz[lay.f_hat + a] = df_hat[a]
    adaptive_torque_into(rb, frames, qdu, qd_r, qdd_r, s, s_p, phi_hat, f_hat, lay, ct,
                         scratch[c:], tau, dz)
    joint_friction_into(ct, qd, s, phi_hat, lay, tau, dz)


@njit_kernel
def clamp_controller_state(z: np.ndarray, lay: StateLayout, ct: ControllerArrays) -> None:
    """After a step: force_sign·F̂_N ≥ 0 exactly."""
    sign = ct.force_sign
    if sign == 0:
        return
    for k in range(ct.force_axes.shape[0]):
        i = lay.f_hat + ct.force_axes[k]
        if sign * z[i] < 0.0:
            z[i] = 0.0
