"""Metrics the lessons ask for by name (``metrics.extra``): condition (12) as numbers,
the runaway of the printed eq. (10), the first contact, the convergence of φ̂, the noise
on the force estimate."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..trace import Trace
from .condition import scenario_gain_condition


def gain_condition_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``gain_condition``: condition (12) as numbers a check can read, for the first force
    axis (:func:`~afe_lab.analysis.condition.condition_12`).

    gain_condition_required_K_p: the re-derived bound [(1 − Ξ̄Γ_F)² + (Ξ̄Γ_F)²]/(4K_F)
    [N·s/m]; gain_condition_margin = K_p / that bound; gain_condition_satisfied (1 or 0);
    and the same for (12) as printed: gain_condition_printed_K_p,
    gain_condition_printed_margin, gain_condition_printed_satisfied.  NaN without a
    scenario or a force axis.
    """
    nan = math.nan
    keys = ("gain_condition_required_K_p", "gain_condition_margin",
            "gain_condition_satisfied", "gain_condition_printed_K_p",
            "gain_condition_printed_margin", "gain_condition_printed_satisfied")
    out = dict.fromkeys(keys, nan)
    if scenario is None:
        return out
    axes = [c for c in ("x", "y", "z") if c in trace and f"{c}_des" in trace]
    force = [i for i, a in enumerate(axes) if f"f_{a}_des" in trace]
    if not force:
        return out
    cond = scenario_gain_condition(scenario, axes, force)[0]

    def margin(required: float) -> float:
        return cond["K_p"] / required if required > 0 else math.inf

    out.update(gain_condition_required_K_p=cond["required"],
               gain_condition_margin=margin(cond["required"]),
               gain_condition_satisfied=1.0 if cond["satisfied"] else 0.0,
               gain_condition_printed_K_p=cond["required_printed"],
               gain_condition_printed_margin=margin(cond["required_printed"]),
               gain_condition_printed_satisfied=1.0 if cond["satisfied_printed"] else 0.0)
    return out


def estimate_runaway_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``estimate_runaway``: when max over axes of |F̂ − F| first exceeds 10, 100 and
    1000 N [s] (NaN: never), and its growth rate [1/s] between the 10 N and 1000 N
    crossings (the printed eq. (10) in the errata lesson)."""
    data = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    t = data["t"]
    err = np.zeros(len(t))
    for a in ("x", "y", "z"):
        if f"f_{a}_hat" in data:
            err = np.maximum(err, np.abs(data[f"f_{a}_hat"] - data[f"f_{a}"]))
    out = {}
    for thr in (10, 100, 1000):
        hit = np.nonzero(err > thr)[0]
        out[f"runaway_time_{thr}N_s"] = float(t[hit[0]]) if hit.size else math.nan
    t10, t1000 = out["runaway_time_10N_s"], out["runaway_time_1000N_s"]
    out["runaway_growth_rate_1_s"] = (math.log(100.0) / (t1000 - t10)
                                      if math.isfinite(t10) and math.isfinite(t1000)
                                      and t1000 > t10 else math.nan)
    return out


def first_contact_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``first_contact``: the time of the first contact with the environment [s] (NaN:
    never)."""
    data = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    if "contact" not in data or not len(data["t"]):
        return {"first_contact_s": math.nan}
    hit = np.nonzero(data["contact"] > 0.5)[0]
    return {"first_contact_s": float(data["t"][hit[0]]) if hit.size else math.nan}


def parameter_convergence_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``parameter_convergence``: for each adapted parameter k, the time after which
    φ̂_k stays within 2 % of its true value (``phi_<k>_settle_time_s``; NaN: not by the
    end) and the largest |φ̂_k − φ_k|/|φ_k| over the last 5 s (``phi_<k>_tail_rel_error``)."""
    data = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    t = data["t"]
    out: dict[str, float] = {}
    for col in list(data):
        if not (col.startswith("phi_") and col.endswith("_hat")):
            continue
        k = col[4:-4]
        hat, true = data[col], data[f"phi_{k}_true"]
        scale = np.maximum(np.abs(true), 1e-12)
        rel = np.abs(hat - true) / scale
        outside = np.nonzero(rel > 0.02)[0]
        if not outside.size:
            settle = 0.0
        elif outside[-1] == len(t) - 1:
            settle = math.nan
        else:
            settle = float(t[outside[-1] + 1])
        out[f"phi_{k}_settle_time_s"] = settle
        tail = t >= t[-1] - 5.0
        out[f"phi_{k}_tail_rel_error"] = float(rel[tail].max()) if tail.any() else math.nan
    return out



#: The length of the centred moving average that :func:`estimate_noise_metrics`
#: subtracts [s]: long against the logging step, short against the motion (a 3 rad/s
#: sine moves by 0.01 % of its amplitude over it).
NOISE_AVERAGE_S = 0.01


def estimate_noise_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``estimate_noise``: the high-frequency part of F̂ — the RMS over the final
    ``metrics.window`` of F̂_a minus its centred 10 ms moving average [N], the largest over
    the estimated axes (``estimate_noise_rms``) and per axis (``estimate_noise_rms_<a>``).
    Velocity noise reaches F̂ through dF̂/dt = Γ_F S_p; a smooth run gives about 1e-5 N."""
    data = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    t = data["t"]
    out = {"estimate_noise_rms": math.nan}
    if len(t) < 5:
        return out
    window = float(scenario.get("metrics.window")) if scenario is not None else 5.0
    dt = float(np.median(np.diff(t)))
    half = max(int(round(0.5 * NOISE_AVERAGE_S / dt)), 1)
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    tail = t >= t[-1] - window - 1e-12
    worst = 0.0
    for a in ("x", "y", "z"):
        col = f"f_{a}_hat"
        if col not in data or not np.any(data[col] != 0.0):
            continue
        f = data[col]
        smooth = np.convolve(f, kernel, mode="same")
        inner = tail.copy()
        inner[:half] = False
        inner[len(f) - half:] = False
        value = float(np.sqrt(np.mean((f[inner] - smooth[inner]) ** 2))) if inner.any() \
            else math.nan
        out[f"estimate_noise_rms_{a}"] = value
        worst = max(worst, value) if math.isfinite(value) else worst
    out["estimate_noise_rms"] = worst if len(out) > 1 else math.nan
    return out
