"""The worksheet a student hands in: one standalone HTML file (plotly.js inlined, it
opens offline) with the student's name, the lesson, each task's prediction, observed
value and result, the answers that are revealed, the checks' status, what was changed
from the lesson, and the lesson's plots of every run.

The grades are also embedded as JSON (``<script type="application/json"
id="afe-lab-worksheet">``) so an instructor can collect a class's worksheets headless
(:func:`read_worksheet_data`).

Two ways in: ``afe-lab run LESSON --worksheet`` (:func:`worksheet_html` with the runs
it made), and the lab, from a live session's simulation and trace
(:func:`worksheet_from_session`).
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import re
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..analysis.summary import summarize
from ..config.scenario import Scenario, flat_settings
from ..trace import Trace
from .figures import report_figures
from .grading import grade_predictions, score
from .lesson import Lesson
from .markdown import render_markdown

#: The id of the embedded JSON block.
DATA_ID = "afe-lab-worksheet"
_STYLE = (
    "body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px;line-height:1.4}"
    "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;"
    "padding:4px 8px;vertical-align:top;text-align:left}th{background:#f4f4f4}"
    ".right,.met,.pass{color:#080;font-weight:600}.wrong,.fail,.not-met{color:#b00;"
    "font-weight:600}.muted{color:#777}.answer{background:#f7f7ee}"
    ".meta td{border:none;padding:1px 12px 1px 0}"
    "table.tasks td:nth-child(2){width:34%}table.tasks td:nth-child(6){width:30%}"
)


@dataclass
class WorksheetRun:
    """One run of the lesson: ``preset`` "" for the lesson as it is, else the preset
    task's name; its scenario (to show what was changed), trace and summary.json."""

    preset: str
    scenario: Scenario
    trace: Trace
    summary: dict[str, Any]


def run_from_simulation(sim: Any, trace: Trace, preset: str = "") -> WorksheetRun:
    """A :class:`WorksheetRun` of a :class:`~afe_lab.simulation.Simulation` and its trace."""
    return WorksheetRun(preset=preset, scenario=sim.scenario, trace=trace,
                        summary=summarize(sim, trace))


