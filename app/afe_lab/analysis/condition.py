"""The gain condition (12) (= (25)) of Theorem 1: one bound, re-derived, beside the
printed one.

Per force axis, with x = Ξ̄ Γ_F (dimensionless: Ξ̄ [m/N] the largest compliance expected,
here 1/K_e of the configured environment; Γ_F [N/m]), the proof's own computation
((13)–(20) with the sign of (10) corrected, dF̂/dt = +Γ_F S_p) gives exactly

    V̇ = −SᵀK_V S − K_p ė² − Λ²K_p e² − K_F e_F² + (1 − x) ė e_F − xΛ e e_F

(e = e_pN, ė = ė_pN, e_F = F_dN − F̂_N; the position axes add only negative terms).
V̇ < 0 for every (ė, e, e_F) ≠ 0 iff the quadratic form
[[K_p, 0, −(1−x)/2], [0, Λ²K_p, xΛ/2], [−(1−x)/2, xΛ/2, K_F]] is positive definite, i.e.
iff its determinant is positive (Λ cancels):

    K_p > [(1 − x)² + x²] / (4 K_F)                                  (``required``)

— necessary and sufficient for that form, so the tightest bound this Lyapunov function
can give.  The printed (12) is kept beside it for comparison:

    K_p > max((1 + x)², x²Λ) / K_F                                  (``required_printed``)

It differs by the printed sign of (10) ((1 + x) for (1 − x)), the printed Λ for Λ² in
(20) (which leaves (x²Λ)/K_F in N/m where K_p is in N·s/m), one constant α for both
completed squares (a factor up to 2) and the cross terms of (21)'s Q, R doubled
(another factor 2).  For Simulation 1 (x = 33.3): 1.35e5 N·s/m re-derived, 6.94e5
printed, against K_p = 150 that works: the condition is sufficient, not necessary.

And it is a statement about the proof's idealised model only: done exactly (F not
constant in F̃̇ = Ḟ − dF̂/dt), V of (16) can increase along the true closed loop in
contact for every choice of gains (lessons *gain-condition* and *errata*;
tests/analysis/test_condition12.py measures it with the simulator).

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
#: ``required``/``satisfied``: the re-derived bound; ``required_derived``: the same
#: number (the key earlier readers know); ``required_printed``/``satisfied_printed``: (12)
#: as printed; ``terms``: the two terms of the re-derived bound.
SUMMARY_KEYS = ("axis", "K_p", "required", "required_derived", "satisfied", "xi_max",
                "Gamma_F", "Lambda", "K_F", "terms", "required_printed",
                "satisfied_printed")


def condition_12(K_p: float, Gamma_F: float, Lambda: float, K_F: float, xi_max: float
                 ) -> dict[str, Any]:
    """Condition (12) on one force axis: the re-derived bound, and the printed one.

    K_p [N·s/m], Gamma_F (Γ_F) [N/m], Lambda (Λ) [1/s], K_F [m/(N·s)]; xi_max (Ξ̄) the
    largest compliance expected [m/N] (NaN: no compliant environment, and every bound
    NaN).  Returns the inputs (as floats) and ``xg`` = Ξ̄Γ_F;

    * ``required`` = [(1 − Ξ̄Γ_F)² + (Ξ̄Γ_F)²] / (4 K_F) [N·s/m], the re-derived bound
      (see the module docstring), ``terms`` its two terms, ``satisfied`` = K_p > required;
      ``required_derived`` the same number;
    * ``required_printed`` = max((1 + Ξ̄Γ_F)², (Ξ̄Γ_F)²Λ) / K_F, (12) as printed,
      ``terms_printed`` the two arguments of its max, ``satisfied_printed``.

    Every bound is ∞ when K_F ≤ 0.
    """
    xg = xi_max * Gamma_F
    terms = {"(1 − Ξ̄Γ_F)²": (1.0 - xg) ** 2, "(Ξ̄Γ_F)²": xg * xg}
    terms_printed = {"(1 + Ξ̄Γ_F)²": (1.0 + xg) ** 2, "(Ξ̄Γ_F)²Λ": xg * xg * Lambda}
    if K_F > 0:
        required = sum(terms.values()) / (4.0 * K_F)
        printed = max(terms_printed.values()) / K_F
    else:
        required = printed = math.inf
    return {
        "K_p": float(K_p), "Gamma_F": float(Gamma_F), "Lambda": float(Lambda),
        "K_F": float(K_F), "xi_max": float(xi_max), "xg": float(xg),
        "terms": {name: float(v) for name, v in terms.items()},
        "required": float(required), "required_derived": float(required),
        "satisfied": bool(K_p > required),
        "terms_printed": {name: float(v) for name, v in terms_printed.items()},
        "required_printed": float(printed), "satisfied_printed": bool(K_p > printed),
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
