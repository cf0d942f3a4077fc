"""Linear predictions of the closed loop (Section 5): the AFE's transfer function (32)–(33)
corrected, the full linearisation of the loop at rest at a pose (:func:`linear_model`),
and the eigenvalues of the flexible joint (36) as printed and with the physical signs
(:func:`flexible_joint_eigenvalues`).

The estimator alone, with an exact model and F̂ estimated on every task axis: (13) with
S_p = J S and dF̂/dt = Γ_F S_p gives

    M J⁻¹ Γ_F⁻¹ F̂̈ + (K_V J⁻¹ + Jᵀ K_p) Γ_F⁻¹ F̂̇ + Jᵀ F̂ = Jᵀ F,

that is F̂(s) = (I s² + β s + α)⁻¹ α F(s) with

    α = Γ_F J M⁻¹ Jᵀ,   β = Γ_F J M⁻¹ (Jᵀ K_p + K_V J⁻¹) Γ_F⁻¹          (32), (33)

(the printed (33) has α without Γ_F — dimensionally 1/kg, not 1/s² — and C and J̇
terms that vanish at rest).  :func:`afe_alpha_beta` returns these two matrices;
:func:`linear_model` linearises the closed loop (robot (1), law (7), updates (8), (10))
at rest at the pose a step starts from — position loop, force loop with the wall, a
model error M̂ ≠ M, the velocity filter, the estimated-axes selection, either sign of
(10), the flexible joints of (36) (physical signs, encoders on either side), the
viscous joint friction and its known or adapted model — as a state-space model, of which
the (α, β) form is the exact reduction when M̂ = M.  Noise, Coulomb friction (not
differentiable at rest), contact friction and the projection F̂_N ≥ 0 are not in the
prediction: they are what the measurement (:mod:`.measure`) adds.

With flexible joints and the encoders on the motors, the joint springs sit in series
with the environment: to first order the force loop sees the stiffness
K_eff = (K_e⁻¹ + [J K_m⁻¹ Jᵀ]_NN)⁻¹ instead of K_e (:func:`series_stiffness`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.gains import expand
from ..config.scenario import scenario_robot
from .measure import SQRT_HALF, bandwidth, refine_bandwidth


def afe_alpha_beta(M: np.ndarray, J: np.ndarray, K_p: np.ndarray, K_V: np.ndarray,
                   Gamma_F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(α, β) of F̂(s) = (I s² + β s + α)⁻¹ α F(s), the corrected (32)–(33)."""
    gam = np.diag(Gamma_F)
    jinv = np.linalg.pinv(J)
    minv_jt = np.linalg.solve(M, J.T)
    alpha = gam @ J @ minv_jt
    beta = gam @ J @ np.linalg.solve(M, J.T @ np.diag(K_p) + np.diag(K_V) @ jinv) \
        @ np.linalg.inv(gam)
    return alpha, beta


