"""The true world: the robot with its true parameters, the environment, joint
flexibility and the velocity sensor.  The controller never reads any of this; only
the simulation (to integrate it) and the log (to plot the truth) do.

Rigid plant, eq. (1):  M(q) q̈ + C(q, q̇) q̇ + g(q) + Jᵀ F = τ.

Flexible joints, eq. (36) with signs made consistent (the printed motor equation
I_m q̈_m + B_m(q̇ − q̇_m) + K_m(q − q_m) = τ has the joint spring pushing the motor
away from the link, which is unstable for any positive K_m; the link equation's
K(q − q_m) term fixes the physical sign):

    M q̈ + C q̇ + g + Jᵀ F + K_m (q − q_m) + B_m (q̇ − q̇_m) = 0
    I_m q̈_m + K_m (q_m − q) + B_m (q̇_m − q̇) = τ

The damping acts on the joint deflection rate on both sides, so the joint spring and
damper exchange power between motor and link and dissipate, never create, energy.

Velocity noise: white, standard deviation σ, sampled at ``rate`` and held for 1/rate
(a sample-and-hold sensor); the n-th sample is a pure function of (seed, n), so a run
is deterministic whatever the step or the order of evaluation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .environment import Environment
from .robot import RobotModel
from .smallmat import matvec, tmatvec


@dataclass
class Flexibility:
    stiffness: list[float]      # K_m [N·m/rad]
    damping: list[float]        # B_m [N·m·s/rad]
    motor_inertia: list[float]  # I_m [kg·m²]
    measured: str = "motor"     # "motor" or "link"


class VelocityNoise:
    """Sample-and-hold white noise on the measured joint velocities [rad/s]."""

    CHUNK = 4096

    def __init__(self, sigma: float, rate: float, seed: int, n: int) -> None:
        self.sigma, self.rate, self.seed, self.n = sigma, rate, seed, n
        self._chunk_index = -1
        self._chunk = np.zeros((self.CHUNK, n))

    def sample(self, t: float) -> np.ndarray:
        k = int(math.floor(t * self.rate + 1e-9))
        c, i = divmod(max(k, 0), self.CHUNK)
        if c != self._chunk_index:
            rng = np.random.default_rng([self.seed, c])
            self._chunk = self.sigma * rng.standard_normal((self.CHUNK, self.n))
            self._chunk_index = c
        return self._chunk[i]


class Plant:
    """State x = [q, q̇] (rigid) or [q, q̇, q_m, q̇_m] (flexible)."""

    def __init__(
        self,
        model: RobotModel,
        environment: Environment,
        flexibility: Flexibility | None = None,
        noise: VelocityNoise | None = None,
    ) -> None:
        self.model = model
        self.environment = environment
        self.flexibility = flexibility
        self.noise = noise
        self.n = model.n
        self.n_state = 4 * self.n if flexibility else 2 * self.n

    def initial_state(self, q0: np.ndarray, qd0: np.ndarray) -> np.ndarray:
        x = [*q0, *qd0]
        if self.flexibility:
            # start at static equilibrium of the joint springs under the initial contact load
            f, _ = self.contact_force(0.0, q0, qd0)
            jac = self.model.jacobian(q0)
            hold = self.model.gravity_torque(q0) + jac.T @ np.array(f)
            qm0 = np.asarray(q0) + hold / np.array(self.flexibility.stiffness)
            x += [*qm0, *qd0]
        return np.array(x, dtype=float)

    def contact_force(self, t: float, q: np.ndarray, qd: np.ndarray) -> tuple[list[float], bool]:
        p, jac = self.model.kinematics(np.asarray(q, float))
        pdot = matvec(jac.tolist(), list(qd))
        return self.environment.force(t, p.tolist(), pdot)

    def measure(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) as the encoders and the velocity sensor report them."""
        n = self.n
        if self.flexibility and self.flexibility.measured == "motor":
            q, qd = x[2 * n : 3 * n], x[3 * n : 4 * n]
        else:
            q, qd = x[:n], x[n : 2 * n]
        if self.noise is not None:
            qd = qd + self.noise.sample(t)
        return q, qd

    def derivative(
        self, t: float, x: np.ndarray, tau: list[float]
    ) -> tuple[list[float], list[float], bool]:
        """(dx/dt, F, in contact) at state x under joint torques τ [N·m]."""
        model = self.model
        n = self.n
        q = x[:n]
        qd = x[n : 2 * n]
        p, jac_arr = model.kinematics(q)
        jac = jac_arr.tolist()
        qd_list = qd.tolist()
        force, contact = self.environment.force(t, p.tolist(), matvec(jac, qd_list))
        jt_f = tmatvec(jac, force)
        if self.flexibility is None:
            drive = [tau[i] - jt_f[i] for i in range(n)]
            if model.identity_coupling:
                qdd = pin.aba(model.model, model.data, q, qd, np.array(drive)).tolist()
            else:
                qdd = model.forward_dynamics(q, qd, np.array(drive)).tolist()
            return qd_list + qdd, force, contact
        flex = self.flexibility
        qm = x[2 * n : 3 * n].tolist()
        qdm = x[3 * n : 4 * n].tolist()
        q_list = q.tolist()
        spring = [
            flex.stiffness[i] * (qm[i] - q_list[i]) + flex.damping[i] * (qdm[i] - qd_list[i])
            for i in range(n)
        ]
        drive = [spring[i] - jt_f[i] for i in range(n)]
        qdd = model.forward_dynamics(q, qd, np.array(drive)).tolist()
        qddm = [(tau[i] - spring[i]) / flex.motor_inertia[i] for i in range(n)]
        return qd_list + qdd + qdm + qddm, force, contact
