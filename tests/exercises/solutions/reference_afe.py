"""The paper's whole law, eqs. (7)–(11), written out in plain numpy on the context's
pinocchio model, independently of ``ctx.law`` and of the compiled controller: the
reference a student's controller is compared with (kept in the tests, not shipped).

Sampled like the built-in ``sim.control = "sampled"``: τ from the estimates at the
sample, then one Euler step of every estimate, then F̂_N clamped to its sign.
"""

from __future__ import annotations

import numpy as np

from afe_lab.exercises import Controller


class ReferenceAFE(Controller):
    def step(self, t, q, qd):
        ctx = self.ctx
        g = ctx.gains
        dt = ctx.dt
        lam = g.Lambda
        mask = ctx.estimate_mask
        N = list(ctx.force_axes)
        p, J = ctx.model.kinematics(q)
        if ctx.reference == "joint":
            rows = [s.eval(t) for s in ctx.signals.joints]
            q_d, qd_d, qdd_d = (np.array([r[i] for r in rows]) for i in range(3))
            qd_r = qd_d + lam * (q_d - q)
            qdd_r = qdd_d + lam * (qd_d - qd)
            S = qd_r - qd
            S_p = J @ S
            df_hat = g.Gamma_F * S_p * mask                      # (10), derived sign
            df_hat = self._project(df_hat)
            dxi = np.zeros(0)
            pd_dN = np.zeros(0)
        else:
            m = ctx.m
            p_d, pd_d, pdd_d = np.zeros(m), np.zeros(m), np.zeros(m)
            for a, sig in enumerate(ctx.signals.position):
                if sig is not None:
                    p_d[a], pd_d[a], pdd_d[a] = sig.eval(t)
            rows = [s.eval(t) for s in ctx.signals.force]
            F_d = np.array([r[0] for r in rows])
            dF_d = np.array([r[1] for r in rows])
            ddF_d = np.array([r[2] for r in rows])
            e_F = F_d - self.f_hat[N]
            pd_dN = self.xi_hat * dF_d + g.K_F * e_F             # (8)
            p_d[N] = self.p_dN
            pd_d[N] = pd_dN
            e_p = p_d - p
            ed_p = pd_d - J @ qd
            qd_r = np.linalg.solve(J, lam * e_p + pd_d)
            S = qd_r - qd
            S_p = lam * e_p + ed_p
            df_hat = self._project(g.Gamma_F * S_p * mask)        # (10)
            dxi = g.Gamma_Xi * e_F * dF_d                        # (11)
            pdd_d[N] = dxi * dF_d + self.xi_hat * ddF_d + g.K_F * (dF_d - df_hat[N])
            Jdot = ctx.model.jacobian_dot(q, qd)
            qdd_r = np.linalg.solve(J, lam * ed_p + pdd_d - Jdot @ qd_r)
        tau_known, Y = ctx.model.adapted_regressor(q, qd, qd_r, qdd_r)
        tau = tau_known + Y @ self.phi_hat + g.K_V * S + J.T @ (self.f_hat + g.K_p * S_p)  # (7)
        dphi = g.Gamma_phi * (Y.T @ S)                           # (9)
        self.phi_hat = self.phi_hat + dt * dphi
        f_hat = self.f_hat + dt * df_hat
        if ctx.force_estimate_sign:
            for a in N:
                if ctx.force_estimate_sign * f_hat[a] < 0.0:
                    f_hat[a] = 0.0
        self.f_hat = f_hat
        self.xi_hat = self.xi_hat + dt * dxi
        self.p_dN = self.p_dN + dt * pd_dN
        return tau

    def _project(self, df_hat):
        sign = self.ctx.force_estimate_sign
        for a in self.ctx.force_axes:
            if sign and sign * self.f_hat[a] <= 0.0 and sign * df_hat[a] < 0.0:
                df_hat[a] = 0.0
        return df_hat