def worksheet_filename(student: str | None) -> str:
    """``worksheet-<student>.html`` (the name made file-safe), or ``worksheet.html``."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "-", (student or "").strip()).strip("-.")[:60]
    return f"worksheet-{stem}.html" if stem else "worksheet.html"


def changes_from_lesson(lesson: Lesson, scenario: Scenario) -> list[tuple[str, Any, Any]]:
    """[(key, value in the run, value in the lesson)] of every setting that differs."""
    skip = ("lesson", "checks", "title", "description")
    base, run = flat_settings(lesson.scenario.data), flat_settings(scenario.data)
    keys = [k for k in run if not k.startswith(skip)]
    keys += [k for k in base if k not in run and not k.startswith(skip)]
    return [(k, run.get(k), base.get(k)) for k in keys if run.get(k) != base.get(k)]


def _inline(text: str) -> str:
    """A one-line Markdown/LaTeX text as HTML without its paragraph."""
    try:
        out = render_markdown(text).strip()
    except ValueError:
        return html.escape(text)
    if out.startswith("<p>") and out.endswith("</p>") and out.count("<p>") == 1:
        out = out[3:-4]
    return out


def _value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return html.escape(json.dumps(v, ensure_ascii=False) if not isinstance(v, str) else v)


def _run_label(preset: str) -> str:
    return "the lesson" if not preset else f"preset “{preset}”"


def _tasks_table(grades: list[dict[str, Any]], lesson: Lesson) -> list[str]:
    parts = ["<h2>Tasks</h2><table class='tasks'><tr><th>#</th><th>task</th>"
             "<th>your prediction</th><th>observed</th><th>result</th><th>answer</th></tr>"]
    for i, (g, task) in enumerate(zip(grades, lesson.tasks, strict=True), start=1):
        result = g["status"]
        cls = {"right": "right", "wrong": "wrong", "met": "met", "not met": "not-met"}.get(
            result, "muted")
        detail = ""
        if g["predict"] == "number" and g["tolerance"]:
            detail = f"<br><span class='muted'>within {html.escape(g['tolerance'])}; " \
                     f"{html.escape(g['source'])}</span>"
        if g["message"]:
            detail += f"<br><span class='muted'>{html.escape(g['message'])}</span>"
        if g["checks"]:
            marks = ", ".join(f"{html.escape(c['name'])} "
                              f"{'✓' if c['passed'] else '✗'}" for c in g["checks"])
            detail += f"<br><span class='muted'>checks: {marks}</span>"
        if g["options"]:
            opts = "<br>".join(f"({chr(97 + k)}) {_inline(o)}" for k, o in
                               enumerate(g["options"]))
            question = f"{task.html or ''}<p class='muted'>{opts}</p>"
        else:
            question = task.html or ""
        if g["revealed"] and g["answer"]:
            answer = f"<div class='answer'>{g['answer_html'] or html.escape(g['answer'])}</div>"
        elif g["has_answer"]:
            answer = ("<span class='muted'>hidden until the instructor reveals it</span>"
                      if task.reveal == "instructor" else
                      "<span class='muted'>shown after your attempt</span>")
        else:
            answer = "<span class='muted'>—</span>"
        run = "" if not g["run"] else f"<br><span class='muted'>run: {_run_label(g['run'])}" \
                                      "</span>"
        parts.append(
            f"<tr><td>{i}</td><td><b>{_inline(task.title)}</b>{run}{question}</td>"
            f"<td>{html.escape(g['prediction_text']) if g['predict'] else '—'}</td>"
            f"<td>{html.escape(g['observed_text']) if g['predict'] else '—'}</td>"
            f"<td class='{cls}'>{html.escape(result)}{detail}</td><td>{answer}</td></tr>")
    parts.append("</table>")
    return parts


def _checks_table(run: WorksheetRun) -> list[str]:
    checks = run.summary.get("checks") or []
    status = html.escape(str(run.summary.get("status")))
    parts = [f"<h3>Checks of {_run_label(run.preset)}: {status} — "
             f"{html.escape(str(run.summary.get('message', '')))}</h3>"]
    if not checks:
        return [*parts, "<p class='muted'>no checks</p>"]
    parts.append("<table><tr><th>check</th><th>value</th><th>limit</th><th>result</th>"
                 "<th>what it checks</th></tr>")
    for c in checks:
        cls = "pass" if c.get("passed") else "fail"
        parts.append(f"<tr><td>{html.escape(c['name'])}</td><td>{_value(c.get('value'))}</td>"
                     f"<td>{_value(c.get('limit'))}</td><td class='{cls}'>"
                     f"{'passed' if c.get('passed') else 'FAILED'}</td>"
                     f"<td>{html.escape(str(c.get('description', '')))}"
                     f"{_error(c)}</td></tr>")
    parts.append("</table>")
    return parts


def _error(check: Mapping[str, Any]) -> str:
    """Why a check could not be evaluated on this run (e.g. a column it lacks)."""
    error = check.get("error")
    return f"<br><span class='muted'>not evaluated: {html.escape(str(error))}</span>" \
        if error else ""


def _changes_table(lesson: Lesson, run: WorksheetRun) -> list[str]:
    changes = changes_from_lesson(lesson, run.scenario)
    if not changes:
        return [f"<p>Settings of {_run_label(run.preset)}: the lesson's, unchanged.</p>"]
    rows = "".join(f"<tr><td><code>{html.escape(k)}</code></td><td>{_value(v)}</td>"
                   f"<td>{_value(b)}</td></tr>" for k, v, b in changes)
    return [f"<p>Settings of {_run_label(run.preset)} changed from the lesson:</p>"
            f"<table><tr><th>key</th><th>in this run</th><th>in the lesson</th></tr>{rows}"
            "</table>"]


def _json_safe(value: Any) -> Any:
    """Non-finite floats as None, tuples as lists (the block is strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def worksheet_data(lesson: Lesson, runs: Sequence[WorksheetRun], grades: list[dict[str, Any]],
                   student: str, generated: str) -> dict[str, Any]:
    """The worksheet's machine-readable content (embedded as JSON)."""
    from .. import __version__

    keep = ("name", "title", "kind", "predict", "run", "prediction", "observed", "unit",
            "correct", "status", "message", "revealed", "answer")
    return {
        "student": student, "lesson": lesson.name, "title": lesson.title,
        "generated": generated, "afe_lab_version": __version__,
        "score": score(grades),
        "tasks": [{k: g[k] for k in keep} for g in grades],
        "runs": [{"preset": r.preset, "status": r.summary.get("status"),
                  "message": r.summary.get("message"),
                  "checks": [{k: c.get(k) for k in ("name", "passed", "value", "limit")}
                             for c in r.summary.get("checks") or []],
                  "changes": [[k, v, b] for k, v, b in changes_from_lesson(lesson, r.scenario)]}
                 for r in runs],
    }


def worksheet_html(lesson: Lesson, runs: Sequence[WorksheetRun],
                   predictions: Mapping[str, float | str] | None = None,
                   student: str | None = None, revealed: Collection[str] = (),
                   generated: str | None = None) -> str:
    """The worksheet of ``lesson`` for ``runs`` (the lesson's own run has preset "") and
    the student's (parsed) ``predictions``; ``revealed`` names the tasks whose answers the
    instructor has revealed."""
    main = next((r for r in runs if not r.preset), None)
    preset_runs = {r.preset: r.summary for r in runs if r.preset}
    grades = grade_predictions(lesson, main.summary if main else None, predictions,
                               preset_runs=preset_runs, revealed=revealed)
    name = (student or "").strip() or "(no name given)"
    when = generated or _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    tally = score(grades)
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(f'Worksheet: {lesson.title} — {name}')}</title>",
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>Worksheet: {html.escape(lesson.title)}</h1>",
        "<table class='meta'>",
        f"<tr><td><b>Student</b></td><td>{html.escape(name)}</td></tr>",
        f"<tr><td><b>Lesson</b></td><td>{html.escape(lesson.name)}"
        f"{(' — ' + html.escape(lesson.paper)) if lesson.paper else ''}</td></tr>",
        f"<tr><td><b>Generated</b></td><td>{html.escape(when)}</td></tr>",
    ]
    if tally["predictions"]:
        undecided = f", {tally['undecided']} undecided" if tally["undecided"] else ""
        parts.append(f"<tr><td><b>Predictions</b></td><td>{tally['right']} right, "
                     f"{tally['wrong']} wrong, {tally['unanswered']} not answered{undecided}"
                     f" of {tally['predictions']}</td></tr>")
    parts.append("</table>")
    parts.append(f"<p>{html.escape(lesson.summary)}</p>")
    if lesson.objectives:
        items = "".join(f"<li>{_inline(o)}</li>" for o in lesson.objectives)
        parts.append(f"<h2>Objectives</h2><ul>{items}</ul>")
    parts += _tasks_table(grades, lesson)
    parts.append("<h2>Runs</h2>")
    if not runs:
        parts.append("<p class='muted'>no run yet</p>")
    for run in runs:
        parts += _checks_table(run)
        parts += _changes_table(lesson, run)
    data = _json_safe(worksheet_data(lesson, runs, grades, name, when))
    blob = json.dumps(data, ensure_ascii=False, allow_nan=False, default=str)
    blob = blob.replace("<", "\\u003c")  # no "</script>" inside the block
    parts.append(f"<script type='application/json' id='{DATA_ID}'>{blob}</script>")
    first = True
    drawn: dict[int, str] = {}
    for run in runs:
        if id(run.trace) in drawn:  # two presets with the same overrides: one run
            parts.append(f"<p class='muted'>Plots of {_run_label(run.preset)}: as those of "
                         f"{_run_label(drawn[id(run.trace)])} (the same run).</p>")
            continue
        drawn[id(run.trace)] = run.preset
        figs = report_figures(run.scenario, run.trace)  # the lesson's plots, its figures
        if figs:
            parts.append(f"<h2>Plots of {_run_label(run.preset)}</h2>")
        for fig in figs:
            parts.append(fig.to_html(full_html=False, include_plotlyjs=first))
            first = False
    parts.append("</body></html>")
    return "\n".join(parts)


