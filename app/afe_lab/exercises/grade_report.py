"""A graded file's ``report.html``: the verdict, every case's checks (value, limit,
result), and the main case's panels beside the paper's law on the same settings
(plotly.js inlined: the page opens offline)."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from .exercise import Exercise
from .grading import Grade

_STYLE = ("body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px}"
          "table{border-collapse:collapse;margin:0.5em 0}"
          "td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}"
          ".pass{color:#080}.fail{color:#b00}pre{background:#f6f6f6;padding:1em;"
          "white-space:pre-wrap}")


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return html.escape("—" if value is None else str(value))


def grade_html(grade: Grade, exercise: Exercise | None, figures: list[Any] | None = None,
               log: str = "") -> str:
    """The page (see the module docstring); ``log``: the process's output, for a file
    that crashed or timed out."""
    title = exercise.title if exercise else grade.exercise
    cls = "pass" if grade.passed else "fail"
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'>",
             f"<title>{html.escape(grade.file)}: {html.escape(grade.status)}</title>",
             f"<style>{_STYLE}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             f"<p><b>File:</b> {html.escape(grade.file)}<br><b>Exercise:</b> "
             f"{html.escape(grade.exercise)}<br><b>Result:</b> <span class='{cls}'>"
             f"{html.escape(grade.status)}</span> — {html.escape(grade.message)}</p>"]
    for case in grade.cases:
        parts.append(f"<h2>{html.escape(case.name)}: {html.escape(case.title)}</h2>"
                     f"<p>{html.escape(case.status)}: {html.escape(case.message)}</p>")
        if case.checks:
            parts.append("<table><tr><th>check</th><th>value</th><th>limit</th>"
                         "<th>result</th><th>what</th></tr>")
            for c in case.checks:
                ok = "pass" if c["passed"] else "fail"
                parts.append(f"<tr><td>{html.escape(c['name'])}</td><td>{_cell(c.get('value'))}"
                             f"</td><td>{html.escape(json.dumps(c.get('limit')))}</td>"
                             f"<td class='{ok}'>{'passed' if c['passed'] else 'FAILED'}</td>"
                             f"<td>{html.escape(c.get('description', ''))}</td></tr>")
            parts.append("</table>")
    if log:
        parts.append(f"<h2>Output</h2><pre>{html.escape(log)}</pre>")
    for i, fig in enumerate(figures or []):
        parts.append(fig.to_html(full_html=False, include_plotlyjs=(i == 0)))
    parts.append("</body></html>")
    return "\n".join(parts)


def write_grade_report(path: str | Path, grade: Grade, exercise: Exercise | None,
                       main_trace: Any = None, main_scenario: Any = None,
                       log: str = "") -> None:
    """Write ``report.html`` for a graded file; with the main case's trace, its panels
    beside the built-in law's run on the same scenario."""
    figures = []
    if exercise is not None and main_trace is not None and len(main_trace):
        from ..report.compare import compare_figure
        from .grading import reference_run

        reference = reference_run(main_scenario) if main_scenario is not None else None
        figures.append(compare_figure(exercise.plots, main_trace, reference,
                                      f"{exercise.title}: your run and the paper's law"))
    Path(path).write_text(grade_html(grade, exercise, figures, log), encoding="utf-8")
