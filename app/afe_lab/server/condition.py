"""The live indicator of the paper's sufficient gain condition (12):

    K_p^i > max((1 + Ξ̄_N^i Γ_F^i)², (Ξ̄_N^i Γ_F^i)² Λ^i) / K_F^i,   i ∈ N,

with Ξ̄_N the largest compliance the environment may have (here 1/K_e of the current
setting).  The core's ``afe_lab.analysis.gain_condition(sim)`` is used when it exists;
until it lands this module computes the same list of dicts itself.
"""

from __future__ import annotations

import math
from typing import Any

try:  # the core's version, once it exists
    from ..analysis.condition import gain_condition as _core_gain_condition
except ImportError:  # pragma: no cover - depends on the core's progress
    _core_gain_condition = None


def gain_condition(sim: Any) -> list[dict[str, Any]]:
    """One dict per force axis: axis, K_p, required, satisfied, xi_max, terms."""
    if _core_gain_condition is not None:
        return list(_core_gain_condition(sim))
    return fallback_gain_condition(sim)


def fallback_gain_condition(sim: Any) -> list[dict[str, Any]]:
    out = []
    xi = float(sim.xi_true)  # 1/K_e of the current environment setting [m/N]
    g = sim.gains
    for j, k in enumerate(sim.force_axes):
        k_p = float(g["K_p"][k])
        lam = float(g["Lambda"][k]) if len(g["Lambda"]) > k else float(g["Lambda"][0])
        gamma_f = float(g["Gamma_F"][k])
        k_f = float(g["K_F"][j])
        a = (1.0 + xi * gamma_f) ** 2
        b = (xi * gamma_f) ** 2 * lam
        required = max(a, b) / k_f if k_f > 0 else math.inf
        out.append({
            "axis": sim.task_axes[k], "K_p": k_p, "required": required,
            "satisfied": bool(k_p > required), "xi_max": xi,
            "terms": {"(1 + Ξ̄Γ_F)²": a, "(Ξ̄Γ_F)²Λ": b, "K_F": k_f},
        })
    return out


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
