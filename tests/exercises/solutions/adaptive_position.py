"""The reference solution of exercise adaptive-position (kept in the tests, not
shipped): the starter with eqs. (7) and (9) written in.

Exercise adaptive-position: the adaptive position law (7) and the parameter update (9).

The rest of the paper's controller (the reference, the AFE (10), the force loop (8),
(11)) is given (``ctx.law``); write the torque and the update of φ̂ in
:meth:`MyAdaptiveLaw.adaptive_torque`, with the Slotine–Li regressor of the nominal model.

    afe-lab run excitation --controller adaptive-position.py   # run it: out/report.html
    afe-lab grade adaptive-position adaptive-position.py       # grade it
"""

from afe_lab.exercises import Controller


class MyAdaptiveLaw(Controller):
    """The paper's controller, eqs. (7)–(11), with your torque (7) and update (9)."""

    def adaptive_torque(self, q, qd, qd_r, qdd_r, S, S_p, J):
        """(τ [N·m] (n,), dφ̂/dt (n_phi,)) at the sample, eqs. (7) and (9).

        q, qd: the measured q, q̇ (n,); qd_r, qdd_r: the reference q̇_r, q̈_r (n,);
        S = q̇_r − q̇ (n,); S_p = Λ e_p + ė_p (m,); J: the task Jacobian (m × n).
        The estimates are self.phi_hat (n_phi,) and self.f_hat (m,).

        TODO:
          * the regressor: tau_known, Y = self.ctx.model.adapted_regressor(q, qd, qd_r,
            qdd_r) gives M q̈_r + C(q, q̇) q̇_r + g = tau_known + Y φ for any φ, Y (n × n_phi);
          * (7): τ = tau_known + Y φ̂ + K_V S + Jᵀ (F̂ + K_p S_p), gains in self.ctx.gains
            (K_V per joint, K_p per task axis);
          * (9): dφ̂/dt = Γ_φ Yᵀ S, Γ_φ = self.ctx.gains.Gamma_phi (one per parameter).
        """
        g = self.ctx.gains
        tau_known, Y = self.ctx.model.adapted_regressor(q, qd, qd_r, qdd_r)
        tau = tau_known + Y @ self.phi_hat + g.K_V * S + J.T @ (self.f_hat + g.K_p * S_p)
        return tau, g.Gamma_phi * (Y.T @ S)

    def step(self, t, q, qd):
        """τ at t from the measured q, q̇; then every estimate advances by dt."""
        ctx, law = self.ctx, self.ctx.law
        N = list(ctx.force_axes)
        p, J = ctx.model.kinematics(q)
        # the outer force loop (8), the Slotine–Li reference and the AFE (10)
        loop = law.force_loop(t, self.f_hat, self.xi_hat)
        p_d, pd_d, pdd_d = ctx.signals.position_at(t)
        p_d[N], pd_d[N] = self.p_dN, loop.pd_dN
        ref = law.task_reference(p, J, qd, p_d, pd_d)
        df_hat = law.afe_rate(ref.S_p, self.f_hat)
        dxi_hat = law.compliance_rate(loop.e_F, loop.dF_d)
        pdd_d[N] = law.force_reference_acceleration(self.xi_hat, dxi_hat, loop.dF_d,
                                                    loop.ddF_d, df_hat)
        qdd_r = law.reference_acceleration(J, ctx.model.jacobian_dot(q, qd), ref.qd_r,
                                           ref.ed_p, pdd_d)
        # ---- your part: the torque (7) and the parameter update (9)
        tau, dphi_hat = self.adaptive_torque(q, qd, ref.qd_r, qdd_r, ref.S, ref.S_p, J)
        # a digital controller: each estimate advances by dt × its rate at the sample
        dt = ctx.dt
        self.f_hat = law.clamp_force_estimate(self.f_hat + dt * df_hat)
        self.xi_hat = self.xi_hat + dt * dxi_hat
        self.p_dN = self.p_dN + dt * loop.pd_dN
        self.phi_hat = self.phi_hat + dt * dphi_hat
        return tau
