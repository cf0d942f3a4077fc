"""Force estimators to compare with the AFE; both need the robot's model, which the
AFE does not: they are run with the controller's initial estimate φ̂(0)
(``model = "estimate"``, the uncertainty the AFE adapts away) or with the true
parameters (``model = "exact"``).

Both estimate the external joint torque τ_ext in M q̈ + C q̇ + g = τ + τ_ext; here the
environment's push on the robot gives τ_ext = −Jᵀ F, so the task force estimate is
F̂ = −J⁻ᵀ τ̂_ext — an inverse that blows up at a singularity (Fig. 11), where the AFE,
which integrates Γ_F J S, needs none.

* Generalised momentum observer (De Luca & Mattone):
  r = K_O (M q̇ − ∫₀ᵗ (τ + Cᵀ(q, q̇) q̇ − g + r) ds − M(q0) q̇0), so ṙ = K_O (τ_ext − r).
  State: I = M(q0) q̇0 + ∫(τ + Cᵀ q̇ − g + r); r = K_O (M q̇ − I).
* Nonlinear disturbance observer (Chen, Ballance, Gawthrop & O'Reilly, 2000):
  d̂ = z + p(q̇), p = γ M̄ q̇ with M̄ = M(q0) constant, L(q) = γ M̄ M(q)⁻¹,
  ż = −L z + L (C q̇ + g − τ − p), so dd̂/dt = L(q) (τ_ext − d̂).

C(q, q̇) (Christoffel form) is built column by column by polarisation of RNEA:
C(q, q̇) e_j = B(q̇, e_j) = h₀(q, (q̇ + e_j)/2) − h₀(q, (q̇ − e_j)/2), h₀ = RNEA without
gravity and acceleration.  Both observers see the same measured q, q̇ and commanded τ
as the controller.

The compiled loop reads them from :class:`ObserverArrays`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..model.arrays import RobotArrays
from ..model.jit import c_view, njit_kernel, take
from ..model.kinematics import take_frames, tool_frames_into
from ..model.linalg import solve_general_into, solve_spd_into
from ..model.rnea import actuated_mass_into, rnea_into
from ..model.smallmat import mmt_into, mtv_into, mv_into


class ObserverArrays(NamedTuple):
    """The two comparison observers: their gains and the models they use."""

    momentum: bool
    """The generalised momentum observer runs."""
    disturbance: bool
    """The nonlinear disturbance observer runs."""
    K_O: float
    """The momentum observer's gain [1/s]."""
    gamma: float
    """The disturbance observer's bandwidth γ [1/s]."""
    pi_momentum: np.ndarray
    """Inertial parameters of the momentum observer's model (10 per URDF body)."""
    pi_disturbance: np.ndarray
    """Inertial parameters of the disturbance observer's model."""
    M_bar: np.ndarray
    """(n, n): M̄ = M(q0) of the disturbance observer."""


@njit_kernel
def coriolis_matrix_into(rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, pi: np.ndarray,
                         scratch: np.ndarray, out: np.ndarray) -> None:
    """out = C(q, q̇) of the actuated joints (n × n), Christoffel form."""
    coupling = rb.coupling
    nj, n = coupling.shape
    zero, c = take(scratch, 0, nj + 3)
    va, c = take(scratch, c, nj)
    vb, c = take(scratch, c, nj)
    ta, c = take(scratch, c, nj)
    tb, c = take(scratch, c, nj)
    col, c = take(scratch, c, n)
    rest = scratch[c:]
    for i in range(nj + 3):
        zero[i] = 0.0
    for j in range(n):
        for i in range(nj):
            va[i] = 0.5 * (qdu[i] + coupling[i, j])
            vb[i] = 0.5 * (qdu[i] - coupling[i, j])
        rnea_into(rb, rrel, va, zero[:nj], pi, zero[nj:], rest, ta)
        rnea_into(rb, rrel, vb, zero[:nj], pi, zero[nj:], rest, tb)
        for i in range(nj):
            ta[i] -= tb[i]
        mtv_into(coupling, ta, col)
        for i in range(n):
            out[i, j] = col[i]


