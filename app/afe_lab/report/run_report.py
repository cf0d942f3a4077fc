"""A run's standalone ``report.html``: title, status, checks and metrics, the paper's
Fig. 6 (:func:`~afe_lab.report.paper.paper_figure`) and a lesson's extra figures, with
plotly.js inlined (the page opens offline)."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import plotly.graph_objects as go

from ..trace import Trace
from .paper import paper_figure


def write_report(path: str | Path, trace: Trace, summary: dict[str, Any] | None = None,
                 title: str = "", text: str = "", figures: list[go.Figure] | None = None,
                 sections: list[str] | None = None) -> None:
    """A standalone HTML file: title, summary table, checks, the paper figure (+ extra).

    ``sections``: extra HTML blocks after the checks (built by this package, escaped
    there: the paper-beside-afe-lab table of a paper lesson)."""
    figs = [paper_figure(trace, title), *(figures or [])]
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title or 'afe-lab report')}</title>",
        "<style>body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}"
        ".pass{color:#080}.fail{color:#b00}</style></head><body>",
        f"<h1>{html.escape(title or 'afe-lab report')}</h1>",
    ]
    if text:
        parts.append(f"<p>{html.escape(text)}</p>")
    if summary:
        parts.append(f"<p><b>Status:</b> {html.escape(str(summary.get('status')))} — "
                     f"{html.escape(str(summary.get('message', '')))}</p>")
        checks = summary.get("checks") or []
        if checks:
            parts.append("<h2>Checks</h2><table><tr><th>check</th><th>value</th>"
                         "<th>limit</th><th>result</th></tr>")
            for c in checks:
                cls = "pass" if c["passed"] else "fail"
                parts.append(f"<tr><td>{html.escape(c['name'])}</td><td>{_fmt(c['value'])}</td>"
                             f"<td>{html.escape(json.dumps(c['limit']))}</td>"
                             f"<td class='{cls}'>{'passed' if c['passed'] else 'FAILED'}</td></tr>")
            parts.append("</table>")
        parts.extend(block for block in sections or [] if block)
        metrics = summary.get("metrics") or {}
        parts.append("<h2>Metrics</h2><table>")
        for k, v in metrics.items():
            parts.append(f"<tr><td>{html.escape(k)}</td><td>{_fmt(v)}</td></tr>")
        parts.append("</table>")
    for i, fig in enumerate(figs):
        parts.append(fig.to_html(full_html=False, include_plotlyjs=(i == 0)))
    parts.append("</body></html>")
    Path(path).write_text("\n".join(parts), encoding="utf-8")


def _fmt(v: Any) -> str:
    """A table cell: a float to 6 significant digits, anything else escaped."""
    if isinstance(v, float):
        return f"{v:.6g}"
    return html.escape(str(v))
