"""The AFE-based adaptive hybrid force/position controller, eqs. (7)–(11).

Notation (the paper's): task coordinates p ∈ Rᵐ split into force-controlled axes N
and position-controlled axes T.  With e_p = p_d − p,

    q̇_r = J†(Λ e_p + ṗ_d),   S = q̇_r − q̇,   S_p = Λ e_p + ė_p   (= J S for square J)

    τ      = Y(q, q̇, q̇_r, q̈_r) φ̂ + K_V S + Jᵀ (F̂ + K_p S_p)          (7)
    ṗ_dN   = Ξ̂_N Ḟ_dN + K_F e_FN,   e_FN = F_dN − F̂_N                  (8)
    dφ̂/dt = Γ_φ Yᵀ S                                                  (9)
    dF̂/dt = + Γ_F S_p        (the paper prints −Γ_F S_p: see below)   (10)
    dΞ̂_N/dt = Γ_Ξ e_FN Ḟ_dN                                           (11)

Where the code departs from the printed text, and why.  Substituting (7) into the
plant (1), M q̈ + C q̇ + g + Jᵀ F = τ, gives the closed loop (13):

    M Ṡ = Y φ̃ − C S − K_V S + Jᵀ F̃ − Jᵀ K_p S_p,   φ̃ = φ − φ̂,  F̃ = F − F̂.

The Lyapunov function (16) contains ½ SᵀMS + ½ F̃ᵀ Γ_F⁻¹ F̃.  Its derivative along (13)
contains Sᵀ Jᵀ F̃ = S_pᵀ F̃ and, with F constant as the proof assumes,
dF̃/dt = −dF̂/dt, the term −(dF̂/dt)ᵀ Γ_F⁻¹ F̃.  They cancel only if
dF̂/dt = +Γ_F S_p.  The printed (10) has a minus sign; with it the two terms add,
and in simulation the estimate runs away (positive feedback: a robot pushed back by
the wall lags its reference, S_p grows in the direction of F, and the printed law
drives F̂ the other way).  The same cancellation confirms (9) as printed
(Sᵀ Y φ̃ against −(dφ̂/dt)ᵀ Γ_φ⁻¹ φ̃) and (11) as printed
(Ḟ_dᵀ Ξ̃ᵀ e_F against −trace(Ξ̃ᵀ Γ_Ξ⁻¹ dΞ̂/dt)).  ``force_update="printed"`` keeps
the printed sign for the regression test and the errata lesson.

q̈_r is analytic: J q̇_r = v_r = Λ e_p + ṗ_d, so J q̈_r = Λ ė_p + p̈_d − J̇ q̇_r, with
p̈_dN = (dΞ̂/dt) Ḟ_dN + Ξ̂ F̈_dN + K_F (Ḟ_dN − dF̂_N/dt) from (8), (10), (11).
(For a wide J the null-space term of d(J†)/dt is omitted; every shipped robot is square.)

Joint-space reference (the singular trajectory of Fig. 11): q̇_r = q̇_d + Λ(q_d − q),
q̈_r = q̈_d + Λ(q̇_d − q̇), S_p = J S — no Jacobian inverse anywhere.

F̂ is estimated in a chosen set of task axes (Remark 1); in the others F̂ ≡ 0.  In the
force-controlled axes F̂ can be kept on one side of zero (``force_estimate_sign``), as
the paper does in Section 5 ("the estimated force is limited to positive values").

The controller reads measured q and q̇ (noisy when noise is on) and nothing else.

State z = [φ̂ (n_φ), F̂ (m), Ξ̂_N (n_N), p_dN (n_N), q̇_f (n, only with a velocity filter)].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .robot import RobotModel
from .signals import ScalarSignal
from .smallmat import matvec, pinv_solve, tmatvec


@dataclass
class Gains:
    """Controller gains, each a diagonal given by its entries.

    Lambda: Λ [1/s], per task axis (per joint in joint-reference mode).
    K_V: [N·m·s/rad] per joint.  K_p: [N·s/m] per task axis.
    Gamma_phi: Γ_φ per adapted parameter.  Gamma_F: Γ_F [N/m] per task axis.
    K_F: [m/(N·s)] per force axis.  Gamma_Xi: Γ_Ξ [m/N³·s] per force axis.
    """

    Lambda: list[float]
    K_V: list[float]
    K_p: list[float]
    Gamma_phi: list[float]
    Gamma_F: list[float]
    K_F: list[float]
    Gamma_Xi: list[float]


@dataclass
class ControllerConfig:
    force_axes: list[int]                 # N, indices into the task axes
    estimate_axes: list[int]              # where F̂ is estimated
    force_signals: list[ScalarSignal]     # F_dN(t), one per force axis [N]
    position_signals: list[ScalarSignal | None]  # p_d(t) per task axis (None on N axes) [m]
    joint_signals: list[ScalarSignal] | None = None  # q_d(t) per joint [rad] (joint mode)
    force_estimate_sign: int = 1          # +1: F̂_N ≥ 0; −1: F̂_N ≤ 0; 0: unconstrained
    force_update: str = "derived"         # "derived" (+Γ_F S_p) or "printed" (−Γ_F S_p)
    velocity_filter: float = 0.0          # first-order filter cut-off on q̇ [rad/s]; 0 = off
    singular_damping: float = 1e-6        # damped least squares at exact singularities
    extra: dict[str, float] = field(default_factory=dict)


class AFEController:
    """Eqs. (7)–(11) on a nominal robot model; see the module docstring."""

    def __init__(self, model: RobotModel, config: ControllerConfig, gains: Gains) -> None:
        self.model = model
        self.config = config
        self.gains = gains
        self.n, self.m = model.n, model.m
        self.n_phi = len(model.adapted)
        self.N = list(config.force_axes)
        self.n_N = len(self.N)
        self.joint_mode = config.joint_signals is not None
        self.filtered = config.velocity_filter > 0.0
        self.i_phi = 0
        self.i_F = self.n_phi
        self.i_Xi = self.i_F + self.m
        self.i_pdN = self.i_Xi + self.n_N
        self.i_vf = self.i_pdN + self.n_N
        self.n_state = self.i_vf + (self.n if self.filtered else 0)
        self.estimate_mask = [1.0 if a in config.estimate_axes else 0.0 for a in range(self.m)]
        self.force_update_sign = 1.0 if config.force_update == "derived" else -1.0

    # ----------------------------------------------------------------- state
    def initial_state(
        self,
        q0: np.ndarray,
        qd0: np.ndarray,
        phi_hat0: list[float],
        force_hat0: list[float],
        xi_hat0: list[float],
    ) -> list[float]:
        p0, _ = self.model.kinematics(np.asarray(q0, float))
        p0 = p0.tolist()
        z = list(phi_hat0) + [f * m for f, m in zip(force_hat0, self.estimate_mask, strict=True)]
        z += list(xi_hat0) + [p0[a] for a in self.N]
        if self.filtered:
            z += list(np.asarray(qd0, float))
        return z

    def measured_velocity(self, qd_meas: list[float], z: list[float]) -> list[float]:
        return z[self.i_vf : self.i_vf + self.n] if self.filtered else qd_meas

    # -------------------------------------------------------------- the law
    def evaluate(
        self, t: float, q: np.ndarray, qd_meas: np.ndarray, z: list[float], outputs: bool = False
    ) -> tuple[list[float], list[float], dict[str, list[float]] | None]:
        """(τ [N·m], dz/dt, outputs) at time t from measured q, q̇ and the controller state z."""
        model, g, cfg = self.model, self.gains, self.config
        n, m, N = self.n, self.m, self.N
        qd_list = qd_meas.tolist()
        if self.filtered:
            vf = z[self.i_vf : self.i_vf + n]
            wc = cfg.velocity_filter
            dvf = [wc * (a - b) for a, b in zip(qd_list, vf, strict=True)]
            qd_list = vf
            qd = np.array(vf)
        else:
            dvf = []
            qd = qd_meas
        p_arr, j_arr = model.kinematics(q)
        p = p_arr.tolist()
        jac = j_arr.tolist()
        pdot = matvec(jac, qd_list)
        phi_hat = z[: self.n_phi]
        f_hat = z[self.i_F : self.i_F + m]
        xi_hat = z[self.i_Xi : self.i_Xi + self.n_N]
        lam = g.Lambda

        if self.joint_mode:
            qs = q.tolist()
            ref = [s.eval(t) for s in cfg.joint_signals]  # type: ignore[union-attr]
            qd_r = [r[1] + lam[i] * (r[0] - qs[i]) for i, r in enumerate(ref)]
            qdd_r = [r[2] + lam[i] * (r[1] - qd_list[i]) for i, r in enumerate(ref)]
            s_vec = [a - b for a, b in zip(qd_r, qd_list, strict=True)]
            s_p = matvec(jac, s_vec)
            df_hat = [self.force_update_sign * g.Gamma_F[a] * s_p[a] * self.estimate_mask[a]
                      for a in range(m)]
            self._project(f_hat, df_hat)
            dxi: list[float] = []
            dpdN: list[float] = []
            e_f: list[float] = []
            fd_vals: list[float] = []
            p_des: list[float] = []
        else:
            # desired trajectory: signals on T axes, outer force loop (8) on N axes
            p_des = [0.0] * m
            pd_des = [0.0] * m
            pdd_des = [0.0] * m
            for a, sig in enumerate(cfg.position_signals):
                if sig is not None:
                    p_des[a], pd_des[a], pdd_des[a] = sig.eval(t)
            fd = [sig.eval(t) for sig in cfg.force_signals]
            for k, a in enumerate(N):
                p_des[a] = z[self.i_pdN + k]
            e_p = [p_des[a] - p[a] for a in range(m)]
            # ṗ_dN from (8) needs F̂ only (not its derivative): first pass
            fd_vals = [f[0] for f in fd]
            e_f = [fd[k][0] - f_hat[a] for k, a in enumerate(N)]
            dpdN = [xi_hat[k] * fd[k][1] + g.K_F[k] * e_f[k] for k in range(self.n_N)]
            for k, a in enumerate(N):
                pd_des[a] = dpdN[k]
            ed_p = [pd_des[a] - pdot[a] for a in range(m)]
            v_r = [lam[a] * e_p[a] + pd_des[a] for a in range(m)]
            qd_r = pinv_solve(jac, v_r, cfg.singular_damping)
            s_vec = [a - b for a, b in zip(qd_r, qd_list, strict=True)]
            s_p = [lam[a] * e_p[a] + ed_p[a] for a in range(m)]
            df_hat = [self.force_update_sign * g.Gamma_F[a] * s_p[a] * self.estimate_mask[a]
                      for a in range(m)]
            self._project(f_hat, df_hat)
            dxi = [g.Gamma_Xi[k] * e_f[k] * fd[k][1] for k in range(self.n_N)]
            for k, a in enumerate(N):
                pdd_des[a] = (dxi[k] * fd[k][1] + xi_hat[k] * fd[k][2]
                              + g.K_F[k] * (fd[k][1] - df_hat[a]))
            jd = model.jacobian_dot(q, qd).tolist()
            jd_qdr = matvec(jd, qd_r)
            rhs = [lam[a] * ed_p[a] + pdd_des[a] - jd_qdr[a] for a in range(m)]
            qdd_r = pinv_solve(jac, rhs, cfg.singular_damping)

        tau_known, y_phi = model.adapted_regressor(q, qd, np.array(qd_r), np.array(qdd_r))
        tau_known = tau_known.tolist()
        y_phi = y_phi.tolist()
        kv = g.K_V
        force_term = [f_hat[a] + g.K_p[a] * s_p[a] for a in range(m)]
        jt_force = tmatvec(jac, force_term)
        tau = [
            tau_known[i]
            + sum(y_phi[i][k] * phi_hat[k] for k in range(self.n_phi))
            + kv[i] * s_vec[i]
            + jt_force[i]
            for i in range(n)
        ]
        y_t_s = tmatvec(y_phi, s_vec) if self.n_phi else []
        dphi = [g.Gamma_phi[k] * y_t_s[k] for k in range(self.n_phi)]
        dz = dphi + df_hat + dxi + dpdN + dvf
        if not outputs:
            return tau, dz, None
        if self.joint_mode:
            qdes = np.array([s.eval(t)[0] for s in cfg.joint_signals])  # type: ignore[union-attr]
            p_des = model.tool_position(qdes).tolist()
        out = {
            "p": p,
            "p_des": p_des,
            "f_hat": list(f_hat),
            "f_des": fd_vals,
            "xi_hat": list(xi_hat),
            "phi_hat": list(phi_hat),
            "e_f": e_f,
            "s": s_vec,
        }
        return tau, dz, out

    def _project(self, f_hat: list[float], df_hat: list[float]) -> None:
        """Keep sign·F̂_N ≥ 0: stop the estimate at zero instead of crossing it."""
        sign = self.config.force_estimate_sign
        if sign == 0:
            return
        for a in self.N:
            if sign * f_hat[a] <= 0.0 and sign * df_hat[a] < 0.0:
                df_hat[a] = 0.0

    def clamp_state(self, z: np.ndarray) -> None:
        """After each step: sign·F̂_N ≥ 0 exactly (the projection keeps it there in between)."""
        sign = self.config.force_estimate_sign
        if sign == 0:
            return
        for a in self.N:
            i = self.i_F + a
            if sign * z[i] < 0.0:
                z[i] = 0.0

    # ---------------------------------------------------------- live changes
    def set_gains(self, gains: Gains) -> None:
        self.gains = gains