@dataclass
class LinearModel:
    """ẋ = A x + (B0 + s B1 + s² B2) u,  y = C x: a linearised closed loop.

    ``inputs`` and ``outputs`` name the columns of B and rows of C (trace names:
    ``f_x`` an applied force, ``f_x_des`` a desired force; ``f_x_hat`` an estimate).
    """

    A: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C: np.ndarray
    inputs: list[str]
    outputs: list[str]

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def frequency_response(self, omega: np.ndarray, inp: str, out: str) -> np.ndarray:
        i = self.inputs.index(inp)
        o = self.outputs.index(out)
        n = self.A.shape[0]
        res = np.empty(len(omega), dtype=complex)
        for k, w in enumerate(np.asarray(omega, dtype=float)):
            s = 1j * w
            b = self.B0[:, i] + s * self.B1[:, i] + s * s * self.B2[:, i]
            res[k] = self.C[o] @ np.linalg.solve(s * np.eye(n) - self.A, b)
        return res

    def dc_gain(self, inp: str, out: str) -> float:
        return float(self.frequency_response(np.array([0.0]), inp, out)[0].real)

    def bandwidth(self, inp: str, out: str, w_max: float = 1e4) -> float:
        grid = np.logspace(-2, math.log10(w_max), 600)
        resp = self.frequency_response(grid, inp, out)
        dc = self.dc_gain(inp, out)
        bw = bandwidth(grid, resp, dc)
        if not math.isfinite(bw):
            return bw
        k = int(np.searchsorted(grid, bw))
        lo, hi = grid[max(k - 1, 0)], grid[min(k, len(grid) - 1)]
        level = abs(dc) * SQRT_HALF
        if abs(self.frequency_response(np.array([lo]), inp, out)[0]) >= level:
            bw = refine_bandwidth(
                lambda w: self.frequency_response(np.array([w]), inp, out)[0], lo, hi, level)
        return float(bw)

    def step_response(self, t: np.ndarray, inp: str, out: str, amplitude: float = 1.0
                      ) -> np.ndarray:
        """Response to an ideal step at t = 0 (B1, B2 must be zero)."""
        i = self.inputs.index(inp)
        o = self.outputs.index(out)
        w, v = np.linalg.eig(self.A)
        b = amplitude * self.B0[:, i]
        c = self.C[o]
        # x(t) = V diag((e^{λt} − 1)/λ) V⁻¹ b
        coef = np.linalg.solve(v, b.astype(complex))
        cv = c @ v
        out_t = np.empty(len(t))
        for k, tk in enumerate(t):
            g = np.where(np.abs(w) > 1e-12, np.expm1(w * tk) / np.where(w == 0, 1, w), tk)
            out_t[k] = float(np.real(cv @ (g * coef)))
        return out_t


