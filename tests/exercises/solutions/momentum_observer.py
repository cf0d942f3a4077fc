"""The reference solution of exercise momentum-observer (kept in the tests, not
shipped): the starter with the observer written in.

Exercise momentum-observer: a generalised momentum observer beside the AFE, through
the singularity of Fig. 11.

The robot runs the paper's controller (built in); your class observes it: it sees the
measured q, q̇ and the torque τ the controller applies, and estimates the force on the
tool.  Write :meth:`MyMomentumObserver.step`.

    afe-lab run paper-singular --observer momentum-observer.py    # out/report.html
    afe-lab grade momentum-observer momentum-observer.py          # grade it
"""

import numpy as np

from afe_lab.exercises import Observer


class MyMomentumObserver(Observer):
    """De Luca's generalised momentum observer, F̂ = −J⁻ᵀ r."""

    def setup(self):
        ctx = self.ctx
        # the observer's state I (n,), the integral of the momentum's known rate;
        # I(0) = M(q(0)) q̇(0), so that the residual r starts at 0
        self.integral = ctx.model.mass_matrix(ctx.initial.q) @ ctx.initial.qd

    def step(self, t, q, qd, tau):
        """The sample at t [s]: measured q [rad], q̇ [rad/s] (n,) and the torque τ [N·m]
        (n,) the controller applies over [t, t + dt).  Update self.integral and set
        self.f_hat (m,) [N], the estimate of F (the force of eq. (1)).

        TODO, with model = self.ctx.model (nominal = the plant here), K_O =
        self.ctx.gains.K_O [1/s], dt = self.ctx.dt:
          * the residual r = K_O (M(q) q̇ − I)                 [N·m], r → τ_ext;
          * the integral, one Euler step: I ← I + dt (τ + C(q, q̇)ᵀ q̇ − g(q) + r);
          * the force: τ_ext = −Jᵀ F, so F̂ = −J⁻ᵀ r (solve Jᵀ F̂ = −r).
        model.mass_matrix(q), model.coriolis_matrix(q, qd), model.gravity_torque(q),
        model.jacobian(q).
        """
        model = self.ctx.model
        r = self.ctx.gains.K_O * (model.mass_matrix(q) @ qd - self.integral)
        known = tau + model.coriolis_matrix(q, qd).T @ qd - model.gravity_torque(q)
        self.integral = self.integral + self.ctx.dt * (known + r)
        self.f_hat = -np.linalg.solve(model.jacobian(q).T, r)
