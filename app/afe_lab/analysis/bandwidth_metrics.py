"""Bandwidth metrics of a run (``metrics.extra``): the AFE's and the force loop's step
responses measured (:mod:`.measure`) and predicted (:mod:`.linear`), and the signs of
the flexible joint (36).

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

:func:`bode_data` gives the same step run's measured and predicted frequency responses
(for the Bode plots of :mod:`afe_lab.report.bode`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..config.gains import expand, first
from ..config.scenario import scenario_robot
from ..trace import Trace
from .linear import flexible_joint_eigenvalues, linear_model
from .measure import (
    find_step,
    fit_second_order,
    measured_bandwidth,
    step_frequency_response,
    step_info,
)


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
        kf = first(scenario.get("gains.K_F"))  # of the first force axis, the one stepped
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


def flexibility_sign_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``flexibility_sign``: the largest real part of the joint-deflection eigenvalues of
    (36) as printed and with the physical signs [1/s], at the run's initial pose, and
    the physical joint mode's frequency [rad/s]."""
    from ..model.robot import RobotModel

    out = {"flex_printed_max_real_eig": math.nan, "flex_physical_max_real_eig": math.nan,
           "flex_printed_efold_time_s": math.nan, "flex_joint_mode_rad_s": math.nan}
    if scenario is None or not len(trace):
        return out
    model = RobotModel(scenario_robot(scenario), phi=scenario.get("plant.phi") or None)
    n = model.n
    flex = scenario.get("disturbances.flexibility")
    q0 = _pose(trace, float(trace.as_dict()["t"][0]))
    M = model.mass_matrix(q0)
    key = "disturbances.flexibility"
    args = (M, expand(flex["stiffness"], n, f"{key}.stiffness"),
            expand(flex["damping"], n, f"{key}.damping"),
            expand(flex["motor_inertia"], n, f"{key}.motor_inertia"))
    printed = float(np.max(flexible_joint_eigenvalues(*args, printed=True).real))
    phys = flexible_joint_eigenvalues(*args, printed=False)
    out.update(flex_printed_max_real_eig=printed,
               flex_physical_max_real_eig=float(np.max(phys.real)),
               flex_printed_efold_time_s=1.0 / printed if printed > 0 else math.inf,
               flex_joint_mode_rad_s=float(np.max(np.abs(phys))))
    return out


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

