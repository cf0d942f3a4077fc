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

Encoded as ``ob`` = (ints [momentum on, disturbance on], floats [K_O, γ],
π for the momentum observer, π for the disturbance observer, M̄ (n × n)).
"""

from __future__ import annotations

import numpy as np

from .dynamics import relative_rotations, rnea, solve_general, solve_spd, tool_kinematics
from .jit import njit
from .smallmat import mm, mtm, mtv, mv


@njit
def observer_state_size(ob: tuple, n: int) -> int:  # type: ignore[type-arg]
    return n * (ob[0][0] + ob[0][1])


@njit
def coriolis_matrix(rb: tuple, rrel: np.ndarray, qdu: np.ndarray, pi: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
    """C(q, q̇) of the actuated joints (n × n), Christoffel form."""
    coupling = rb[9]
    n = coupling.shape[1]
    zero_acc = np.zeros(qdu.shape[0])
    g0 = np.zeros(3)
    out = np.empty((n, n))
    for j in range(n):
        e = coupling[:, j]
        col = rnea(rb, rrel, 0.5 * (qdu + e), zero_acc, pi, g0) - rnea(
            rb, rrel, 0.5 * (qdu - e), zero_acc, pi, g0)
        out[:, j] = mtv(coupling, col)
    return out


@njit
def _task_force(jac: np.ndarray, tau_ext: np.ndarray) -> np.ndarray:
    """F = −J⁻ᵀ τ_ext (least squares for a non-square J)."""
    jt = jac.T.copy()
    if jt.shape[0] == jt.shape[1]:
        f, ok = solve_general(jt, -tau_ext)
        if ok:
            return f
    return -np.linalg.pinv(jt) @ tau_ext


@njit
def observers_rhs(
    q: np.ndarray, qd: np.ndarray, tau: np.ndarray, zo: np.ndarray, rb: tuple, ob: tuple,  # type: ignore[type-arg]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dz/dt, F̂_momentum [N], F̂_disturbance [N]); absent observers give zeros."""
    ints, floats, pi_mob, pi_dob, m_bar = ob[0], ob[1], ob[2], ob[3], ob[4]
    coupling = rb[9]
    n = q.shape[0]
    m = rb[8].shape[0]
    dz = np.zeros(zo.shape[0])
    f_mob = np.zeros(m)
    f_dob = np.zeros(m)
    if not (ints[0] or ints[1]):
        return dz, f_mob, f_dob
    qu = mv(coupling, q)
    qdu = mv(coupling, qd)
    rrel = relative_rotations(rb, qu)
    _, jac, _, _ = tool_kinematics(rb, qu, qdu, False)
    zero = np.zeros(qu.shape[0])
    j = 0
    if ints[0]:
        mu = np.empty((qu.shape[0], qu.shape[0]))
        for c in range(qu.shape[0]):
            e = np.zeros(qu.shape[0])
            e[c] = 1.0
            mu[:, c] = rnea(rb, rrel, zero, e, pi_mob, np.zeros(3))
        mass = mtm(coupling, mm(mu, coupling))
        grav = mtv(coupling, rnea(rb, rrel, zero, zero, pi_mob, rb[10]))
        cor = coriolis_matrix(rb, rrel, qdu, pi_mob)
        integral = zo[j : j + n]
        r = floats[0] * (mv(mass, qd) - integral)
        dz[j : j + n] = tau + mtv(cor, qd) - grav + r
        f_mob = _task_force(jac, r)
        j += n
    if ints[1]:
        mu = np.empty((qu.shape[0], qu.shape[0]))
        for c in range(qu.shape[0]):
            e = np.zeros(qu.shape[0])
            e[c] = 1.0
            mu[:, c] = rnea(rb, rrel, zero, e, pi_dob, np.zeros(3))
        mass = mtm(coupling, mm(mu, coupling))
        bias = mtv(coupling, rnea(rb, rrel, qdu, zero, pi_dob, rb[10]))
        gamma = floats[1]
        zd = zo[j : j + n]
        p = gamma * mv(m_bar, qd)
        # L v = γ M̄ M⁻¹ v
        dz[j : j + n] = gamma * mv(m_bar, solve_spd(mass, -zd + bias - tau - p))
        f_dob = _task_force(jac, zd + p)
    return dz, f_mob, f_dob
