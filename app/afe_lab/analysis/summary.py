"""``summary.json``: a run's status, end time, robot, message, metrics, check results and
the gain condition (12)."""

from __future__ import annotations

import math
from typing import Any

from ..trace import Trace
from .checks import evaluate_checks
from .condition import gain_condition
from .metrics import compute_metrics


def summarize(sim: Any, trace: Trace) -> dict[str, Any]:
    """summary.json: status, t_end, robot, message, metrics, checks, condition (12)."""
    scenario = sim.scenario
    window = float(scenario.get("metrics.window"))
    extra = list(scenario.get("metrics.extra"))
    metrics = compute_metrics(trace, window, extra, scenario)
    for i, peak in enumerate(sim.peak_torque, start=1):
        metrics[f"peak_torque_{i}"] = float(peak)
    checks = evaluate_checks(scenario.checks, trace, metrics)
    return {
        "scenario": scenario.name,
        "status": sim.state.status,
        "t_end": round(float(sim.t), 9),
        "robot": sim.definition.name,
        "message": sim.state.message,
        "metrics": {k: (v if math.isfinite(v) else None) for k, v in metrics.items()},
        "checks": checks,
        "gain_condition": gain_condition(sim),
    }

