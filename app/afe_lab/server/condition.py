"""The lab's live indicator of the paper's sufficient gain condition (12): the rows of
:func:`afe_lab.analysis.condition.gain_condition` (the one place the formula is written,
with Ξ̄ = 1/K_e of the current setting) formatted as HTML, one line per force axis.
"""

from __future__ import annotations

import math
from typing import Any

from ..analysis.condition import gain_condition

__all__ = ["condition_html", "gain_condition", "sci"]


def sci(x: float | None) -> str:
    """About 3 significant digits, with ×10ⁿ for large and small numbers."""
    if x is None or not math.isfinite(x):
        return "∞"
    if x == 0:
        return "0"
    e = math.floor(math.log10(abs(x)))
    if -3 <= e <= 4:
        return f"{x:.4g}" if e >= 3 else f"{x:.3g}"
    from .controls import power_text

    return f"{x / 10.0**e:.2f}×{power_text(e)}"


def condition_html(rows: list[dict[str, Any]]) -> str:
    """A small HTML block: one line per force axis, green when (12) holds."""
    if not rows:
        return "<div style='font-size:0.8em;color:#666'>Condition (12): no force axis.</div>"
    lines = []
    for r in rows:
        ok = r["satisfied"]
        colour = "#1b7f3a" if ok else "#b3541e"
        mark = "✓ satisfied" if ok else "✗ not satisfied"
        rel = ">" if ok else "≤"
        lines.append(
            f"<div style='color:{colour};font-weight:600'>Condition (12), axis {r['axis']}: "
            f"{mark}</div>"
            f"<div style='font-size:0.8em'>K_p = {sci(r['K_p'])} {rel} required "
            f"{sci(r['required'])} (Ξ̄ = 1/K_e = {sci(r['xi_max'])} m/N)</div>")
    lines.append("<div style='font-size:0.75em;color:#666'>Sufficient, not necessary: the "
                 "run may still converge when it fails.</div>")
    return "".join(lines)
