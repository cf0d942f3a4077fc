"""An independent, slow implementation of the closed loop, for cross-checking the
compiled one: pinocchio for every dynamic quantity (crba, computeCoriolisMatrix,
computeGeneralizedGravity, frame Jacobians), numpy for the rest, the equations of
the paper written out again from the text (with the corrected sign of (10)).

Scope: task-space reference, a wall with optional friction, continuous control, no
noise, no flexibility, no observers — what the paper's Simulations 1–3 use — and the
joint friction B(q̇) = B_v q̇ + B_c sgn(q̇) of (1) in the plant and in the controller's
model (known, or adapted with the regressor columns q̇_i, sgn q̇_i).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from afe_lab.model.robot import RobotModel


class ReferenceLoop:
    def __init__(self, sim, force_sign: float = 1.0) -> None:  # sim: afe_lab.Simulation
        d = sim.scenario.data
        self.true = RobotModel(sim.definition, phi=d["plant"]["phi"] or None)
        self.nom = RobotModel(sim.definition)
        g = sim.gains
        self.lam = np.diag(g["Lambda"])
        self.kv = np.diag(g["K_V"])
        self.kp = np.diag(g["K_p"])
        self.gphi = np.diag(g["Gamma_phi"])
        self.gf = np.diag(g["Gamma_F"])
        self.kf = float(g["K_F"][0])
        self.gxi = float(g["Gamma_Xi"][0])
        env = d["environment"]
        self.x_e = env["position"]
        self.k_e = env["stiffness"]
        self.friction = env["friction"]["enabled"]
        self.c0, self.c1 = env["friction"]["c0"], env["friction"]["c1"]
        self.force_sign = force_sign
        self.mask = np.array([1.0 if a in sim.estimate_axes else 0.0 for a in range(2)])
        # joint friction B(q̇) of (1): the plant's and the controller's model
        pf, cf = d["plant"]["friction"], d["controller"]["friction"]
        self.bv, self.bc = _per_joint(pf["viscous"]), _per_joint(pf["coulomb"])
        self.friction_model = cf["model"]
        self.bv_hat, self.bc_hat = _per_joint(cf["viscous"]), _per_joint(cf["coulomb"])
        self.gamma_b = np.diag(g["Gamma_phi"][1:])  # viscous_1, viscous_2, coulomb_1, _2
        fsig = d["signals"]["force"]["x"]
        psig = d["signals"]["position"]["y"]
        self.fd = lambda t: _sine(fsig, t)
        self.pdy = lambda t: _sine(psig, t)
        q0 = sim.q0.copy()
        p0 = self.nom.tool_position(q0)
        phi0 = [d["initial"]["phi_hat"].get(k, self.nom.phi_urdf[i])
                for i, k in enumerate(self.nom.adapted_names)]
        # state: q(2) qd(2) phi_hat(1) F_hat(2) Xi_hat(1) p_dx(1), then with adapted
        # friction B̂ = [B̂_v1, B̂_v2, B̂_c1, B̂_c2] (4)
        b0 = [*self.bv_hat, *self.bc_hat] if self.friction_model == "adapted" else []
        self.x = np.array([*q0, 0.0, 0.0, *phi0, 0.0, 0.0, 0.0, p0[0], *b0])

    def _task(self, model: RobotModel, q: np.ndarray, qd: np.ndarray):
        fid = model.tool_frame_id
        qf = np.asarray(q, float)
        j6 = pin.computeFrameJacobian(model.model, model.data, qf, fid, pin.LOCAL_WORLD_ALIGNED)
        p = model.data.oMf[fid].translation[:2].copy()
        pin.computeJointJacobiansTimeVariation(model.model, model.data, qf, np.asarray(qd, float))
        jd6 = pin.getFrameJacobianTimeVariation(model.model, model.data, fid,
                                                pin.LOCAL_WORLD_ALIGNED)
        return p, j6[:2].copy(), jd6[:2].copy()

    def rhs(self, t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q, qd = x[0:2], x[2:4]
        phi_hat, f_hat, xi_hat, p_dx = x[4], x[5:7], x[7], x[8]
        # --- controller, nominal model, measured q, qd ---
        p, jac, jdot = self._task(self.nom, q, qd)
        fd, dfd, ddfd = self.fd(t)
        py, dpy, ddpy = self.pdy(t)
        e_f = fd - f_hat[0]
        dp_dx = xi_hat * dfd + self.kf * e_f                     # (8)
        p_d = np.array([p_dx, py])
        dp_d = np.array([dp_dx, dpy])
        e_p = p_d - p
        de_p = dp_d - jac @ qd
        qd_r = np.linalg.solve(jac, self.lam @ e_p + dp_d)
        s = qd_r - qd
        s_p = self.lam @ e_p + de_p
        df_hat = (self.gf @ s_p) * self.mask                    # (10), sign from the proof
        if self.force_sign * f_hat[0] <= 0 and self.force_sign * df_hat[0] < 0:
            df_hat[0] = 0.0
        dxi = self.gxi * e_f * dfd                              # (11)
        ddp_dx = dxi * dfd + xi_hat * ddfd + self.kf * (dfd - df_hat[0])
        ddp_d = np.array([ddp_dx, ddpy])
        qdd_r = np.linalg.solve(jac, self.lam @ de_p + ddp_d - jdot @ qd_r)
        # Y phi_hat: the nominal model with m2 = phi_hat, M qdd_r + C(q, qd) qd_r + g
        mass = self._mass(phi_hat, q)
        cor = self._coriolis(phi_hat, q, qd)
        tau_model = mass @ qdd_r + cor @ qd_r
        # regressor column of m2 by linearity: model(m2 = 2) − model(m2 = 1)
        y = (self._mass(2.0, q) - self._mass(1.0, q)) @ qdd_r + (
            self._coriolis(1.0, q, qd) - self._coriolis(0.0, q, qd)) @ qd_r
        dphi = float(self.gphi[0, 0] * (y @ s))                 # (9)
        tau = tau_model + self.kv @ s + jac.T @ (f_hat + self.kp @ s_p)   # (7)
        dbhat = np.zeros(0)
        if self.friction_model == "known":
            tau = tau + self.bv_hat * qd + self.bc_hat * np.sign(qd)
        elif self.friction_model == "adapted":
            y_b = np.zeros((2, 4))  # B(q̇) = Y_B [B_v1, B_v2, B_c1, B_c2]
            y_b[0, 0], y_b[1, 1] = qd[0], qd[1]
            y_b[0, 2], y_b[1, 3] = np.sign(qd[0]), np.sign(qd[1])
            tau = tau + y_b @ x[9:13]
            dbhat = self.gamma_b @ (y_b.T @ s)                  # (9) for B's columns
        # --- plant, true model ---
        pt, jt, _ = self._task(self.true, q, qd)
        force = np.zeros(2)
        pen = pt[0] - self.x_e
        if pen > 0:
            force[0] = self.k_e * pen
            if self.friction:
                v = (jt @ qd)[1]
                force[1] = np.sign(v) * (self.c0 + self.c1 * abs(v))
        mt = pin.crba(self.true.model, self.true.data, np.asarray(q, float))
        mt = np.triu(mt) + np.triu(mt, 1).T
        h = pin.nonLinearEffects(self.true.model, self.true.data, np.asarray(q, float),
                                 np.asarray(qd, float))
        b = self.bv * qd + self.bc * np.sign(qd)                # B(q̇), sgn(0) = 0
        qdd = np.linalg.solve(mt, tau - jt.T @ force - h - b)
        dx = np.concatenate([qd, qdd, [dphi], df_hat, [dxi], [dp_dx], dbhat])
        return dx, force

    def _mass(self, m2: float, q: np.ndarray) -> np.ndarray:
        model = self._model(m2)
        mm = pin.crba(model.model, model.data, np.asarray(q, float))
        return np.triu(mm) + np.triu(mm, 1).T

    def _coriolis(self, m2: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        model = self._model(m2)
        return pin.computeCoriolisMatrix(model.model, model.data, np.asarray(q, float),
                                         np.asarray(qd, float)).copy()

    def _model(self, m2: float) -> RobotModel:
        cache = self.__dict__.setdefault("_models", {})
        if m2 not in (1.0, 2.0):
            model = cache.get("work") or RobotModel(self.nom.definition)
            cache["work"] = model
            model.set_phi({"m2": m2})
            return model
        if m2 not in cache:
            cache[m2] = RobotModel(self.nom.definition, phi={"m2": m2})
        return cache[m2]

    def run(self, duration: float, dt: float) -> dict[str, np.ndarray]:
        rows = []
        t = 0.0
        x = self.x.copy()
        for k in range(int(round(duration / dt))):
            t = k * dt
            k1, force = self.rhs(t, x)
            rows.append([t, x[5], force[0], x[4], x[7], x[8], *x[9:]])
            k2, _ = self.rhs(t + dt / 2, x + dt / 2 * k1)
            k3, _ = self.rhs(t + dt / 2, x + dt / 2 * k2)
            k4, _ = self.rhs(t + dt, x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if self.force_sign * x[5] < 0:
                x[5] = 0.0
        a = np.array(rows)
        out = {"t": a[:, 0], "f_x_hat": a[:, 1], "f_x": a[:, 2], "phi_m2_hat": a[:, 3],
               "xi_x_hat": a[:, 4], "x_des": a[:, 5]}
        names = ("viscous_1", "viscous_2", "coulomb_1", "coulomb_2")
        for k, name in enumerate(names[: a.shape[1] - 6]):
            out[f"phi_{name}_hat"] = a[:, 6 + k]
        return out


def _per_joint(value) -> np.ndarray:
    return np.array(value, dtype=float) if isinstance(value, list) else np.full(2, float(value))


def _sine(spec: dict, t: float) -> tuple[float, float, float]:
    w = spec["omega"]
    arg = w * t + spec.get("phase", 0.0)
    a = spec["amplitude"]
    return (spec["offset"] + a * np.sin(arg), a * w * np.cos(arg), -a * w * w * np.sin(arg))
