"""The paper's sufficient gain condition (12) (= (25)), written once.

For each force axis i the paper prints

    K_p^i > max((1 + Ξ̄ Γ_F)², (Ξ̄ Γ_F)² Λ) / K_F          (``required``),

with Ξ̄ the largest compliance expected (here 1/K_e of the configured environment).
Two re-derived forms are reported beside it:

* ``required_derived``: (19)–(24) with the corrected sign of (10) give (1 − Ξ̄Γ_F)² in
  place of (1 + Ξ̄Γ_F)², and (24)'s H > 0 (K_F/2 > α²) carries a factor 2 that (25)
  drops: K_p > 2 max((1 − Ξ̄Γ_F)², (Ξ̄Γ_F)² Λ) / K_F;
* ``required_corrected``: re-derived from (17)–(24) — the sign of (10), Λ² for Λ in
  (20), and the factor 2 of H = K_F − 2α²: K_p > 2 max((1 − Ξ̄Γ_F)², (Ξ̄Γ_F)²) / K_F.

The condition is sufficient, not necessary: the paper's own Simulation 1 gains violate
it by three orders of magnitude and are stable.

:func:`condition_12` is the formula, a pure function of numbers; :func:`gain_condition`
evaluates it for a :class:`~afe_lab.simulation.Simulation` (summary.json, the sweep's
``cond12_*`` columns, the lab's indicator) and :func:`scenario_gain_condition` for a
scenario and the axes of its trace (the ``gain_condition`` metric).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..config.gains import expand

#: The keys of one axis in summary.json's ``gain_condition`` list, in order.
SUMMARY_KEYS = ("axis", "K_p", "required", "required_derived", "satisfied", "xi_max",
                "Gamma_F", "Lambda", "K_F", "terms")


def condition_12(K_p: float, Gamma_F: float, Lambda: float, K_F: float, xi_max: float
                 ) -> dict[str, Any]:
    """Condition (12) on one force axis, with its terms.

    K_p [N·s/m], Gamma_F (Γ_F) [N/m], Lambda (Λ) [1/s], K_F [m/(N·s)]; xi_max (Ξ̄) the
    largest compliance expected [m/N] (NaN: no compliant environment, and every bound
    NaN).  Returns the inputs (as floats), ``terms`` (the two arguments of the printed
    max), the three bounds on K_p — ``required`` (printed (12)), ``required_derived``
    and ``required_corrected`` (see the module docstring; ∞ when K_F ≤ 0) — and
    ``satisfied`` = K_p > required.
    """
    xg = xi_max * Gamma_F
    terms = {"(1 + Ξ̄Γ_F)²": (1.0 + xg) ** 2, "(Ξ̄Γ_F)²Λ": xg * xg * Lambda}
    if K_F > 0:
        required = max(terms.values()) / K_F
        derived = 2.0 * max((1.0 - xg) ** 2, xg * xg * Lambda) / K_F
        corrected = 2.0 * max((1.0 - xg) ** 2, xg * xg) / K_F
    else:
        required = derived = corrected = math.inf
    return {
        "K_p": float(K_p), "Gamma_F": float(Gamma_F), "Lambda": float(Lambda),
        "K_F": float(K_F), "xi_max": float(xi_max),
        "terms": {name: float(v) for name, v in terms.items()},
        "required": float(required), "required_derived": float(derived),
        "required_corrected": float(corrected), "satisfied": bool(K_p > required),
    }


def largest_compliance(scenario: Any) -> float:
    """Ξ̄ of (12) [m/N]: 1/K_e of a wall or spring environment, NaN for any other."""
    kind = scenario.get("environment.type")
    stiffness = float(scenario.get("environment.stiffness"))
    return 1.0 / stiffness if kind in ("wall", "spring") else math.nan


def axis_conditions(gains: Mapping[str, np.ndarray], task_axes: Sequence[str],
                    force_axes: Sequence[int], xi_max: float) -> list[dict[str, Any]]:
    """:func:`condition_12` for each force axis (``axis`` its name), from expanded gains:
    K_p, Gamma_F, Lambda per task axis, K_F per force axis (in ``force_axes`` order)."""
    out = []
    for k, a in enumerate(force_axes):
        cond = condition_12(gains["K_p"][a], gains["Gamma_F"][a], gains["Lambda"][a],
                            gains["K_F"][k], xi_max)
        out.append({"axis": task_axes[a], **cond})
    return out


def gain_condition(sim: Any) -> list[dict[str, Any]]:
    """Condition (12) for each force axis of a Simulation: summary.json's
    ``gain_condition`` rows (:data:`SUMMARY_KEYS`), from the gains the simulation runs
    with and Ξ̄ of its scenario."""
    rows = axis_conditions(sim.gains, sim.task_axes, sim.force_axes,
                           largest_compliance(sim.scenario))
    return [{key: row[key] for key in SUMMARY_KEYS} for row in rows]


def scenario_gain_condition(scenario: Any, task_axes: Sequence[str],
                            force_axes: Sequence[int]) -> list[dict[str, Any]]:
    """:func:`axis_conditions` (every term) for a scenario's gains, expanded with
    :func:`afe_lab.config.gains.expand` to ``task_axes`` and ``force_axes`` (indices into
    ``task_axes``)."""
    g = scenario.get("gains")
    m, n_n = len(task_axes), len(force_axes)
    gains = {key: expand(g[key], m, f"gains.{key}") for key in ("K_p", "Gamma_F", "Lambda")}
    gains["K_F"] = expand(g["K_F"], n_n, "gains.K_F")
    return axis_conditions(gains, task_axes, force_axes, largest_compliance(scenario))
