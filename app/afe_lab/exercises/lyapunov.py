"""Checking the sign of the AFE update (10) against the Lyapunov function (16) on a run.

Along the closed loop (13), V̇ of (16) contains two terms in the force error
F̃ = F − F̂ (F constant, as the proof assumes):

    S_pᵀ F̃               (from ½ SᵀMS: the plant pushed by the unmodelled force)
    −(dF̂/dt)ᵀ Γ_F⁻¹ F̃     (from ½ F̃ᵀΓ_F⁻¹F̃: the estimator)

The proof needs them to cancel.  A controller cannot compute them (it does not know
F), but a run's trace logs the true F beside F̂: record S_p and dF̂/dt at each sample
in your controller, and :func:`afe_terms` computes both terms after the run.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np


def afe_terms(trace: Any, record: Iterable[Sequence[Any]], gamma_f: Any,
              task_axes: Sequence[str] = ("x", "y")) -> dict[str, np.ndarray]:
    """The two force terms of V̇ at each recorded sample.

    ``record`` holds ``(t, S_p, dF̂/dt)`` per sample (what the starter of exercise
    afe-update appends); ``gamma_f`` is Γ_F per task axis (``ctx.gains.Gamma_F``).
    Returns ``t``, ``plant`` = S_pᵀF̃, ``estimator`` = −(dF̂/dt)ᵀΓ_F⁻¹F̃, their ``sum``
    and ``contact`` (1 in contact), on the samples the trace has rows for.
    """
    rows = list(record)
    if not rows:
        raise ValueError("the record is empty: append (t, S_p, dF̂/dt) in your step()")
    t_rec = np.array([float(r[0]) for r in rows])
    s_p = np.array([np.asarray(r[1], dtype=float) for r in rows])
    rate = np.array([np.asarray(r[2], dtype=float) for r in rows])
    t = np.asarray(trace["t"])
    index = np.searchsorted(t, t_rec - 1e-9)
    keep = (index < len(t)) & (np.abs(t[np.minimum(index, len(t) - 1)] - t_rec) < 1e-9)
    index = index[keep]
    m = s_p.shape[1]
    axes = list(task_axes)[:m]
    f_true = np.column_stack([np.asarray(trace[f"f_{a}"])[index] for a in axes])
    f_hat = np.column_stack([np.asarray(trace[f"f_{a}_hat"])[index] for a in axes])
    f_err = f_true - f_hat
    plant = np.sum(s_p[keep] * f_err, axis=1)
    estimator = -np.sum(rate[keep] / np.asarray(gamma_f, dtype=float) * f_err, axis=1)
    return {"t": t_rec[keep], "plant": plant, "estimator": estimator,
            "sum": plant + estimator, "contact": np.asarray(trace["contact"])[index]}


def describe_terms(terms: dict[str, np.ndarray]) -> str:
    """A few lines: the mean of each term in contact, and whether they cancel."""
    c = terms["contact"] > 0.5
    if not np.any(c):
        return "the tool never touched the wall: no force, nothing to check"
    plant = float(np.mean(terms["plant"][c]))
    est = float(np.mean(terms["estimator"][c]))
    total = float(np.mean(np.abs(terms["sum"][c])))
    scale = float(np.mean(np.abs(terms["plant"][c]))) or 1.0
    verdict = ("they cancel: V̇ has no F̃ term, as the proof of Theorem 1 needs"
               if total < 1e-3 * scale else
               "they do NOT cancel: V̇ keeps a term in F̃ of no definite sign")
    return (f"in contact ({int(c.sum())} samples):\n"
            f"  mean S_pᵀF̃              = {plant:+.4g} N·m/s\n"
            f"  mean −(dF̂/dt)ᵀΓ_F⁻¹F̃    = {est:+.4g} N·m/s\n"
            f"  mean |sum|              = {total:.4g} N·m/s — {verdict}")
