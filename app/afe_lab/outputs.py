"""A run's output folder: ``trace.csv`` (task-level columns), ``joints.csv`` (q, q̇, τ per
joint), ``summary.json`` and, unless asked not to, the standalone ``report.html``; for a
lesson, on request, the student's ``worksheet-<name>.html``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .course.figures import report_figures
from .course.worksheet import WorksheetRun, worksheet_filename
from .course.worksheet import write_worksheet as write_worksheet_file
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
                     figures=report_figures(sim.scenario, trace))



def write_worksheet(out: Path, lesson: Any, runs: list[WorksheetRun],
                    predictions: dict[str, float | str] | None = None,
                    student: str | None = None) -> Path:
    """Write the student's worksheet into the run's folder ``out``
    (``worksheet-<student>.html``, or ``worksheet.html`` without a name); return its path."""
    return write_worksheet_file(out / worksheet_filename(student), lesson, runs, predictions,
                                student)
