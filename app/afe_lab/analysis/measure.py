"""Bandwidths measured from step responses (Section 5, Fig. 10).

The paper measures the bandwidth of the force estimator and of the force loop from
step responses: "the frequency responses of the equivalent LTI systems which have
same step responses".  That is what :func:`step_frequency_response` computes: the LTI
system whose step response is the measured one has the impulse response ẏ, so

    H(jω) = ∫ ẏ(t) e^{−jω(t−t0)} dt  /  ∫ u̇(t) e^{−jω(t−t0)} dt

over the piecewise-linear interpolants of the logged input u and output y (exact
integrals, no FFT, no window; the response is taken as settled at the end of the
trace).  The bandwidth is the lowest ω where |H(jω)| falls below |H(0)|/√2 (−3 dB):
:func:`bandwidth` on a grid, :func:`refine_bandwidth` by bisection,
:func:`measured_bandwidth` both on a logged step.  :func:`fit_second_order` fits
ω²/(s² + 2ζωs + ω²) to a noisy step instead; :func:`step_info` gives rise time and
overshoot, :func:`find_step` when a logged input steps.

The predictions they are compared with are in :mod:`.linear`; the metrics that put
both together in :mod:`.bandwidth_metrics`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

SQRT_HALF = 1.0 / math.sqrt(2.0)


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


def refine_bandwidth(f: Callable[[float], complex], w_lo: float, w_hi: float, level: float,
                     iterations: int = 40) -> float:
    """The ω [rad/s] where |f(ω)| = level, by bisection in log ω between w_lo (|f| above
    the level) and w_hi (below it)."""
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
        bw = refine_bandwidth(h, lo, hi, level)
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


#: :func:`fit_second_order` uses every k-th sample so that at most this many enter the
#: grid search (uniformly: each kept sample stands for k, the least-squares weights stay).
FIT_MAX_SAMPLES = 1000


def fit_second_order(t: np.ndarray, u: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Least-squares fit of y ≈ y0 + K·step₂(t − t_s; ω, ζ) to a step response.

    t_s is the time the input crosses half its change; the fit searches a grid of
    (ω, ζ) (K and y0 by linear least squares at each) and refines it twice, over at most
    :data:`FIT_MAX_SAMPLES` evenly spaced samples.  Robust to measurement noise, unlike
    the non-parametric response.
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
    stride = -(-len(t) // FIT_MAX_SAMPLES)
    if stride > 1:  # every stride-th sample, the step's own sample among them
        keep = np.arange(k % stride, len(t), stride)
        tau, z, t = tau[keep], z[keep], t[keep]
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

