"""A generalised momentum observer (De Luca & Mattone) in plain numpy, discretised at
the control rate: the reference solution of exercise momentum-observer."""

from __future__ import annotations

import numpy as np

from afe_lab.exercises import Observer


class MomentumObserver(Observer):
    def setup(self):
        ctx = self.ctx
        self.integral = ctx.model.mass_matrix(ctx.initial.q) @ ctx.initial.qd   # I(0) = M q̇(0)

    def step(self, t, q, qd, tau):
        model = self.ctx.model
        k_o = self.ctx.gains.K_O
        r = k_o * (model.mass_matrix(q) @ qd - self.integral)         # r = K_O (M q̇ − I)
        coriolis = model.coriolis_matrix(q, qd)
        self.integral = self.integral + self.ctx.dt * (
            tau + coriolis.T @ qd - model.gravity_torque(q) + r)       # İ = τ + Cᵀq̇ − g + r
        J = model.jacobian(q)
        self.f_hat = -np.linalg.solve(J.T, r)                          # F̂ = −J⁻ᵀ τ̂_ext, r ≈ τ_ext
