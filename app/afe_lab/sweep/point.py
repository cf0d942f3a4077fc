"""One grid point: its run to the end (a row that never raises: a diverged run or an
exception is a status), the order of a row's columns, and the short warm-up run that
loads the compiled kernel into a process once."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..config.scenario import Scenario

#: Columns after the grid keys, before the metrics.
FIXED_COLUMNS = ("status", "t_end", "message", "cond12_satisfied", "cond12_margin",
                 "cond12_required")


def run_point(scenario: Scenario, point: Mapping[str, Any]) -> dict[str, Any]:
    """One grid point, run to the end: its row (never raises; errors are a status)."""
    from ..analysis.condition import gain_condition
    from ..analysis.summary import summarize
    from ..simulation import Simulation

    row: dict[str, Any] = dict(point)
    try:
        sim = Simulation(scenario, dict(point))
        row.update(_condition_columns(gain_condition(sim)))
        trace = sim.run()
        summary = summarize(sim, trace)
    except Exception as exc:  # a point is a result, never a crash of the sweep
        return error_row(point, exc, row)
    row.update(status=summary["status"], t_end=summary["t_end"], message=summary["message"])
    row.update(summary["metrics"])
    return ordered(row, point)


def run_points(scenario: Scenario, points: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Several grid points in one task (a batch): their rows, in order, each exactly the
    row :func:`run_point` gives it alone."""
    return [run_point(scenario, point) for point in points]


def _condition_columns(conditions: list[dict[str, Any]]) -> dict[str, Any]:
    """The cond12_* columns from condition (12) per force axis: satisfied on every axis,
    and the smallest margin K_p / required with its required K_p."""
    if not conditions:
        return {"cond12_satisfied": None, "cond12_margin": None, "cond12_required": None}
    margins = [c["K_p"] / c["required"] if c["required"] > 0 else math.inf for c in conditions]
    worst = int(np.argmin(margins))
    margin = margins[worst]
    return {"cond12_satisfied": all(c["satisfied"] for c in conditions),
            "cond12_margin": float(margin) if math.isfinite(margin) else None,
            "cond12_required": float(conditions[worst]["required"])
            if math.isfinite(conditions[worst]["required"]) else None}


def error_row(point: Mapping[str, Any], exc: BaseException,
              row: dict[str, Any] | None = None) -> dict[str, Any]:
    """The row of a point whose run raised ``exc`` (status ``error``, the message's first
    line); ``row``: what the point had computed before."""
    out = dict(row or point)
    text = str(exc).strip().splitlines()
    out.update(status="error", t_end=None,
               message=f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": "))
    return ordered(out, point)


def ordered(row: dict[str, Any], point: Mapping[str, Any]) -> dict[str, Any]:
    """``row`` in column order: the grid keys, :data:`FIXED_COLUMNS`, then the metrics."""
    keys = list(point)
    out = {k: row[k] for k in keys}
    for k in FIXED_COLUMNS:
        out[k] = row.get(k)
    # metrics: a missing or non-finite one is left out (a blank cell in results.csv)
    out.update({k: v for k, v in row.items() if k not in out and v is not None})
    return out


def warm(scenario: Scenario, point: Mapping[str, Any] | None = None) -> dict[str, Any] | None:
    """A short run in this process: the compiled kernel is loaded (or compiled and
    cached) once, before any point; returns its summary (None if it cannot run)."""
    from ..analysis.summary import summarize
    from ..simulation import Simulation

    for overrides in (dict(point or {}), {}):
        try:
            sc = scenario.with_overrides(overrides) if overrides else scenario
            dt = float(sc.get("sim.dt"))
            sim = Simulation(sc, {"sim.duration": min(float(sc.get("sim.duration")), 50 * dt)})
            return summarize(sim, sim.run())
        except Exception:  # the point itself will report the problem
            continue
    return None
