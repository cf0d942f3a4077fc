"""The standard metrics of a run.

Metrics are computed from a :class:`~afe_lab.trace.Trace` alone (the same numbers a
reader gets from ``trace.csv``), over the final ``metrics.window`` seconds:

* ``force_rms_error`` / ``force_max_error``: F − F_d on the force-controlled axes [N];
* ``estimate_rms_error`` / ``estimate_max_error``: F̂ − F on the force-controlled axes
  (on every estimated axis when there is no force loop) [N];
* ``estimate_rms_error_<a>``, ``force_rms_error_<a>``, ``position_rms_error_<a>`` per axis;
* ``position_rms_error`` / ``position_max_error``: p − p_d on the position axes [m];
* ``xi_rel_error_final``: |Ξ̂ − Ξ| / Ξ at the end; ``phi_<k>_final``, ``phi_<k>_rel_error``,
  ``phi_<k>_change`` = φ̂_k(end) − φ̂_k(0) (what eq. (9) did over the run);
* ``peak_torque_<i>`` [N·m] over the whole run.

Lessons add metrics by name (``metrics.extra``) from
:data:`~afe_lab.analysis.registry.EXTRA_METRICS`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ConfigError
from ..trace import Trace
from .registry import EXTRA_METRICS


def _axes(trace: Trace) -> tuple[list[str], list[str], list[str]]:
    """(task axes, force axes, adapted parameter names) from the column names."""
    task = [c for c in ("x", "y", "z") if c in trace and f"{c}_des" in trace]
    force = [a for a in task if f"f_{a}_des" in trace]
    phis = [c[4:-4] for c in trace.columns if c.startswith("phi_") and c.endswith("_hat")]
    return task, force, phis


def compute_metrics(trace: Trace, window: float = 5.0, extra: list[str] | None = None,
                    scenario: Any = None) -> dict[str, float]:
    """The standard metrics of a run over its last ``window`` seconds (see module doc)."""
    out: dict[str, float] = {}
    if not len(trace):
        return out
    data = trace.as_dict()
    t = data["t"]
    tail = t >= t[-1] - window - 1e-12
    task, force, phis = _axes(trace)
    est_axes = force or [a for a in task if np.any(data[f"f_{a}_hat"] != 0.0)]

    def rms(v: np.ndarray) -> float:
        return float(np.sqrt(np.mean(v[tail] ** 2)))

    def mx(v: np.ndarray) -> float:
        return float(np.max(np.abs(v[tail])))

    if force:
        errs = [data[f"f_{a}"] - data[f"f_{a}_des"] for a in force]
        for a, e in zip(force, errs, strict=True):
            out[f"force_rms_error_{a}"] = rms(e)
        out["force_rms_error"] = float(np.sqrt(np.mean([rms(e) ** 2 for e in errs])))
        out["force_max_error"] = max(mx(e) for e in errs)
    if est_axes:
        errs = [data[f"f_{a}_hat"] - data[f"f_{a}"] for a in est_axes]
        out["estimate_rms_error"] = float(np.sqrt(np.mean([rms(e) ** 2 for e in errs])))
        out["estimate_max_error"] = max(mx(e) for e in errs)
    for a in task:
        if np.any(data[f"f_{a}_hat"] != 0.0) or a in force:
            out[f"estimate_rms_error_{a}"] = rms(data[f"f_{a}_hat"] - data[f"f_{a}"])
    pos = [a for a in task if a not in force]
    if pos:
        errs = [data[a] - data[f"{a}_des"] for a in pos]
        for a, e in zip(pos, errs, strict=True):
            out[f"position_rms_error_{a}"] = rms(e)
        out["position_rms_error"] = float(np.sqrt(np.mean([rms(e) ** 2 for e in errs])))
        out["position_max_error"] = max(mx(e) for e in errs)
    for a in force:
        xi_true = data[f"xi_{a}_true"][-1]
        if xi_true > 0:
            out[f"xi_{a}_final"] = float(data[f"xi_{a}_hat"][-1])
            out["xi_rel_error_final"] = float(abs(data[f"xi_{a}_hat"][-1] - xi_true) / xi_true)
    for k in phis:
        hat, true = data[f"phi_{k}_hat"][-1], data[f"phi_{k}_true"][-1]
        out[f"phi_{k}_final"] = float(hat)
        out[f"phi_{k}_change"] = float(hat - data[f"phi_{k}_hat"][0])
        if true != 0:
            out[f"phi_{k}_rel_error"] = float(abs(hat - true) / abs(true))
    i = 1
    while f"tau_{i}" in trace:
        out[f"peak_torque_{i}"] = float(np.max(np.abs(data[f"tau_{i}"])))
        i += 1
    out["contact_fraction"] = float(np.mean(data["contact"][tail])) if "contact" in data else 0.0
    for name in extra or []:
        if name not in EXTRA_METRICS:
            raise ConfigError("metrics.extra", f"unknown metric {name!r}; known: "
                              f"{sorted(EXTRA_METRICS)}")
        out.update(EXTRA_METRICS[name](trace, scenario))
    return out
