"""Exercise afe-update: the adaptive force estimator (AFE), eq. (10).

Everything of the paper's controller is given (``ctx.law``: eqs. (7)–(11) piece by
piece) but the update of the force estimate: write :meth:`MyAFE.force_estimate_rate`.

    afe-lab run paper-sim1 --controller afe-update.py     # run it: out/report.html
    afe-lab grade afe-update afe-update.py                # grade it (held-out cases too)

The text: ``afe-lab exercise new afe-update`` wrote it beside this file (afe-update.md).
"""

from collections import deque

import numpy as np

from afe_lab.exercises import Controller


class MyAFE(Controller):
    """The paper's controller, eqs. (7)–(11), with your AFE update (10)."""

    def setup(self):
        # (t, S_p, dF̂/dt) of the last 100 000 samples, for the Lyapunov check
        self.record = deque(maxlen=100_000)

    def force_estimate_rate(self, S_p):
        """dF̂/dt [N/s] per task axis, from S_p = Λ e_p + ė_p [m/s] (m,) and the current
        estimate self.f_hat [N] (m,).

        TODO, eq. (10): the rate of the AFE, with the sign that cancels S_pᵀF̃ in V̇ of
        the Lyapunov function (16) (exercise text: "The sign"):
          * the gain is self.ctx.gains.Gamma_F (m,), one Γ_F per task axis;
          * only on the axes where F̂ is estimated: self.ctx.estimate_mask (m,) is 1
            there, 0 elsewhere (Remark 1);
          * the projection of Section 5: on a force axis a (in self.ctx.force_axes),
            when s·F̂_a ≤ 0 with s = self.ctx.force_estimate_sign (+1: F̂_N ≥ 0), a rate
            with s·rate < 0 would push F̂_a across zero: make it 0 there.
        """
        return np.zeros(self.ctx.m)  # TODO: F̂ never moves

    def step(self, t, q, qd):
        """τ at t from the measured q, q̇; then every estimate advances by dt."""
        ctx, law = self.ctx, self.ctx.law
        N = list(ctx.force_axes)
        p, J = ctx.model.kinematics(q)
        # the outer force loop (8) sets p_d and its rate on the force axes
        loop = law.force_loop(t, self.f_hat, self.xi_hat)
        p_d, pd_d, pdd_d = ctx.signals.position_at(t)
        p_d[N], pd_d[N] = self.p_dN, loop.pd_dN
        # the Slotine–Li reference: e_p, ė_p, q̇_r, S, S_p
        ref = law.task_reference(p, J, qd, p_d, pd_d)
        # ---- your part: the AFE, eq. (10)
        df_hat = self.force_estimate_rate(ref.S_p)
        self.record.append((t, ref.S_p, df_hat))
        # ---- the rest of the law: (11), p̈_dN, q̈_r, the torque (7) and (9)
        dxi_hat = law.compliance_rate(loop.e_F, loop.dF_d)
        pdd_d[N] = law.force_reference_acceleration(self.xi_hat, dxi_hat, loop.dF_d,
                                                    loop.ddF_d, df_hat)
        qdd_r = law.reference_acceleration(J, ctx.model.jacobian_dot(q, qd), ref.qd_r,
                                           ref.ed_p, pdd_d)
        tau, dphi_hat = law.adaptive_torque(q, qd, ref.qd_r, qdd_r, ref.S, ref.S_p, J,
                                            self.phi_hat, self.f_hat)
        # a digital controller: each estimate advances by dt × its rate at the sample
        dt = ctx.dt
        self.f_hat = law.clamp_force_estimate(self.f_hat + dt * df_hat)
        self.xi_hat = self.xi_hat + dt * dxi_hat
        self.p_dN = self.p_dN + dt * loop.pd_dN
        self.phi_hat = self.phi_hat + dt * dphi_hat
        return tau
