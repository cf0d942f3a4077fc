"""The paper's control law, eqs. (7)–(11), piece by piece in plain numpy: what an exercise
gives you (``ctx.law``) around the piece it asks you to write.

Each method is one box of the block diagram, with the built-in controller's numbers
(:mod:`afe_lab.loop.controller`, compiled; the two agree to rounding).  Notation:
p ∈ Rᵐ the tool's task coordinates, N the force-controlled axes (``ctx.force_axes``),
e_p = p_d − p,

    q̇_r = J†(Λ e_p + ṗ_d),   S = q̇_r − q̇,   S_p = Λ e_p + ė_p          (Slotine–Li)
    τ        = Y φ̂ + K_V S + Jᵀ (F̂ + K_p S_p)                           (7)
    ṗ_dN     = Ξ̂_N Ḟ_dN + K_F e_FN,   e_FN = F_dN − F̂_N                   (8)
    dφ̂/dt   = Γ_φ Yᵀ S                                                   (9)
    dF̂/dt   = ±Γ_F S_p    (the sign: exercise afe-update)                (10)
    dΞ̂_N/dt = Γ_Ξ e_FN Ḟ_dN                                              (11)

A piece an exercise asks for is *withheld*: calling it raises :class:`WithheldPiece`
naming the exercise.  Outside an exercise every piece is there.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from .context import Context

#: The pieces, in the order the law uses them.
PIECES = ("force_loop", "task_reference", "afe_rate", "compliance_rate",
          "force_reference_acceleration", "reference_acceleration", "joint_reference",
          "adaptive_torque", "clamp_force_estimate", "pinv_solve")


class WithheldPiece(RuntimeError):
    """A piece of the law that the exercise asks you to write yourself."""


class ForceLoop(NamedTuple):
    """The outer force loop at t, eq. (8), per force axis."""

    F_d: np.ndarray
    """F_dN [N]."""
    dF_d: np.ndarray
    """Ḟ_dN [N/s]."""
    ddF_d: np.ndarray
    """F̈_dN [N/s²]."""
    e_F: np.ndarray
    """e_FN = F_dN − F̂_N [N]."""
    pd_dN: np.ndarray
    """ṗ_dN = Ξ̂_N Ḟ_dN + K_F e_FN [m/s]."""


class TaskReference(NamedTuple):
    """The Slotine–Li reference in task space and the sliding variables."""

    e_p: np.ndarray
    """e_p = p_d − p [m]."""
    ed_p: np.ndarray
    """ė_p = ṗ_d − J q̇ [m/s]."""
    qd_r: np.ndarray
    """q̇_r = J†(Λ e_p + ṗ_d) [rad/s]."""
    S: np.ndarray
    """S = q̇_r − q̇ [rad/s]."""
    S_p: np.ndarray
    """S_p = Λ e_p + ė_p [m/s] (= J S for a square J)."""


class JointReference(NamedTuple):
    """The joint-space reference (Fig. 11's singular trajectory)."""

    qd_r: np.ndarray
    """q̇_r = q̇_d + Λ(q_d − q) [rad/s]."""
    qdd_r: np.ndarray
    """q̈_r = q̈_d + Λ(q̇_d − q̇) [rad/s²]."""
    S: np.ndarray
    """S = q̇_r − q̇ [rad/s]."""
    S_p: np.ndarray
    """S_p = J S [m/s]."""


def _withheld(name: str, exercise: str) -> Any:
    def piece(*_args: Any, **_kwargs: Any) -> Any:
        raise WithheldPiece(f"ctx.law.{name} is what exercise {exercise!r} asks you to "
                            "write: it is not available here")
    piece.__name__ = name
    return piece


class Law:
    """The law's pieces for one context (``ctx.law``); ``withheld`` names the pieces an
    exercise asks for (they raise :class:`WithheldPiece`)."""

    def __init__(self, ctx: Context, withheld: Iterable[str] = (), exercise: str = "") -> None:
        self.ctx = ctx
        self.withheld = tuple(withheld)
        for name in self.withheld:
            if name not in PIECES:
                raise ValueError(f"unknown piece of the law {name!r}; pieces: {list(PIECES)}")
            setattr(self, name, _withheld(name, exercise))

    # ------------------------------------------------------------ the pieces
    def pinv_solve(self, J: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J† v: the solution of J x = v for a square regular J; the minimum-norm
        Jᵀ(JJᵀ)⁻¹ v for a wide J; damped least squares Jᵀ(JJᵀ + λ²I)⁻¹ v at a
        singularity (λ = ``ctx.pinv_damping``)."""
        m, n = J.shape
        if m == n == 2:  # Cramer's rule: a tenth of np.linalg.solve's cost on a 2 × 2
            (a, b), (c, d) = J.tolist()
            det = a * d - b * c
            if abs(det) > 1e-12 * max(abs(a), abs(b), abs(c), abs(d)) ** 2:
                v0, v1 = v.tolist()
                return np.array([(d * v0 - b * v1) / det, (a * v1 - c * v0) / det])
        elif m == n:
            try:
                return np.linalg.solve(J, v)
            except np.linalg.LinAlgError:  # exactly singular
                pass
        lam2 = self.ctx.pinv_damping ** 2 if m == n else 0.0
        return J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(m), v)

    def force_loop(self, t: float, f_hat: np.ndarray, xi_hat: np.ndarray) -> ForceLoop:
        """Eq. (8) on each force axis: e_FN = F_dN − F̂_N, ṗ_dN = Ξ̂_N Ḟ_dN + K_F e_FN."""
        ctx = self.ctx
        F_d, dF_d, ddF_d = ctx.signals.force_at(t)
        e_F = F_d - np.asarray(f_hat)[list(ctx.force_axes)]
        return ForceLoop(F_d, dF_d, ddF_d, e_F, xi_hat * dF_d + ctx.gains.K_F * e_F)

    def task_reference(self, p: np.ndarray, J: np.ndarray, qd: np.ndarray, p_d: np.ndarray,
                       pd_d: np.ndarray) -> TaskReference:
        """e_p, ė_p, q̇_r = J†(Λ e_p + ṗ_d), S = q̇_r − q̇, S_p = Λ e_p + ė_p."""
        lam = self.ctx.gains.Lambda
        e_p = p_d - p
        ed_p = pd_d - J @ qd
        qd_r = self.pinv_solve(J, lam * e_p + pd_d)
        return TaskReference(e_p, ed_p, qd_r, qd_r - qd, lam * e_p + ed_p)

    def afe_rate(self, S_p: np.ndarray, f_hat: np.ndarray) -> np.ndarray:
        """dF̂/dt, eq. (10) with the sign derived from the Lyapunov function (16), on the
        estimated axes (0 elsewhere); on a force axis the rate stops at zero instead of
        pushing ``force_estimate_sign``·F̂_N across it (Section 5)."""
        ctx = self.ctx
        rate = ctx.gains.Gamma_F * S_p * ctx.estimate_mask
        sign = ctx.force_estimate_sign
        if sign:
            for a in ctx.force_axes:
                if sign * f_hat[a] <= 0.0 and sign * rate[a] < 0.0:
                    rate[a] = 0.0
        return rate

    def compliance_rate(self, e_F: np.ndarray, dF_d: np.ndarray) -> np.ndarray:
        """dΞ̂_N/dt = Γ_Ξ e_FN Ḟ_dN, eq. (11)."""
        return self.ctx.gains.Gamma_Xi * e_F * dF_d

    def force_reference_acceleration(self, xi_hat: np.ndarray, dxi_hat: np.ndarray,
                                     dF_d: np.ndarray, ddF_d: np.ndarray,
                                     df_hat: np.ndarray) -> np.ndarray:
        """p̈_dN, the derivative of (8): (dΞ̂_N/dt) Ḟ_dN + Ξ̂_N F̈_dN + K_F (Ḟ_dN − dF̂_N/dt)."""
        ctx = self.ctx
        df_n = np.asarray(df_hat)[list(ctx.force_axes)]
        return dxi_hat * dF_d + xi_hat * ddF_d + ctx.gains.K_F * (dF_d - df_n)

    def reference_acceleration(self, J: np.ndarray, Jdot: np.ndarray, qd_r: np.ndarray,
                               ed_p: np.ndarray, pdd_d: np.ndarray) -> np.ndarray:
        """q̈_r = J†(Λ ė_p + p̈_d − J̇ q̇_r) (from J q̇_r = Λ e_p + ṗ_d, analytic)."""
        return self.pinv_solve(J, self.ctx.gains.Lambda * ed_p + pdd_d - Jdot @ qd_r)

    def joint_reference(self, t: float, q: np.ndarray, qd: np.ndarray,
                        J: np.ndarray) -> JointReference:
        """The joint-space reference: q̇_r = q̇_d + Λ(q_d − q), q̈_r = q̈_d + Λ(q̇_d − q̇),
        S = q̇_r − q̇, S_p = J S (no Jacobian inverse)."""
        lam = self.ctx.gains.Lambda
        q_d, qd_d, qdd_d = self.ctx.signals.joints_at(t)
        qd_r = qd_d + lam * (q_d - q)
        s = qd_r - qd
        return JointReference(qd_r, qdd_d + lam * (qd_d - qd), s, J @ s)

    def adaptive_torque(self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                        qdd_r: np.ndarray, S: np.ndarray, S_p: np.ndarray, J: np.ndarray,
                        phi_hat: np.ndarray, f_hat: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
        """(τ, dφ̂/dt): eq. (7) τ = Y φ̂ + K_V S + Jᵀ(F̂ + K_p S_p), with
        Y φ̂ = τ_known + Y_φ φ̂, and eq. (9) dφ̂/dt = Γ_φ Y_φᵀ S."""
        g = self.ctx.gains
        tau_known, y_phi = self.ctx.model.adapted_regressor(q, qd, qd_r, qdd_r)
        tau = tau_known + y_phi @ phi_hat + g.K_V * S + J.T @ (f_hat + g.K_p * S_p)
        return tau, g.Gamma_phi * (y_phi.T @ S)

    def clamp_force_estimate(self, f_hat: np.ndarray) -> np.ndarray:
        """F̂ with force_estimate_sign·F̂_N ≥ 0 on the force axes (after a step)."""
        sign = self.ctx.force_estimate_sign
        out = np.array(f_hat, dtype=float)
        if sign:
            for a in self.ctx.force_axes:
                if sign * out[a] < 0.0:
                    out[a] = 0.0
        return out
