"""A run's output folder: ``trace.csv`` (task-level columns), ``joints.csv`` (q, q̇, τ per
joint), ``summary.json`` and, unless asked not to, the standalone ``report.html``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .course.figures import report_figures, report_sections
from .report.run_report import write_report


def trace_csv_columns(sim: Any) -> list[str]:
    """The columns of ``trace.csv``: the trace's, less the joint-level ones (joints.csv)."""
    return [c for c in sim.columns if not c.startswith(("q_", "qd_", "tau_"))]


def write_outputs(out: Path, sim: Any, trace: Any, summary: dict[str, Any],
                  report: bool = True) -> None:
    """Write a run's output folder ``out`` (which exists): trace.csv, joints.csv,
    summary.json and, with ``report``, report.html with the lesson's extra figures."""
    trace.to_csv(out / "trace.csv", trace_csv_columns(sim))
    joint_cols = ["t"] + [c for c in sim.columns if c.startswith(("q_", "qd_", "tau_"))]
    trace.to_csv(out / "joints.csv", joint_cols)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if report:
        title = sim.scenario.get("title") or sim.scenario.name
        write_report(out / "report.html", trace, summary, title=title,
                     text=sim.scenario.get("description"),
                     figures=report_figures(sim.scenario, trace),
                     sections=report_sections(sim.scenario, summary))

