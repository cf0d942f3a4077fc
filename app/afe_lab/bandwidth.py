"""Bandwidths from step responses (Section 5, Fig. 10) and their linear predictions.

The paper measures the bandwidth of the force estimator and of the force loop from
step responses: "the frequency responses of the equivalent LTI systems which have
same step responses".  That is what :func:`step_frequency_response` computes: the LTI
system whose step response is the measured one has the impulse response ẏ, so

    H(jω) = ∫ ẏ(t) e^{−jω(t−t0)} dt  /  ∫ u̇(t) e^{−jω(t−t0)} dt

over the piecewise-linear interpolants of the logged input u and output y (exact
integrals, no FFT, no window; the response is taken as settled at the end of the
trace).  The bandwidth is the lowest ω where |H(jω)| falls below |H(0)|/√2 (−3 dB).

The prediction linearises the closed loop (robot (1), law (7), updates (8), (10)) at
the pose the step starts from, at rest.  For the estimator alone, with an exact model
and F̂ estimated on every task axis, (13) with S_p = J S and dF̂/dt = Γ_F S_p gives

    M J⁻¹ Γ_F⁻¹ F̂̈ + (K_V J⁻¹ + Jᵀ K_p) Γ_F⁻¹ F̂̇ + Jᵀ F̂ = Jᵀ F,

that is F̂(s) = (I s² + β s + α)⁻¹ α F(s) with

    α = Γ_F J M⁻¹ Jᵀ,   β = Γ_F J M⁻¹ (Jᵀ K_p + K_V J⁻¹) Γ_F⁻¹          (32), (33)

(the printed (33) has α without Γ_F — dimensionally 1/kg, not 1/s² — and C and J̇
terms that vanish at rest).  :func:`afe_alpha_beta` returns these two matrices;
:func:`linear_model` builds the full linearisation (position loop, force loop with the
wall, a model error M̂ ≠ M, the velocity filter, the estimated-axes selection, either
sign of (10)) as a state-space model, of which the (α, β) form is the exact reduction
when M̂ = M.  Joint flexibility, noise, friction and the projection F̂_N ≥ 0 are not
in the prediction: they are what the measurement adds.

Registered in :data:`afe_lab.analysis.EXTRA_METRICS` (scenario key ``metrics.extra``):

* ``afe_bandwidth``: a force step applied to the tool (environment.type = "force"),
  output F̂ on that axis → ``afe_bandwidth_rad_s`` (measured),
  ``afe_bandwidth_predicted_rad_s``, natural frequencies and damping of (32),
  rise time, overshoot;
* ``force_loop_bandwidth``: a step of F_d against a wall, output the true force F →
  ``force_loop_bandwidth_rad_s``, ``force_loop_bandwidth_predicted_rad_s``, the
  first-order estimate K_e K_F, the same measured on F̂
  (``force_loop_estimate_bandwidth_rad_s``), rise time, overshoot;
* ``flexibility_sign``: eigenvalues of the linearised flexible joint, eq. (36) as
  printed against the physical signs the plant uses (the errata lesson).

:func:`bode_figure` draws the measured and predicted frequency responses (plotly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .analysis import EXTRA_METRICS
from .trace import Trace

SQRT_HALF = 1.0 / math.sqrt(2.0)


# ----------------------------------------------------------------- measurement


def _derivative_transform(t: np.ndarray, x: np.ndarray, t0: float,
                          omega: np.ndarray) -> np.ndarray:
    """∫ ẋ e^{−jω(t−t0)} dt for the piecewise-linear interpolant of x (exact)."""
    dt = np.diff(t)
    dx = np.diff(x)
    keep = dt > 0
    dt, dx = dt[keep], dx[keep]
    ta = t[:-1][keep] - t0
    out = np.empty(omega.shape, dtype=complex)
    for i, w in enumerate(omega):
        if w == 0.0:
            out[i] = dx.sum()
            continue
        wd = w * dt
        # ∫_{ta}^{ta+dt} (dx/dt) e^{−jωτ} dτ = dx e^{−jω ta} (1 − e^{−jω dt}) / (jω dt)
        factor = np.where(wd > 1e-6, (1.0 - np.exp(-1j * wd)) / (1j * np.maximum(wd, 1e-300)),
                          1.0 - 0.5j * wd)
        out[i] = np.sum(dx * np.exp(-1j * w * ta) * factor)
    return out


def step_frequency_response(t: np.ndarray, u: np.ndarray, y: np.ndarray, t0: float,
                            omega: np.ndarray) -> np.ndarray:
    """H(jω) of the LTI system with the same step response: FT(ẏ) / FT(u̇).

    ``t0`` is the time of the step (a phase reference only); t, u, y start just before
    it.  Dividing by the input's transform makes a ramped step or one logged between
    samples exact as well.
    """
    omega = np.asarray(omega, dtype=float)
    return _derivative_transform(t, y, t0, omega) / _derivative_transform(t, u, t0, omega)


def bandwidth(omega: np.ndarray, response: np.ndarray, dc_gain: float | None = None) -> float:
    """Lowest ω where |H| drops below |H(0)|/√2 (linear interpolation in log ω); NaN if
    it never does on the grid."""
    mag = np.abs(response)
    ref = abs(dc_gain) if dc_gain is not None else mag[0]
    if not np.isfinite(ref) or ref == 0.0:
        return math.nan
    level = ref * SQRT_HALF
    below = np.nonzero(mag < level)[0]
    if below.size == 0:
        return math.nan
    k = int(below[0])
    if k == 0:
        return float(omega[0])
    lw0, lw1 = math.log(omega[k - 1]), math.log(omega[k])
    m0, m1 = mag[k - 1], mag[k]
    frac = (m0 - level) / (m0 - m1) if m0 != m1 else 0.0
    return float(math.exp(lw0 + frac * (lw1 - lw0)))


def _refine_bandwidth(f: Any, w_lo: float, w_hi: float, level: float,
                      iterations: int = 40) -> float:
    """Bisection on |f(ω)| = level between a point above and a point below it."""
    for _ in range(iterations):
        mid = math.sqrt(w_lo * w_hi)
        if abs(f(mid)) >= level:
            w_lo = mid
        else:
            w_hi = mid
        if w_hi / w_lo < 1 + 1e-9:
            break
    return math.sqrt(w_lo * w_hi)


def measured_bandwidth(t: np.ndarray, u: np.ndarray, y: np.ndarray, t0: float,
                       w_max: float | None = None) -> tuple[float, float]:
    """(−3 dB bandwidth [rad/s], DC gain) of the equivalent LTI system of a step.

    t, u, y start at the last sample before the step.  The final value is the mean of
    the last 10 % of the window, so that measurement noise does not set the DC gain.
    """
    y = np.array(y, dtype=float)
    tail = max(len(y) // 10, 1)
    y[-1] = float(np.mean(y[-tail:]))
    dt = float(np.median(np.diff(t)))
    w_max = w_max or 0.5 * math.pi / dt  # half the Nyquist frequency of the log

    def h(w: float) -> complex:
        return complex(step_frequency_response(t, u, y, t0, np.array([w]))[0])

    dc = h(0.0).real
    grid = np.logspace(-2, math.log10(w_max), 500)
    resp = step_frequency_response(t, u, y, t0, grid)
    bw = bandwidth(grid, resp, dc)
    if not math.isfinite(bw):
        return bw, dc
    k = int(np.searchsorted(grid, bw))
    lo, hi = grid[max(k - 1, 0)], grid[min(k, len(grid) - 1)]
    level = abs(dc) * SQRT_HALF
    if abs(h(lo)) >= level > abs(h(hi)):
        bw = _refine_bandwidth(h, lo, hi, level)
    return float(bw), dc


def second_order_step(tau: np.ndarray, wn: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """Unit step responses of ω²/(s² + 2ζωs + ω²), one row per (ω, ζ) pair, 0 for τ < 0."""
    wn = np.asarray(wn, dtype=float)[:, None]
    zeta = np.asarray(zeta, dtype=float)[:, None]
    tau = np.asarray(tau, dtype=float)[None, :]
    root = np.sqrt(zeta.astype(complex) ** 2 - 1.0)
    root = np.where(np.abs(root) < 1e-6, 1e-6, root)  # ζ = 1: the limit, numerically
    s1 = wn * (-zeta + root)
    s2 = wn * (-zeta - root)
    tp = np.maximum(tau, 0.0)
    y = 1.0 - (s2 * np.exp(s1 * tp) - s1 * np.exp(s2 * tp)) / (s2 - s1)
    return np.where(tau >= 0.0, y.real, 0.0)


def second_order_bandwidth(wn: float, zeta: float) -> float:
    """−3 dB bandwidth of ω²/(s² + 2ζωs + ω²)."""
    z2 = zeta * zeta
    return float(wn * math.sqrt(1.0 - 2.0 * z2 + math.sqrt(4.0 * z2 * z2 - 4.0 * z2 + 2.0)))


def fit_second_order(t: np.ndarray, u: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Least-squares fit of y ≈ y0 + K·step₂(t − t_s; ω, ζ) to a step response.

    t_s is the time the input crosses half its change; the fit searches a grid of
    (ω, ζ) (K and y0 by linear least squares at each) and refines it twice.  Robust to
    measurement noise, unlike the non-parametric response.
    """
    nan = math.nan
    bad = {"wn": nan, "zeta": nan, "gain": nan, "bandwidth": nan, "rms_residual": nan}
    du = float(u[-1] - u[0])
    if du == 0.0 or len(t) < 10:
        return bad
    half = u[0] + 0.5 * du
    k = int(np.nonzero((u - half) * np.sign(du) >= 0.0)[0][0])
    if k == 0:
        t_s = float(t[0])
    else:
        t_s = float(np.interp(0.0, [u[k - 1] - half, u[k] - half], [t[k - 1], t[k]])) \
            if du > 0 else float(np.interp(0.0, [half - u[k - 1], half - u[k]], [t[k - 1], t[k]]))
    tau = t - t_s
    z = (y - y[0]) / du
    post = tau > 0
    z_end = float(np.mean(z[post][-max(post.sum() // 10, 1):]))
    if z_end == 0.0:
        return bad
    # first guess of ω from the 10–90 % rise time of the normalised response
    zn = z / z_end
    i10 = np.nonzero((zn >= 0.1) & post)[0]
    i90 = np.nonzero((zn >= 0.9) & post)[0]
    rise = float(t[i90[0]] - t[i10[0]]) if i10.size and i90.size else float(tau[-1]) / 5
    w_guess = 1.8 / max(rise, float(np.median(np.diff(t))))
    w_lo, w_hi = w_guess / 8.0, w_guess * 8.0
    z_lo, z_hi = 0.02, 3.0
    best = (math.inf, w_guess, 0.7, 1.0, 0.0)
    for _ in range(3):
        ws = np.geomspace(w_lo, w_hi, 60)
        zs = np.geomspace(z_lo, z_hi, 50)
        wg, zg = (a.ravel() for a in np.meshgrid(ws, zs))
        basis = second_order_step(tau, wg, zg)  # candidates × samples
        # y = c0 + c1 basis: closed-form least squares per candidate
        n = z.size
        sb = basis.sum(axis=1)
        sbb = (basis * basis).sum(axis=1)
        sy = z.sum()
        sby = basis @ z
        det = n * sbb - sb * sb
        det = np.where(np.abs(det) < 1e-300, 1e-300, det)
        c1 = (n * sby - sb * sy) / det
        c0 = (sy - c1 * sb) / n
        sse = ((z[None, :] - c0[:, None] - c1[:, None] * basis) ** 2).sum(axis=1)
        i = int(np.argmin(sse))
        if sse[i] < best[0]:
            best = (float(sse[i]), float(wg[i]), float(zg[i]), float(c1[i]), float(c0[i]))
        _, wb, zb = best[0], best[1], best[2]
        w_lo, w_hi = wb / (w_hi / w_lo) ** 0.1, wb * (w_hi / w_lo) ** 0.1
        z_lo, z_hi = max(zb / (z_hi / z_lo) ** 0.1, 1e-3), zb * (z_hi / z_lo) ** 0.1
    sse, wn, zeta, gain, _ = best
    return {"wn": wn, "zeta": zeta, "gain": gain, "bandwidth": second_order_bandwidth(wn, zeta),
            "rms_residual": math.sqrt(sse / z.size) * abs(du)}


def step_info(t: np.ndarray, y: np.ndarray, t0: float) -> dict[str, float]:
    """10–90 % rise time [s] and overshoot [fraction of the step] of a step response."""
    y0 = float(y[0])
    y_end = float(y[-1])
    span = y_end - y0
    if span == 0.0:
        return {"rise_time_s": math.nan, "overshoot": math.nan}
    z = (y - y0) / span
    i10 = np.nonzero(z >= 0.1)[0]
    i90 = np.nonzero(z >= 0.9)[0]
    rise = float(t[i90[0]] - t[i10[0]]) if i10.size and i90.size else math.nan
    return {"rise_time_s": rise, "overshoot": float(max(z.max() - 1.0, 0.0))}


def find_step(t: np.ndarray, u: np.ndarray) -> float | None:
    """The time the input u first departs from its initial value (None: no step)."""
    span = float(np.max(np.abs(u - u[0])))
    if span == 0.0:
        return None
    moved = np.nonzero(np.abs(u - u[0]) > 1e-6 * span)[0]
    k = int(moved[0])
    return float(t[max(k - 1, 0)])


# -------------------------------------------------------------------- prediction


def _expand(value: Any, size: int) -> np.ndarray:
    if isinstance(value, list | tuple | np.ndarray):
        arr = np.asarray(value, dtype=float)
        if arr.size == size:
            return arr
        return np.full(size, float(arr[0]))
    return np.full(size, float(value))


def afe_alpha_beta(M: np.ndarray, J: np.ndarray, K_p: np.ndarray, K_V: np.ndarray,
                   Gamma_F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(α, β) of F̂(s) = (I s² + β s + α)⁻¹ α F(s), the corrected (32)–(33)."""
    gam = np.diag(Gamma_F)
    jinv = np.linalg.pinv(J)
    minv_jt = np.linalg.solve(M, J.T)
    alpha = gam @ J @ minv_jt
    beta = gam @ J @ np.linalg.solve(M, J.T @ np.diag(K_p) + np.diag(K_V) @ jinv) \
        @ np.linalg.inv(gam)
    return alpha, beta


@dataclass
class LinearModel:
    """ẋ = A x + (B0 + s B1 + s² B2) u,  y = C x: a linearised closed loop.

    ``inputs`` and ``outputs`` name the columns of B and rows of C (trace names:
    ``f_x`` an applied force, ``f_x_des`` a desired force; ``f_x_hat`` an estimate).
    """

    A: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C: np.ndarray
    inputs: list[str]
    outputs: list[str]

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def frequency_response(self, omega: np.ndarray, inp: str, out: str) -> np.ndarray:
        i = self.inputs.index(inp)
        o = self.outputs.index(out)
        n = self.A.shape[0]
        res = np.empty(len(omega), dtype=complex)
        for k, w in enumerate(np.asarray(omega, dtype=float)):
            s = 1j * w
            b = self.B0[:, i] + s * self.B1[:, i] + s * s * self.B2[:, i]
            res[k] = self.C[o] @ np.linalg.solve(s * np.eye(n) - self.A, b)
        return res

    def dc_gain(self, inp: str, out: str) -> float:
        return float(self.frequency_response(np.array([0.0]), inp, out)[0].real)

    def bandwidth(self, inp: str, out: str, w_max: float = 1e4) -> float:
        grid = np.logspace(-2, math.log10(w_max), 600)
        resp = self.frequency_response(grid, inp, out)
        dc = self.dc_gain(inp, out)
        bw = bandwidth(grid, resp, dc)
        if not math.isfinite(bw):
            return bw
        k = int(np.searchsorted(grid, bw))
        lo, hi = grid[max(k - 1, 0)], grid[min(k, len(grid) - 1)]
        level = abs(dc) * SQRT_HALF
        if abs(self.frequency_response(np.array([lo]), inp, out)[0]) >= level:
            bw = _refine_bandwidth(
                lambda w: self.frequency_response(np.array([w]), inp, out)[0], lo, hi, level)
        return float(bw)

    def step_response(self, t: np.ndarray, inp: str, out: str, amplitude: float = 1.0
                      ) -> np.ndarray:
        """Response to an ideal step at t = 0 (B1, B2 must be zero)."""
        i = self.inputs.index(inp)
        o = self.outputs.index(out)
        w, v = np.linalg.eig(self.A)
        b = amplitude * self.B0[:, i]
        c = self.C[o]
        # x(t) = V diag((e^{λt} − 1)/λ) V⁻¹ b
        coef = np.linalg.solve(v, b.astype(complex))
        cv = c @ v
        out_t = np.empty(len(t))
        for k, tk in enumerate(t):
            g = np.where(np.abs(w) > 1e-12, np.expm1(w * tk) / np.where(w == 0, 1, w), tk)
            out_t[k] = float(np.real(cv @ (g * coef)))
        return out_t


def _robot_definition(scenario: Any) -> Any:
    """The scenario's robot definition (a robot.toml path is relative to the scenario)."""
    from .robot import load_robot

    name = scenario.get("robot")
    source = getattr(scenario, "source", None)
    if str(name).endswith(".toml") and source and not Path(name).is_absolute():
        name = Path(source).parent / name
    return load_robot(name)


def linear_model(scenario: Any, q0: np.ndarray, *, kind: str, phi_hat: dict[str, float]
                 | None = None, xi_hat: float | None = None) -> LinearModel:
    """Linearise the closed loop of a scenario at rest at joint angles q0.

    kind = "afe": the environment applies a force (input ``f_<a>`` for every task axis);
    kind = "force": a wall on ``environment.axis`` with stiffness K_e, the force loop (8)
    on the force axes (input ``f_<a>_des``).  Outputs: ``f_<a>_hat`` and ``f_<a>`` for
    every task axis.  ``phi_hat`` (default: initial.phi_hat) sets the controller's model
    M̂; ``xi_hat`` (default initial.xi_hat) the constant Ξ̂ of the feed-forward in (8).

    Assumes a task-space reference, a square Jacobian, gravity either absent from the
    task plane or known to the controller, and no contact friction.
    """
    from .robot import RobotModel

    definition = _robot_definition(scenario)
    true_model = RobotModel(definition, phi=scenario.get("plant.phi") or None)
    hat = dict(scenario.get("initial.phi_hat"))
    if phi_hat:
        hat.update(phi_hat)
    ctrl_model = RobotModel(definition, phi=hat or None)
    q0 = np.asarray(q0, dtype=float)
    n, m = true_model.n, true_model.m
    axes = list(definition.task_axes)
    M = true_model.mass_matrix(q0)
    M_hat = ctrl_model.mass_matrix(q0)
    J = true_model.jacobian(q0)
    jinv = np.linalg.pinv(J)
    g = scenario.get("gains")
    c = scenario.get("controller")
    lam = _expand(g["Lambda"], m)
    kv = _expand(g["K_V"], n)
    kp = _expand(g["K_p"], m)
    gf = _expand(g["Gamma_F"], m)
    est = axes if c["estimate_axes"] == "all" else list(c["estimate_axes"])
    emask = np.array([1.0 if a in est else 0.0 for a in axes])
    sign = 1.0 if c["force_update"] == "derived" else -1.0
    omega_c = float(c["velocity_filter"])
    filtered = omega_c > 0.0
    if kind == "force":
        fax = axes if c["force_axes"] == "all" else list(c["force_axes"])
        force_idx = [axes.index(a) for a in fax]
    else:
        force_idx = []
    n_n = len(force_idx)
    kf = _expand(g["K_F"], n_n) if n_n else np.zeros(0)
    xi0 = float(scenario.get("initial.xi_hat") if xi_hat is None else xi_hat)
    xi = _expand(xi0, n_n) if n_n else np.zeros(0)
    env_axis = axes.index(scenario.get("environment.axis"))
    k_e = float(scenario.get("environment.stiffness"))
    # state: δq (n), q̇ (n), F̂ (m), p_dN (n_N), q̇_f (n if filtered)
    i_q, i_v, i_f, i_p = 0, n, 2 * n, 2 * n + m
    i_vf = i_p + n_n
    size = i_vf + (n if filtered else 0)

    def contact_force(dq: np.ndarray, u: np.ndarray) -> np.ndarray:
        if kind == "afe":
            return u.copy()
        f = np.zeros(m)
        f[env_axis] = k_e * (J @ dq)[env_axis]
        return f

    def rhs(x: np.ndarray, u: np.ndarray, du: np.ndarray, ddu: np.ndarray) -> np.ndarray:
        dq, v, fh = x[i_q:i_v], x[i_v:i_f], x[i_f:i_p]
        pdn = x[i_p:i_vf]
        vm = x[i_vf:size] if filtered else v
        fd = np.array([u[a] for a in force_idx]) if kind == "force" else np.zeros(0)
        dfd = np.array([du[a] for a in force_idx]) if kind == "force" else np.zeros(0)
        ddfd = np.array([ddu[a] for a in force_idx]) if kind == "force" else np.zeros(0)
        ef = fd - fh[force_idx] if n_n else np.zeros(0)
        dpdn = xi * dfd + kf * ef  # (8)
        pd = np.zeros(m)
        pd_dot = np.zeros(m)
        for k, a in enumerate(force_idx):
            pd[a] = pdn[k]
            pd_dot[a] = dpdn[k]
        e_p = pd - J @ dq
        ed_p = pd_dot - J @ vm
        qr_d = jinv @ (lam * e_p + pd_dot)
        s = qr_d - vm
        s_p = J @ s
        dfh = sign * gf * s_p * emask  # (10)
        pdd = np.zeros(m)
        for k, a in enumerate(force_idx):
            pdd[a] = xi[k] * ddfd[k] + kf[k] * (dfd[k] - dfh[a])
        qr_dd = jinv @ (lam * ed_p + pdd)  # J̇ q̇_r is of second order at rest
        tau = M_hat @ qr_dd + kv * s + J.T @ (fh + kp * s_p)  # (7); C q̇_r: second order
        f = contact_force(dq, u)
        out = np.zeros(size)
        out[i_q:i_v] = v
        out[i_v:i_f] = np.linalg.solve(M, tau - J.T @ f)
        out[i_f:i_p] = dfh
        out[i_p:i_vf] = dpdn
        if filtered:
            out[i_vf:size] = omega_c * (v - vm)
        return out

    zero_x = np.zeros(size)
    zero_u = np.zeros(m)
    A = np.column_stack([rhs(e, zero_u, zero_u, zero_u) for e in np.eye(size)])
    B0 = np.column_stack([rhs(zero_x, e, zero_u, zero_u) for e in np.eye(m)])
    B1 = np.column_stack([rhs(zero_x, zero_u, e, zero_u) for e in np.eye(m)])
    B2 = np.column_stack([rhs(zero_x, zero_u, zero_u, e) for e in np.eye(m)])
    rows = []
    outputs = []
    for a in range(m):
        r = np.zeros(size)
        r[i_f + a] = 1.0
        rows.append(r)
        outputs.append(f"f_{axes[a]}_hat")
    # F̂ on an axis that is not estimated stays 0: drop that (uncontrollable) state
    live = [i for i in range(size) if not (i_f <= i < i_p and emask[i - i_f] == 0.0)]
    A, B0, B1, B2 = A[np.ix_(live, live)], B0[live], B1[live], B2[live]
    if kind == "afe":
        inputs = [f"f_{a}" for a in axes]  # the applied force; F itself is the input
    else:
        inputs = [f"f_{a}_des" for a in axes]
        for a in range(m):
            r = np.zeros(size)
            if a == env_axis:
                r[i_q:i_v] = k_e * J[a]
            rows.append(r)
            outputs.append(f"f_{axes[a]}")
    return LinearModel(A, B0, B1, B2, np.array(rows)[:, live], inputs, outputs)


def _pose(trace: Trace, t0: float) -> np.ndarray:
    data = trace.as_dict()
    k = int(np.searchsorted(data["t"], t0))
    k = min(max(k, 0), len(data["t"]) - 1)
    qs = []
    i = 1
    while f"q_{i}" in data:
        qs.append(float(data[f"q_{i}"][k]))
        i += 1
    return np.array(qs)


def _value_at(trace: Trace, column: str, t0: float) -> float:
    data = trace.as_dict()
    k = int(np.searchsorted(data["t"], t0))
    return float(data[column][min(k, len(data["t"]) - 1)])


def _step_window(trace: Trace, inp: str) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(t, mask, t0) from the last sample before the first step of ``inp`` to the end."""
    data = trace.as_dict()
    t = data["t"]
    if inp not in data or len(t) < 3:
        return None
    t0 = find_step(t, data[inp])
    if t0 is None:
        return None
    keep = t >= t0 - 1e-12
    return t[keep], keep, t0


def _fit_mask(t: np.ndarray, t0: float) -> np.ndarray:
    """The fit's window: the step window plus a quarter of its length before the step."""
    before = min(0.25 * (float(t[-1]) - t0), t0 - float(t[0]))
    return t >= t0 - before - 1e-12


def _fit_metrics(prefix: str, trace: Trace, inp: str, outp: str, t0: float
                 ) -> dict[str, float]:
    data = trace.as_dict()
    mask = _fit_mask(data["t"], t0)
    fit = fit_second_order(data["t"][mask], data[inp][mask], data[outp][mask])
    return {f"{prefix}_bandwidth_fit_rad_s": fit["bandwidth"],
            f"{prefix}_fit_natural_frequency_rad_s": fit["wn"],
            f"{prefix}_fit_damping": fit["zeta"],
            f"{prefix}_fit_rms_residual": fit["rms_residual"]}


def _phi_hat_at(trace: Trace, t0: float) -> dict[str, float]:
    out = {}
    for c in trace.columns:
        if c.startswith("phi_") and c.endswith("_hat"):
            out[c[4:-4]] = _value_at(trace, c, t0)
    return out


def afe_step_axis(trace: Trace) -> str | None:
    """The task axis whose applied force steps the most (None without a step)."""
    data = trace.as_dict()
    best, size = None, 0.0
    for a in ("x", "y", "z"):
        col = f"f_{a}"
        if col in data and f"f_{a}_hat" in data and len(data[col]):
            span = float(np.max(np.abs(data[col] - data[col][0])))
            if span > size:
                best, size = a, span
    return best


def afe_bandwidth_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``afe_bandwidth``: the estimator's response to a step of applied force."""
    nan = math.nan
    keys = ("afe_bandwidth_rad_s", "afe_bandwidth_predicted_rad_s",
            "afe_bandwidth_prediction_error", "afe_dc_gain",
            "afe_rise_time_s", "afe_overshoot", "afe_natural_frequency_predicted_rad_s",
            "afe_damping_predicted", "afe_max_pole_real_1_s")
    out = dict.fromkeys(keys, nan)
    axis = afe_step_axis(trace)
    if axis is None:
        return out
    inp, outp = f"f_{axis}", f"f_{axis}_hat"
    win = _step_window(trace, inp)
    if win is None:
        return out
    t, keep, t0 = win
    data = trace.as_dict()
    u, y = data[inp][keep], data[outp][keep]
    bw, dc = measured_bandwidth(t, u, y, t0)
    info = step_info(t, y, t0)
    out.update(afe_bandwidth_rad_s=bw, afe_dc_gain=dc, afe_rise_time_s=info["rise_time_s"],
               afe_overshoot=info["overshoot"])
    out.update(_fit_metrics("afe", trace, inp, outp, t0))
    if scenario is not None:
        q0 = _pose(trace, t0)
        model = linear_model(scenario, q0, kind="afe", phi_hat=_phi_hat_at(trace, t0))
        predicted = model.bandwidth(inp, outp)
        out["afe_bandwidth_predicted_rad_s"] = predicted
        out["afe_bandwidth_prediction_error"] = abs(bw - predicted) / predicted
        poles = model.poles
        out["afe_max_pole_real_1_s"] = float(np.max(poles.real)) if poles.size else nan
        fast = poles[np.argmax(np.abs(poles))] if poles.size else nan
        if isinstance(fast, complex | np.complexfloating) and abs(fast) > 0:
            out["afe_natural_frequency_predicted_rad_s"] = float(abs(fast))
            out["afe_damping_predicted"] = float(-fast.real / abs(fast))
    return out


def force_loop_bandwidth_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``force_loop_bandwidth``: the force loop's response to a step of F_d."""
    nan = math.nan
    out = dict.fromkeys(("force_loop_bandwidth_rad_s", "force_loop_bandwidth_predicted_rad_s",
                         "force_loop_bandwidth_prediction_error",
                         "force_loop_first_order_rad_s", "force_loop_bandwidth_ratio",
                         "force_loop_estimate_bandwidth_rad_s",
                         "force_loop_dc_gain", "force_loop_rise_time_s",
                         "force_loop_overshoot", "force_loop_max_pole_real_1_s"), nan)
    data = trace.as_dict()
    axes = [a for a in ("x", "y", "z") if f"f_{a}_des" in data]
    if not axes:
        return out
    a = axes[0]
    win = _step_window(trace, f"f_{a}_des")
    if win is None:
        return out
    t, keep, t0 = win
    u = data[f"f_{a}_des"][keep]
    bw, dc = measured_bandwidth(t, u, data[f"f_{a}"][keep], t0)
    bw_hat, _ = measured_bandwidth(t, u, data[f"f_{a}_hat"][keep], t0)
    info = step_info(t, data[f"f_{a}"][keep], t0)
    out.update(force_loop_bandwidth_rad_s=bw, force_loop_estimate_bandwidth_rad_s=bw_hat,
               force_loop_dc_gain=dc, force_loop_rise_time_s=info["rise_time_s"],
               force_loop_overshoot=info["overshoot"])
    out.update(_fit_metrics("force_loop", trace, f"f_{a}_des", f"f_{a}", t0))
    if scenario is not None:
        k_e = float(scenario.get("environment.stiffness"))
        kf = _expand(scenario.get("gains.K_F"), 1)[0]
        out["force_loop_first_order_rad_s"] = k_e * kf
        out["force_loop_bandwidth_ratio"] = bw / (k_e * kf) if k_e * kf > 0 else math.nan
        q0 = _pose(trace, t0)
        model = linear_model(scenario, q0, kind="force", phi_hat=_phi_hat_at(trace, t0),
                             xi_hat=_value_at(trace, f"xi_{a}_hat", t0))
        predicted = model.bandwidth(f"f_{a}_des", f"f_{a}")
        out["force_loop_bandwidth_predicted_rad_s"] = predicted
        out["force_loop_bandwidth_prediction_error"] = abs(bw - predicted) / predicted
        poles = model.poles
        out["force_loop_max_pole_real_1_s"] = float(np.max(poles.real)) if poles.size \
            else math.nan
    return out


def flexible_joint_eigenvalues(M: np.ndarray, K_m: np.ndarray, B_m: np.ndarray,
                               I_m: np.ndarray, printed: bool) -> np.ndarray:
    """Eigenvalues of the joint deflection δ = q − q_m of (36) at rest, τ = 0, F = 0.

    Physical signs:  M q̈ = −K δ − B δ̇,  I_m q̈_m = +K δ + B δ̇
                     ⇒ δ̈ = −(M⁻¹ + I_m⁻¹)(K δ + B δ̇)   (stable, a joint mode).
    Printed motor equation I_m q̈_m + B(q̇ − q̇_m) + K(q − q_m) = τ:
                     I_m q̈_m = −K δ − B δ̇
                     ⇒ δ̈ = −(M⁻¹ − I_m⁻¹)(K δ + B δ̇),
    unstable whenever M⁻¹ − I_m⁻¹ has a negative eigenvalue (a direction in which the
    motor is lighter than the link); never right.  The rigid-body motion (q = q_m
    drifting, eigenvalue 0) does not involve δ and is left out.
    """
    n = M.shape[0]
    s = np.linalg.inv(M) + (-1.0 if printed else 1.0) * np.diag(
        1.0 / np.asarray(I_m, dtype=float))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -s @ np.diag(np.asarray(K_m, dtype=float))
    A[n:, n:] = -s @ np.diag(np.asarray(B_m, dtype=float))
    return np.linalg.eigvals(A)


def flexibility_sign_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``flexibility_sign``: the largest real part of the joint-deflection eigenvalues of
    (36) as printed and with the physical signs [1/s], at the run's initial pose, and
    the physical joint mode's frequency [rad/s]."""
    from .robot import RobotModel

    out = {"flex_printed_max_real_eig": math.nan, "flex_physical_max_real_eig": math.nan,
           "flex_printed_efold_time_s": math.nan, "flex_joint_mode_rad_s": math.nan}
    if scenario is None or not len(trace):
        return out
    model = RobotModel(_robot_definition(scenario), phi=scenario.get("plant.phi") or None)
    n = model.n
    flex = scenario.get("disturbances.flexibility")
    q0 = _pose(trace, float(trace.as_dict()["t"][0]))
    M = model.mass_matrix(q0)
    args = (M, _expand(flex["stiffness"], n), _expand(flex["damping"], n),
            _expand(flex["motor_inertia"], n))
    printed = float(np.max(flexible_joint_eigenvalues(*args, printed=True).real))
    phys = flexible_joint_eigenvalues(*args, printed=False)
    out.update(flex_printed_max_real_eig=printed,
               flex_physical_max_real_eig=float(np.max(phys.real)),
               flex_printed_efold_time_s=1.0 / printed if printed > 0 else math.inf,
               flex_joint_mode_rad_s=float(np.max(np.abs(phys))))
    return out


EXTRA_METRICS["afe_bandwidth"] = afe_bandwidth_metrics
EXTRA_METRICS["force_loop_bandwidth"] = force_loop_bandwidth_metrics
EXTRA_METRICS["flexibility_sign"] = flexibility_sign_metrics


# ------------------------------------------------------------------------ figure


def bode_data(trace: Trace, scenario: Any, kind: str, omega: np.ndarray | None = None
              ) -> dict[str, Any] | None:
    """Measured and predicted frequency responses of a step run (for plots/tests)."""
    data = trace.as_dict()
    if kind == "afe":
        axis = afe_step_axis(trace)
        if axis is None:
            return None
        inp, outs = f"f_{axis}", [f"f_{axis}_hat"]
    else:
        axes = [a for a in ("x", "y", "z") if f"f_{a}_des" in data]
        if not axes:
            return None
        axis = axes[0]
        inp, outs = f"f_{axis}_des", [f"f_{axis}", f"f_{axis}_hat"]
    win = _step_window(trace, inp)
    if win is None:
        return None
    t, keep, t0 = win
    dt = float(np.median(np.diff(t)))
    if omega is None:
        omega = np.logspace(-1, math.log10(0.5 * math.pi / dt), 300)
    out: dict[str, Any] = {"omega": omega, "input": inp, "t0": t0, "measured": {},
                           "predicted": {}}
    for o in outs:
        out["measured"][o] = step_frequency_response(t, data[inp][keep], data[o][keep], t0,
                                                     omega)
    if scenario is not None:
        q0 = _pose(trace, t0)
        xi = _value_at(trace, f"xi_{axis}_hat", t0) if kind == "force" else None
        model = linear_model(scenario, q0, kind=kind, phi_hat=_phi_hat_at(trace, t0),
                             xi_hat=xi)
        for o in outs:
            out["predicted"][o] = model.frequency_response(omega, inp, o)
    return out


def bode_figure(trace: Trace, scenario: Any, kind: str, title: str = "") -> Any:
    """Plotly Bode plot: measured (equivalent LTI of the step) and predicted (linearised)."""
    from plotly.subplots import make_subplots

    bd = bode_data(trace, scenario, kind)
    name = "force estimator (AFE)" if kind == "afe" else "force loop"
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08,
                        subplot_titles=(f"{name}: |H(jω)| [dB]", "phase [deg]"))
    if bd is None:
        fig.update_layout(title=title or f"Bode plot of the {name}: no step in this run")
        return fig
    w = bd["omega"]
    colors = {"measured": "#d62728", "predicted": "black"}
    for which in ("measured", "predicted"):
        for o, h in bd[which].items():
            dash = "solid" if which == "measured" else "dash"
            label = f"{o} / {bd['input']} ({which})"
            col = colors[which] if o.endswith("_hat") or kind == "afe" else (
                "#1f77b4" if which == "measured" else "#555555")
            fig.add_scatter(x=w, y=20 * np.log10(np.maximum(np.abs(h), 1e-12)), name=label,
                            line={"color": col, "dash": dash}, row=1, col=1)
            fig.add_scatter(x=w, y=np.degrees(np.unwrap(np.angle(h))), name=label,
                            line={"color": col, "dash": dash}, showlegend=False, row=2, col=1)
    fig.add_hline(y=-3.0103, line={"color": "#999", "dash": "dot"}, row=1, col=1)
    fig.update_xaxes(type="log", title_text="ω [rad/s]", row=2, col=1)
    fig.update_xaxes(type="log", row=1, col=1)
    fig.update_layout(title=title or f"Bode plot of the {name} (Fig. 10b)", height=650,
                      template="plotly_white", legend={"orientation": "h", "y": -0.15})
    return fig