@njit_kernel
def _task_force_into(jac: np.ndarray, tau_ext: np.ndarray, scratch: np.ndarray,
                     force: np.ndarray) -> None:
    """force = F = −J⁻ᵀ τ_ext; for a wide or singular J the least-squares
    F = −(J Jᵀ + ε I)⁻¹ J τ_ext, ε = 1e-12 · max diag(J Jᵀ) (a pseudo-inverse)."""
    m, n = jac.shape
    jt, c = take(scratch, 0, n * m)
    jt = c_view(jt, (n, m))
    rhs, c = take(scratch, c, max(n, m))
    rest = scratch[c:]
    for i in range(n):
        rhs[i] = -tau_ext[i]
        for a in range(m):
            jt[i, a] = jac[a, i]
    if n == m and solve_general_into(jt, rhs[:n], rest, force):
        return
    jjt, c = take(scratch, c, m * m)
    jjt = c_view(jjt, (m, m))
    rest = scratch[c:]
    mmt_into(jac, jac, jjt)
    top = 0.0
    for a in range(m):
        top = max(top, jjt[a, a])
    for a in range(m):
        jjt[a, a] += 1e-12 * top if top > 0.0 else 1e-300
    mv_into(jac, tau_ext, rhs[:m])
    for a in range(m):
        rhs[a] = -rhs[a]
    solve_general_into(jjt, rhs[:m], rest, force)


@njit_kernel
def observers_rhs_into(
    q: np.ndarray, qd: np.ndarray, tau: np.ndarray, zo: np.ndarray, rb: RobotArrays,
    ob: ObserverArrays, scratch: np.ndarray, dz: np.ndarray, f_mob: np.ndarray,
    f_dob: np.ndarray,
) -> None:
    """dz = dz/dt, F̂_momentum [N], F̂_disturbance [N]; absent observers give zeros."""
    pi_mob, pi_dob, m_bar = ob.pi_momentum, ob.pi_disturbance, ob.M_bar
    coupling = rb.coupling
    n = q.shape[0]
    nj = coupling.shape[0]
    m = rb.m
    for i in range(dz.shape[0]):
        dz[i] = 0.0
    for a in range(m):
        f_mob[a] = 0.0
        f_dob[a] = 0.0
    if not (ob.momentum or ob.disturbance):
        return
    qu, c = take(scratch, 0, nj)
    qdu, c = take(scratch, c, nj)
    zero, c = take(scratch, c, nj)
    fr, c = take_frames(rb, scratch, c)
    mass, c = take(scratch, c, n * n)
    mass = c_view(mass, (n, n))
    hu, c = take(scratch, c, nj)
    h, c = take(scratch, c, n)
    v1, c = take(scratch, c, n)
    v2, c = take(scratch, c, n)
    rest = scratch[c:]
    mv_into(coupling, q, qu)
    mv_into(coupling, qd, qdu)
    for i in range(nj):
        zero[i] = 0.0
    tool_frames_into(rb, qu, fr)
    jac, rrel = fr.jacobian, fr.rotations
    j = 0
    if ob.momentum:
        actuated_mass_into(rb, rrel, pi_mob, rest, mass)
        rnea_into(rb, rrel, zero, zero, pi_mob, rb.gravity, rest, hu)
        mtv_into(coupling, hu, h)  # g(q)
        cor, c2 = take(scratch, c, n * n)
        cor = c_view(cor, (n, n))
        coriolis_matrix_into(rb, rrel, qdu, pi_mob, scratch[c2:], cor)
        mv_into(mass, qd, v1)
        for i in range(n):
            v1[i] = ob.K_O * (v1[i] - zo[j + i])  # r = K_O (M q̇ − I)
        mtv_into(cor, qd, v2)
        for i in range(n):
            dz[j + i] = tau[i] + v2[i] - h[i] + v1[i]
        _task_force_into(jac, v1, rest, f_mob)
        j += n
    if ob.disturbance:
        actuated_mass_into(rb, rrel, pi_dob, rest, mass)
        rnea_into(rb, rrel, qdu, zero, pi_dob, rb.gravity, rest, hu)
        mtv_into(coupling, hu, h)  # C q̇ + g
        gamma = ob.gamma
        mv_into(m_bar, qd, v1)
        for i in range(n):
            v1[i] = gamma * v1[i]  # p = γ M̄ q̇
            v2[i] = -zo[j + i] + h[i] - tau[i] - v1[i]
        # L v = γ M̄ M⁻¹ v
        sol, c2 = take(scratch, c, n)
        solve_spd_into(mass, v2, scratch[c2:], sol)
        mv_into(m_bar, sol, v2)
        for i in range(n):
            dz[j + i] = gamma * v2[i]
            v1[i] = zo[j + i] + v1[i]  # d̂ = z + p
        _task_force_into(jac, v1, rest, f_dob)
