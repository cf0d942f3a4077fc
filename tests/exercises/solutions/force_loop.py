"""The reference solution of exercise force-loop (kept in the tests, not shipped):
the starter with eqs. (8) and (11) written in.

Exercise force-loop: the outer force loop (8) and the compliance estimate (11).

The inner loop (the adaptive position controller with the AFE, eqs. (7), (9), (10)) is
given (``ctx.law``); write the outer loop in :meth:`MyForceLoop.force_loop` and
:meth:`MyForceLoop.compliance_update`.

    afe-lab run paper-sim1 --controller force-loop.py     # run it: out/report.html
    afe-lab grade force-loop force-loop.py                # grade it (held-out cases too)
"""


from afe_lab.exercises import Controller


class MyForceLoop(Controller):
    """The paper's controller, eqs. (7)–(11), with your outer loop (8), (11)."""

    def force_loop(self, t):
        """Eq. (8) on the force axes N, at t [s].  Returns (F_d, Ḟ_d, F̈_d, e_F, ṗ_dN),
        each an array with one entry per force axis (ctx.n_force).

        The desired force and its derivatives are given.  TODO:
          * the force error e_FN = F_dN − F̂_N, with F̂_N the estimate on the force
            axes: self.f_hat[list(ctx.force_axes)] [N];
          * the reference's rate ṗ_dN = Ξ̂_N Ḟ_dN + K_F e_FN [m/s], with Ξ̂_N
            self.xi_hat [m/N] and K_F ctx.gains.K_F [m/(N·s)].
        """
        ctx = self.ctx
        F_d, dF_d, ddF_d = ctx.signals.force_at(t)
        e_F = F_d - self.f_hat[list(ctx.force_axes)]
        pd_dN = self.xi_hat * dF_d + ctx.gains.K_F * e_F
        return F_d, dF_d, ddF_d, e_F, pd_dN

    def compliance_update(self, e_F, dF_d, ddF_d, df_hat):
        """Eq. (11) and the derivative of (8).  Returns (dΞ̂_N/dt, p̈_dN), one entry per
        force axis; df_hat is dF̂/dt per task axis (m,) [N/s] (the AFE's, eq. (10)).

        TODO:
          * dΞ̂_N/dt = Γ_Ξ e_FN Ḟ_dN, Γ_Ξ = ctx.gains.Gamma_Xi;
          * p̈_dN = d/dt of (8) = (dΞ̂_N/dt) Ḟ_dN + Ξ̂_N F̈_dN + K_F (Ḟ_dN − dF̂_N/dt),
            needed by q̈_r (no finite differences anywhere).
        """
        ctx = self.ctx
        dxi_hat = ctx.gains.Gamma_Xi * e_F * dF_d
        df_n = df_hat[list(ctx.force_axes)]
        pdd_dN = dxi_hat * dF_d + self.xi_hat * ddF_d + ctx.gains.K_F * (dF_d - df_n)
        return dxi_hat, pdd_dN

    def step(self, t, q, qd):
        """τ at t from the measured q, q̇; then every estimate advances by dt."""
        ctx, law = self.ctx, self.ctx.law
        N = list(ctx.force_axes)
        p, J = ctx.model.kinematics(q)
        # ---- your part: the outer force loop (8)
        _F_d, dF_d, ddF_d, e_F, pd_dN = self.force_loop(t)
        p_d, pd_d, pdd_d = ctx.signals.position_at(t)
        p_d[N], pd_d[N] = self.p_dN, pd_dN
        # the Slotine–Li reference and the AFE (10)
        ref = law.task_reference(p, J, qd, p_d, pd_d)
        df_hat = law.afe_rate(ref.S_p, self.f_hat)
        # ---- your part: the compliance update (11) and p̈_dN
        dxi_hat, pdd_d[N] = self.compliance_update(e_F, dF_d, ddF_d, df_hat)
        # q̈_r, the torque (7) and the parameter update (9)
        qdd_r = law.reference_acceleration(J, ctx.model.jacobian_dot(q, qd), ref.qd_r,
                                           ref.ed_p, pdd_d)
        tau, dphi_hat = law.adaptive_torque(q, qd, ref.qd_r, qdd_r, ref.S, ref.S_p, J,
                                            self.phi_hat, self.f_hat)
        # a digital controller: each estimate advances by dt × its rate at the sample
        dt = ctx.dt
        self.f_hat = law.clamp_force_estimate(self.f_hat + dt * df_hat)
        self.xi_hat = self.xi_hat + dt * dxi_hat
        self.p_dN = self.p_dN + dt * pd_dN
        self.phi_hat = self.phi_hat + dt * dphi_hat
        return tau