def write_worksheet(path: str | Path, lesson: Lesson, runs: Sequence[WorksheetRun],
                    predictions: Mapping[str, float | str] | None = None,
                    student: str | None = None, revealed: Collection[str] = ()) -> Path:
    """Write :func:`worksheet_html` to ``path``; return the path."""
    path = Path(path)
    path.write_text(worksheet_html(lesson, runs, predictions, student, revealed),
                    encoding="utf-8")
    return path


def worksheet_from_session(lesson: Lesson, sim: Any, trace: Trace,
                           predictions: Mapping[str, float | str] | None = None,
                           student: str | None = None, preset: str = "",
                           revealed: Collection[str] = (),
                           earlier: Sequence[WorksheetRun] = ()) -> tuple[str, bytes]:
    """(file name, HTML bytes) of the worksheet for a live session: its simulation and
    kept trace (the run of the lesson, or of the preset task ``preset`` when one is
    applied), plus ``earlier`` runs the session kept (e.g. of other presets)."""
    runs = [r for r in earlier if r.preset != preset]
    runs.insert(0, run_from_simulation(sim, trace, preset))
    runs.sort(key=lambda r: r.preset != "")
    text = worksheet_html(lesson, runs, predictions, student, revealed)
    return worksheet_filename(student), text.encode("utf-8")


def read_worksheet_data(text: str) -> dict[str, Any]:
    """The embedded JSON of a worksheet's HTML (for collecting a class's worksheets)."""
    match = re.search(rf"<script type='application/json' id='{DATA_ID}'>(.*?)</script>",
                      text, re.S)
    if match is None:
        raise ValueError("not an afe-lab worksheet (no embedded data)")
    return json.loads(match.group(1))
