"""The paper's sufficient gain condition (12) (= (25)).

For each force axis i,
    K_p^i > max((1 + Ξ̄ Γ_F)², (Ξ̄ Γ_F)² Λ) / K_F,
with Ξ̄ the largest compliance expected (here 1/K_e of the configured environment).
Re-deriving (19)–(24) with the corrected sign of (10) gives (1 − Ξ̄Γ_F)² in place of
(1 + Ξ̄Γ_F)², and (24)'s H > 0 (K_F/2 > α²) carries a factor 2 that (25) drops:
K_p > 2 max((1 − Ξ̄Γ_F)², (Ξ̄Γ_F)² Λ) / K_F (``required_derived``).
The condition is sufficient, not necessary: the paper's own Simulation 1 gains violate
it by three orders of magnitude and are stable.
"""

from __future__ import annotations

import math
from typing import Any


def gain_condition(sim: Any) -> list[dict[str, Any]]:
    """The sufficient condition (12) for each force axis of a Simulation, with its terms.

    ``required`` is the printed bound on K_p; ``satisfied`` is K_p > required.
    ``required_derived`` is the bound re-derived with the corrected sign of (10) and the
    factor 2 of (24).
    """
    out = []
    env_kind = sim.scenario.get("environment.type")
    stiffness = float(sim.scenario.get("environment.stiffness"))
    xi_max = 1.0 / stiffness if env_kind in ("wall", "spring") else math.nan
    g = sim.gains
    for k, a in enumerate(sim.force_axes):
        kp, gf, lam, kf = g["K_p"][a], g["Gamma_F"][a], g["Lambda"][a], g["K_F"][k]
        xg = xi_max * gf
        terms = {"(1 + Ξ̄Γ_F)²": (1.0 + xg) ** 2, "(Ξ̄Γ_F)²Λ": xg * xg * lam}
        required = max(terms.values()) / kf if kf > 0 else math.inf
        derived = 2.0 * max((1.0 - xg) ** 2, xg * xg * lam) / kf if kf > 0 else math.inf
        out.append({
            "axis": sim.task_axes[a], "K_p": float(kp), "required": float(required),
            "required_derived": float(derived), "satisfied": bool(kp > required),
            "xi_max": float(xi_max), "Gamma_F": float(gf), "Lambda": float(lam),
            "K_F": float(kf), "terms": {k2: float(v) for k2, v in terms.items()},
        })
    return out

