"""The lab's live indicator of the paper's sufficient gain condition (12): the rows of
:func:`afe_lab.analysis.condition.gain_condition` (the one place the formula is written,
with Ξ̄ = 1/K_e of the current setting) formatted as HTML, one block per force axis: the
re-derived bound (``required``/``satisfied``: K_p > [(1 − Ξ̄Γ_F)² + (Ξ̄Γ_F)²]/(4K_F)),
which sets the colour, and the printed (12) beside it (``required_printed``/
``satisfied_printed``: K_p > max((1 + Ξ̄Γ_F)², (Ξ̄Γ_F)²Λ)/K_F).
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
        printed = r.get("required_printed")
        printed_ok = r.get("satisfied_printed")
        beside = ""
        if printed is not None:
            prel = ">" if printed_ok else "≤"
            beside = (f"<div style='font-size:0.8em;color:#555'>as printed in the paper: "
                      f"K_p {prel} {sci(printed)} N·s/m "
                      f"({'satisfied' if printed_ok else 'not satisfied'})</div>")
        lines.append(
            f"<div style='color:{colour};font-weight:600'>Condition (12), axis {r['axis']}: "
            f"{mark}</div>"
            f"<div style='font-size:0.8em'>K_p = {sci(r['K_p'])} N·s/m {rel} re-derived "
            f"bound {sci(r['required'])} N·s/m (Ξ̄ = 1/K_e = {sci(r['xi_max'])} m/N)</div>"
            f"{beside}")
    lines.append("<div style='font-size:0.75em;color:#666'>Sufficient, not necessary: the "
                 "run may still converge when it fails.</div>")
    return "".join(lines)