def linear_model(scenario: Any, q0: np.ndarray, *, kind: str, phi_hat: dict[str, float]
                 | None = None, xi_hat: float | None = None) -> LinearModel:
    """Linearise the closed loop of a scenario at rest at joint angles q0.

    kind = "afe": the environment applies a force (input ``f_<a>`` for every task axis);
    kind = "force": a wall on ``environment.axis`` with stiffness K_e, the force loop (8)
    on the force axes (input ``f_<a>_des``).  Outputs: ``f_<a>_hat`` and ``f_<a>`` for
    every task axis.  ``phi_hat`` (default: initial.phi_hat) sets the controller's model
    M̂; ``xi_hat`` (default initial.xi_hat) the constant Ξ̂ of the feed-forward in (8).

    Assumes a task-space reference, a square Jacobian, gravity either absent from the
    task plane or known to the controller, and no contact friction.  With
    ``disturbances.flexibility`` on, the state has the motor angles too and the
    controller reads the side the encoders are on; the static deflection (second order)
    is left out.
    """
    from ..model.robot import RobotModel

    definition = scenario_robot(scenario)
    true_model = RobotModel(definition, phi=scenario.get("plant.phi") or None)
    hat = dict(scenario.get("initial.phi_hat"))
    if phi_hat:
        hat.update(phi_hat)
    ctrl_model = RobotModel(definition, phi=hat or None)
    q0 = np.asarray(q0, dtype=float)
    n, m = true_model.n, true_model.m
    axes = list(definition.task_axes)
    M = true_model.mass_matrix(q0)
    M_hat = ctrl_model.mass_matrix(q0)
    J = true_model.jacobian(q0)
    jinv = np.linalg.pinv(J)
    g = scenario.get("gains")
    c = scenario.get("controller")
    lam = expand(g["Lambda"], m, "gains.Lambda")
    kv = expand(g["K_V"], n, "gains.K_V")
    kp = expand(g["K_p"], m, "gains.K_p")
    gf = expand(g["Gamma_F"], m, "gains.Gamma_F")
    est = axes if c["estimate_axes"] == "all" else list(c["estimate_axes"])
    emask = np.array([1.0 if a in est else 0.0 for a in axes])
    sign = 1.0 if c["force_update"] == "derived" else -1.0
    omega_c = float(c["velocity_filter"])
    filtered = omega_c > 0.0
    if kind == "force":
        fax = axes if c["force_axes"] == "all" else list(c["force_axes"])
        force_idx = [axes.index(a) for a in fax]
    else:
        force_idx = []
    n_n = len(force_idx)
    # K_F and Ξ̂ per force axis; the AFE alone (kind = "afe") has none
    kf = expand(g["K_F"], n_n, "gains.K_F") if n_n else np.zeros(0)
    xi0 = scenario.get("initial.xi_hat") if xi_hat is None else float(xi_hat)
    xi = expand(xi0, n_n, "initial.xi_hat") if n_n else np.zeros(0)
    env_axis = axes.index(scenario.get("environment.axis"))
    k_e = float(scenario.get("environment.stiffness"))
    flex = scenario.get("disturbances.flexibility")
    flexible = bool(flex["enabled"])
    fkey = "disturbances.flexibility"
    k_m = expand(flex["stiffness"], n, f"{fkey}.stiffness")
    b_m = expand(flex["damping"], n, f"{fkey}.damping")
    i_m = expand(flex["motor_inertia"], n, f"{fkey}.motor_inertia")
    motor_side = flexible and flex["measured"] == "motor"
    b_v = expand(scenario.get("plant.friction.viscous"), n, "plant.friction.viscous")
    model = c["friction"]["model"]
    b_v_hat = (expand(c["friction"]["viscous"], n, "controller.friction.viscous")
               if model in ("known", "adapted") else np.zeros(n))  # adapted: φ̂_B(0)
    # state: δq (n), q̇ (n), [δq_m (n), q̇_m (n)], F̂ (m), p_dN (n_N), q̇_f (n if filtered)
    i_q, i_v = 0, n
    i_qm, i_vm = 2 * n, 3 * n
    i_f = (4 if flexible else 2) * n
    i_p = i_f + m
    i_vf = i_p + n_n
    size = i_vf + (n if filtered else 0)

    def contact_force(dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        if kind == "afe":
            return u.copy()
        f = np.zeros(m)
        f[env_axis] = k_e * (J @ dq)[env_axis]
        return f

    def rhs(x: np.ndarray, u: np.ndarray, du: np.ndarray, ddu: np.ndarray) -> np.ndarray:
        dq, v, fh = x[i_q:i_v], x[i_v:i_v + n], x[i_f:i_p]
        pdn = x[i_p:i_vf]
        q_meas, v_meas = (x[i_qm:i_vm], x[i_vm:i_f]) if motor_side else (dq, v)
        vm = x[i_vf:size] if filtered else v_meas
        fd = np.array([u[a] for a in force_idx]) if kind == "force" else np.zeros(0)
        dfd = np.array([du[a] for a in force_idx]) if kind == "force" else np.zeros(0)
        ddfd = np.array([ddu[a] for a in force_idx]) if kind == "force" else np.zeros(0)
        ef = fd - fh[force_idx] if n_n else np.zeros(0)
        dpdn = xi * dfd + kf * ef  # (8)
        pd = np.zeros(m)
        pd_dot = np.zeros(m)
        for k, a in enumerate(force_idx):
            pd[a] = pdn[k]
            pd_dot[a] = dpdn[k]
        e_p = pd - J @ q_meas
        ed_p = pd_dot - J @ vm
        qr_d = jinv @ (lam * e_p + pd_dot)
        s = qr_d - vm
        s_p = J @ s
        dfh = sign * gf * s_p * emask  # (10)
        pdd = np.zeros(m)
        for k, a in enumerate(force_idx):
            pdd[a] = xi[k] * ddfd[k] + kf[k] * (dfd[k] - dfh[a])
        qr_dd = jinv @ (lam * ed_p + pdd)  # J̇ q̇_r is of second order at rest
        tau = M_hat @ qr_dd + kv * s + J.T @ (fh + kp * s_p)  # (7); C q̇_r: second order
        tau = tau + b_v_hat * vm  # the model's viscous friction (Coulomb: not at rest)
        f = contact_force(dq, u)
        out = np.zeros(size)
        out[i_q:i_v] = v
        if flexible:  # (36), physical signs
            spring = k_m * (x[i_qm:i_vm] - dq) + b_m * (x[i_vm:i_f] - v)
            out[i_v:i_v + n] = np.linalg.solve(M, spring - J.T @ f - b_v * v)
            out[i_qm:i_vm] = x[i_vm:i_f]
            out[i_vm:i_f] = (tau - spring) / i_m
        else:
            out[i_v:i_v + n] = np.linalg.solve(M, tau - J.T @ f - b_v * v)
        out[i_f:i_p] = dfh
        out[i_p:i_vf] = dpdn
        if filtered:
            out[i_vf:size] = omega_c * (v_meas - vm)
        return out

    zero_x = np.zeros(size)
    zero_u = np.zeros(m)
    A = np.column_stack([rhs(e, zero_u, zero_u, zero_u) for e in np.eye(size)])
    B0 = np.column_stack([rhs(zero_x, e, zero_u, zero_u) for e in np.eye(m)])
    B1 = np.column_stack([rhs(zero_x, zero_u, e, zero_u) for e in np.eye(m)])
    B2 = np.column_stack([rhs(zero_x, zero_u, zero_u, e) for e in np.eye(m)])
    rows = []
    outputs = []
    for a in range(m):
        r = np.zeros(size)
        r[i_f + a] = 1.0
        rows.append(r)
        outputs.append(f"f_{axes[a]}_hat")
    # F̂ on an axis that is not estimated stays 0: drop that (uncontrollable) state
    live = [i for i in range(size) if not (i_f <= i < i_p and emask[i - i_f] == 0.0)]
    A, B0, B1, B2 = A[np.ix_(live, live)], B0[live], B1[live], B2[live]
    if kind == "afe":
        inputs = [f"f_{a}" for a in axes]  # the applied force; F itself is the input
    else:
        inputs = [f"f_{a}_des" for a in axes]
        for a in range(m):
            r = np.zeros(size)
            if a == env_axis:
                r[i_q:i_v] = k_e * J[a]
            rows.append(r)
            outputs.append(f"f_{axes[a]}")
    return LinearModel(A, B0, B1, B2, np.array(rows)[:, live], inputs, outputs)


def series_stiffness(k_e: float, J: np.ndarray, K_m: np.ndarray, axis: int) -> float:
    """K_eff = (K_e⁻¹ + [J K_m⁻¹ Jᵀ]_aa)⁻¹ [N/m]: the environment in series with the joint
    springs, as the motor encoders see it (the tool's compliance J K_m⁻¹ Jᵀ along ``axis``
    adds to the wall's)."""
    c = float((J @ np.diag(1.0 / np.asarray(K_m, dtype=float)) @ J.T)[axis, axis])
    return 1.0 / (1.0 / k_e + c)


def flexible_joint_eigenvalues(M: np.ndarray, K_m: np.ndarray, B_m: np.ndarray,
                               I_m: np.ndarray, printed: bool) -> np.ndarray:
    """Eigenvalues of the joint deflection δ = q − q_m of (36) at rest, τ = 0, F = 0.

    Physical signs (the plant's), the damper between motor and link on both sides:

        M q̈ = −K δ − B δ̇,   I_m q̈_m = +K δ + B δ̇
        ⇒ δ̈ = −(M⁻¹ + I_m⁻¹)(K δ + B δ̇)          (stable: a damped joint mode).

    (36) taken literally: the link equation M q̈ + … + K(q − q_m) = 0 has no damper, the
    motor equation I_m q̈_m + B_m(q̇ − q̇_m) + K_m(q − q_m) = τ has the spring and the
    damper with the link's sign:

        M q̈ = −K δ,   I_m q̈_m = −K δ − B δ̇
        ⇒ δ̈ = −(M⁻¹ − I_m⁻¹) K δ + I_m⁻¹ B δ̇,

    exponentially unstable whenever M⁻¹ − I_m⁻¹ has a negative eigenvalue (a direction in
    which the motor is lighter than the link), and anti-damped (+B/(2I_m) per mode, about)
    even when it has none: the printed damper feeds energy in.  Never right.  The
    rigid-body motion (q = q_m drifting, eigenvalue 0) does not involve δ and is left out.
    """
    n = M.shape[0]
    minv = np.linalg.inv(M)
    im_inv = np.diag(1.0 / np.asarray(I_m, dtype=float))
    k = np.diag(np.asarray(K_m, dtype=float))
    b = np.diag(np.asarray(B_m, dtype=float))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    if printed:
        A[n:, :n] = -(minv - im_inv) @ k
        A[n:, n:] = im_inv @ b
    else:
        A[n:, :n] = -(minv + im_inv) @ k
        A[n:, n:] = -(minv + im_inv) @ b
    return np.linalg.eigvals(A)
