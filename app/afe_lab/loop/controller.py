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
from the plant; its model is the nominal one: π̂ = π_known + D φ̂.

State z = [φ̂ (n_φ), F̂ (m), Ξ̂_N (n_N), p_dN (n_N), q̇_f (n, with a velocity filter)],
where q̇_f is the first-order low-pass dq̇_f/dt = ω_c (q̇_meas − q̇_f) (de-noising).

Arrays (built by :class:`~afe_lab.simulation.Simulation`), ``ct`` =
(ints [reference, n_N, force_sign, update_sign, filtered, n_phi], N axes, estimate mask,
Λ, K_V, K_p, Γ_φ, Γ_F, K_F, Γ_Ξ, [ω_c, damping], F_d rows, p_d rows, q_d rows,
[π_known | D]).
"""

from __future__ import annotations

import numpy as np

from ..model.jit import njit, njit_kernel, njit_leaf, take
from ..model.kinematics import (
    take_frames,
    to_actuated_into,
    to_urdf_into,
    tool_frames_into,
    tool_jacobian_dot_into,
)
from ..model.linalg import pinv_solve_into
from ..model.rnea import slotine_li_torques_into
from ..model.smallmat import copy_into, dot, mtv_into, mv_into
from .signals import eval_signal

REFERENCE_TASK = 0
REFERENCE_JOINT = 1


@njit
def controller_state_size(ct: tuple, n: int, m: int) -> int:  # type: ignore[type-arg]
    ints = ct[0]
    return ints[5] + m + 2 * ints[1] + (n if ints[4] else 0)


@njit_kernel
def control_law_into(
    t: float, q: np.ndarray, qd_meas: np.ndarray, z: np.ndarray, rb: tuple, ct: tuple,  # type: ignore[type-arg]
    frames: tuple, scratch: np.ndarray, tau: np.ndarray, dz: np.ndarray,  # type: ignore[type-arg]
    p_des: np.ndarray, fd: np.ndarray,
) -> None:
    """τ [N·m], dz/dt, p_d [m] and F_dN [N] (written into tau, dz, p_des, fd) from the
    measured q, q̇ and the state z.

    ``frames`` = :func:`~afe_lab.dynamics.tool_frames_into` at the measured q (the caller
    computes it once per stage; it depends on q alone); p is ``frames[0]``.
    """
    ints, n_axes, est_mask = ct[0], ct[1], ct[2]
    lam, kv, kp, gphi, g_f, k_f, g_xi = ct[3], ct[4], ct[5], ct[6], ct[7], ct[8], ct[9]
    floats, fsig, psig, jsig, pis = ct[10], ct[11], ct[12], ct[13], ct[14]
    reference, n_n, force_sign, update_sign, filtered, n_phi = (
        ints[0], ints[1], ints[2], ints[3], ints[4], ints[5])
    n = q.shape[0]
    nj = rb[1].shape[0]
    m = est_mask.shape[0]
    i_f = n_phi
    i_xi = i_f + m
    i_pd = i_xi + n_n
    i_vf = i_pd + n_n
    for i in range(dz.shape[0]):
        dz[i] = 0.0
    qd, c = take(scratch, 0, n)
    qdu, c = take(scratch, c, nj)
    qd_r, c = take(scratch, c, n)
    qdd_r, c = take(scratch, c, n)
    s, c = take(scratch, c, n)
    s_p, c = take(scratch, c, m)
    df_hat, c = take(scratch, c, m)
    v_m, c = take(scratch, c, m)
    if filtered:
        for i in range(n):
            qd[i] = z[i_vf + i]
            dz[i_vf + i] = floats[0] * (qd_meas[i] - qd[i])
    else:
        copy_into(qd_meas, qd)
    to_urdf_into(rb, qd, qdu)
    p, jac, rrel = frames[0], frames[1], frames[2]
    phi_hat = z[:n_phi]
    f_hat = z[i_f : i_f + m]
    xi_hat = z[i_xi : i_xi + n_n]
    for k in range(n_n):
        fd[k] = 0.0
    for a in range(m):
        p_des[a] = 0.0
        df_hat[a] = 0.0
    if reference == REFERENCE_JOINT:
        for i in range(n):
            v, dv, ddv = eval_signal(jsig[i], t)
            qd_r[i] = dv + lam[i] * (v - q[i])
            qdd_r[i] = ddv + lam[i] * (dv - qd[i])
            s[i] = qd_r[i] - qd[i]
        mv_into(jac, s, s_p)
        for a in range(m):
            df_hat[a] = update_sign * g_f[a] * s_p[a] * est_mask[a]
        # p_d for the log: the tool position along the joint reference
        qdes, cj = take(scratch, c, n)
        qdes_u, cj = take(scratch, cj, nj)
        fr_des, cj = take_frames(rb, scratch, cj)
        for i in range(n):
            qdes[i] = eval_signal(jsig[i], t)[0]
        to_urdf_into(rb, qdes, qdes_u)
        tool_frames_into(rb, qdes_u, fr_des)
        copy_into(fr_des[0], p_des)
    else:
        pd_des, c2 = take(scratch, c, m)
        pdd_des, c2 = take(scratch, c2, m)
        e_p, c2 = take(scratch, c2, m)
        ed_p, c2 = take(scratch, c2, m)
        jv, c2 = take(scratch, c2, m)
        dfd, c2 = take(scratch, c2, n_n)
        ddfd, c2 = take(scratch, c2, n_n)
        e_f, c2 = take(scratch, c2, n_n)
        jdot, c2 = take(scratch, c2, m * n)
        jdot = jdot.reshape((m, n))
        rest = scratch[c2:]
        for a in range(m):
            p_des[a], pd_des[a], pdd_des[a] = eval_signal(psig[a], t)
        for k in range(n_n):
            a = n_axes[k]
            fd[k], dfd[k], ddfd[k] = eval_signal(fsig[k], t)
            p_des[a] = z[i_pd + k]
            e_f[k] = fd[k] - f_hat[a]
            pd_des[a] = xi_hat[k] * dfd[k] + k_f[k] * e_f[k]  # (8)
            dz[i_pd + k] = pd_des[a]
        mv_into(jac, qd, jv)
        for a in range(m):
            e_p[a] = p_des[a] - p[a]
            ed_p[a] = pd_des[a] - jv[a]
            v_m[a] = lam[a] * e_p[a] + pd_des[a]
        pinv_solve_into(jac, v_m, floats[1], rest, qd_r)
        for i in range(n):
            s[i] = qd_r[i] - qd[i]
        for a in range(m):
            s_p[a] = lam[a] * e_p[a] + ed_p[a]
            df_hat[a] = update_sign * g_f[a] * s_p[a] * est_mask[a]  # (10)
        _project(df_hat, f_hat, n_axes, force_sign)
        for k in range(n_n):
            a = n_axes[k]
            dxi = g_xi[k] * e_f[k] * dfd[k]  # (11)
            dz[i_xi + k] = dxi
            pdd_des[a] = dxi * dfd[k] + xi_hat[k] * ddfd[k] + k_f[k] * (dfd[k] - df_hat[a])
        tool_jacobian_dot_into(rb, frames, qdu, rest, jdot)
        mv_into(jdot, qd_r, jv)
        for a in range(m):
            v_m[a] = lam[a] * ed_p[a] + pdd_des[a] - jv[a]
        pinv_solve_into(jac, v_m, floats[1], rest, qdd_r)
    if reference == REFERENCE_JOINT:
        _project(df_hat, f_hat, n_axes, force_sign)
    for a in range(m):
        dz[i_f + a] = df_hat[a]
    # Y φ̂ = τ_known + Y_φ φ̂: the Slotine–Li torques of π_known and of each direction of D
    k_rows = pis.shape[0]
    qd_ru, c = take(scratch, c, nj)
    qdd_ru, c = take(scratch, c, nj)
    ys, c = take(scratch, c, k_rows * nj)
    ys = ys.reshape((k_rows, nj))
    y_k, c = take(scratch, c, n)
    jtf, c = take(scratch, c, n)
    to_urdf_into(rb, qd_r, qd_ru)
    to_urdf_into(rb, qdd_r, qdd_ru)
    slotine_li_torques_into(rb, rrel, qdu, qd_ru, qdd_ru, pis, scratch[c:], ys)
    to_actuated_into(rb, ys[0], tau)
    for k in range(n_phi):
        to_actuated_into(rb, ys[k + 1], y_k)
        for i in range(n):
            tau[i] += y_k[i] * phi_hat[k]
        dz[k] = gphi[k] * dot(y_k, s)  # (9)
    for a in range(m):
        v_m[a] = f_hat[a] + kp[a] * s_p[a]
    mtv_into(jac, v_m, jtf)
    for i in range(n):
        tau[i] += kv[i] * s[i] + jtf[i]  # (7)


@njit_leaf
def _project(df_hat: np.ndarray, f_hat: np.ndarray, n_axes: np.ndarray, sign: int) -> None:
    """Keep sign·F̂_N ≥ 0: stop the estimate at zero instead of letting it cross."""
    if sign == 0:
        return
    for k in range(n_axes.shape[0]):
        a = n_axes[k]
        if sign * f_hat[a] <= 0.0 and sign * df_hat[a] < 0.0:
            df_hat[a] = 0.0


@njit_kernel
def clamp_controller_state(z: np.ndarray, ct: tuple, m: int) -> None:  # type: ignore[type-arg]
    """After a step: sign·F̂_N ≥ 0 exactly."""
    ints, n_axes = ct[0], ct[1]
    sign = ints[2]
    if sign == 0:
        return
    i_f = ints[5]
    for k in range(n_axes.shape[0]):
        i = i_f + n_axes[k]
        if sign * z[i] < 0.0:
            z[i] = 0.0
