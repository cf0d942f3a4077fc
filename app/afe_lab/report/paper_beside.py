"""The report section "The paper beside afe-lab": the rows of
:data:`afe_lab.analysis.paper_values.PAPER_VALUES` for a paper lesson, as an HTML table
(every string escaped)."""

from __future__ import annotations

import html
from typing import Any

from ..analysis.paper_values import PAPER_VALUES, paper_beside


def paper_beside_html(name: str, summary: dict[str, Any], scenario: Any) -> str:
    """The section for lesson ``name`` ("" when the paper states nothing for it)."""
    if name not in PAPER_VALUES:
        return ""
    rows = paper_beside(name, summary, scenario)
    parts = ["<h2>The paper beside afe-lab</h2>",
             "<p>Every number the paper states for this experiment, beside this run's "
             "(docs/paper.md has the derivations of each departure).</p>",
             "<table><tr><th>quantity</th><th>the paper</th><th>where</th>"
             "<th>afe-lab</th><th>note</th></tr>"]
    for r in rows:
        ours = r["ours"]
        text = f"{ours:.4g}" if isinstance(ours, float) else str(ours)
        unit = f" {r['unit']}" if r["unit"] and isinstance(ours, float) else ""
        parts.append(f"<tr><td>{html.escape(r['quantity'])}</td>"
                     f"<td>{html.escape(r['paper'])}</td><td>{html.escape(r['source'])}</td>"
                     f"<td>{html.escape(text + unit)}</td><td>{html.escape(r['note'])}</td></tr>")
    parts.append("</table>")
    return "\n".join(parts)
