"""Machine checks on a run (``[[checks]]`` of a scenario): a metric, or an expression over
trace columns (:mod:`afe_lab.config.expressions`), reduced over a time window
(rms | max | maxabs | mean | min | final) and compared with ``max`` and/or ``min``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..config.expressions import evaluate_expression
from ..trace import Trace


def _reduce(values: np.ndarray, how: str) -> float:
    if values.size == 0:
        return math.nan
    if how == "rms":
        return float(np.sqrt(np.mean(values**2)))
    if how == "max":
        return float(np.max(values))
    if how == "maxabs":
        return float(np.max(np.abs(values)))
    if how == "min":
        return float(np.min(values))
    if how == "mean":
        return float(np.mean(values))
    if how == "final":
        return float(values[-1])
    raise ValueError(f"unknown reduction {how!r}")


def evaluate_checks(checks: list[dict[str, Any]], trace: Trace,
                    metrics: dict[str, float]) -> list[dict[str, Any]]:
    """[{name, passed, value, limit, ...}] for each check of a scenario."""
    results = []
    columns = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    for check in checks:
        how = check.get("reduce", "rms")
        if "metric" in check:
            name = check["metric"]
            raw = metrics.get(name, math.nan)
            value = math.nan if raw is None else float(raw)
        else:
            try:
                values = evaluate_expression(check["expr"], columns)
            except ValueError as exc:
                results.append({"name": check["name"], "passed": False, "value": None,
                                 "limit": None, "error": str(exc)})
                continue
            t = columns["t"]
            keep = np.ones(len(t), dtype=bool)
            if "t_from" in check:
                keep &= t >= float(check["t_from"]) - 1e-12
            if "t_to" in check:
                keep &= t <= float(check["t_to"]) + 1e-12
            value = _reduce(values[keep], how)
        passed = math.isfinite(value)
        limit: dict[str, float] = {}
        if "max" in check:
            limit["max"] = float(check["max"])
            passed = passed and value <= float(check["max"])
        if "min" in check:
            limit["min"] = float(check["min"])
            passed = passed and value >= float(check["min"])
        results.append({
            "name": check["name"], "passed": bool(passed),
            "value": float(value) if math.isfinite(value) else None,
            "limit": limit.get("max", limit.get("min")) if len(limit) == 1 else limit,
            "description": check.get("description", ""),
        })
    return results

