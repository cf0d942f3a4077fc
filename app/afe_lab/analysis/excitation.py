"""The persistency-of-excitation condition (6) of the Lemma, measured along a run.

Theorem 1's proof ends at (23): once the tracking errors have converged,

    [Y(q, q̇, q̈)  Jᵀ(q)] [φ̃; F̃] → 0,

and φ̃, F̃ → 0 follow only if A(t) = [Y, Jᵀ] is persistently exciting, (6):

    α₁ I ≤ ∫_{t₀}^{t₀+T} Aᵀ(τ) A(τ) dτ ≤ α₂ I.

Here A has one column per adapted parameter (the regressor Y_φ of the adapted inertial
parameters and, when the joint friction is adapted, its columns q̇_i and sgn q̇_i) and
one per estimated task axis (the row of J, i.e. the column of Jᵀ), evaluated along the
measured motion: Y(q, q̇, q̇, q̈) with q̈ = dq̇/dt by central differences of the log — the
limit (23) takes, where q̇_r = q̇.  The Gram matrix Q(t) = ∫_{t−T}^{t} AᵀA dτ over a
sliding window T gives

* ``min_eig``: λ_min(Q)/T, the α₁ of (6) per second of window (its units mix those of
  the columns: N²·m²·…; comparable only within one set of adapted parameters);
* ``min_eig_normalized``: λ_min of Q with its columns scaled to unit length (the
  correlation matrix of the columns), between 0 (a combination of the unknowns makes no
  torque at all: (6) fails, that combination cannot be learned) and 1 (the columns are
  orthogonal over the window);
* ``weakest``: that combination, the eigenvector of the smallest eigenvalue (in the
  scaled coordinates), naming which unknowns are confused with which;
* ``instant_min_eig_normalized``: the same normalised λ_min of A(t)ᵀA(t) at each instant
  (a window shorter than anything moves), averaged over the window.  It is exactly 0
  when there are more unknowns than joint torques.  That matters because F̂ is not a
  constant parameter but an estimator with a memory of a few milliseconds (≈ 1/200 s
  here): over so short a window [Y, Jᵀ] with F̂ on every task axis (J square) has a
  null vector at every instant, and any model error can be explained by a phantom force
  — whatever the long window says (the proof's F̃̇ = −dF̂/dt assumes F constant).
  Remark 1: "when A(.) is a square matrix, then it satisfies (6) except in its singular
  points".

The ``excitation`` metric (``metrics.extra``) reports them over the final
``metrics.window`` seconds; :func:`excitation_indicator` over the newest rows of a
running Simulation (for the lab).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.scenario import scenario_robot
from ..trace import Trace


@dataclass
class Excitation:
    """(6) along a run: one entry per window end time ``t``."""

    t: np.ndarray
    """Window end times [s]."""
    min_eig: np.ndarray
    """λ_min(∫AᵀA dτ)/T over each window (mixed units)."""
    min_eig_normalized: np.ndarray
    """λ_min of the Gram matrix with unit-length columns, in [0, 1]."""
    weakest: np.ndarray
    """(len(t), k): the least excited combination of the unknowns (scaled coordinates)."""
    names: list[str]
    """The unknowns, one per column of A: adapted parameters, then ``F_<axis>``."""
    window_s: float
    """T [s]."""


def _normalized_min_eig(gram: np.ndarray) -> float:
    """λ_min of a Gram matrix with its columns scaled to unit length (0 if one is 0)."""
    d = np.sqrt(np.maximum(np.diag(gram), 0.0))
    if not len(d) or np.any(d <= 1e-300):
        return 0.0
    return float(max(np.linalg.eigvalsh(gram / np.outer(d, d))[0], 0.0))


def _normalized_min_eigs(grams: np.ndarray) -> np.ndarray:
    """:func:`_normalized_min_eig` of each of a stack of Gram matrices (r × k × k), in
    one LAPACK pass over the stack instead of r calls (the live indicator's hundred
    instants cost 5 ms one by one)."""
    r, k = grams.shape[0], grams.shape[-1]
    out = np.zeros(r)
    if r == 0 or k == 0:
        return out
    d = np.sqrt(np.maximum(np.diagonal(grams, axis1=1, axis2=2), 0.0))
    ok = ~np.any(d <= 1e-300, axis=1)
    if ok.any():
        dd = d[ok]
        lowest = np.linalg.eigvalsh(grams[ok] / (dd[:, :, None] * dd[:, None, :]))[:, 0]
        out[ok] = np.maximum(lowest, 0.0)
    return out


class _Robots(threading.local):
    """Each thread's models of recent scenarios' robots: the live indicator measures
    every student's newest window every 2 s, and loading a robot (its TOML, pinocchio's
    model) cost a quarter of it.  Keyed by the scenario object, which a lab replaces
    whenever a setting changes; a model is used by one thread only."""

    def __init__(self) -> None:
        self.by_scenario: dict[int, tuple[Any, Any, tuple[list[str], list[str], list[str]]]] = {}


_ROBOTS = _Robots()
_ROBOTS_KEPT = 64


def _robot_of(scenario: Any) -> tuple[Any, tuple[list[str], list[str], list[str]]]:
    """(a RobotModel of the scenario's robot, :func:`unknown_names`), this thread's."""
    from ..assembly import friction_parameter_names
    from ..model.robot import RobotModel

    cache = _ROBOTS.by_scenario
    hit = cache.get(id(scenario))
    if hit is not None and hit[0] is scenario:
        return hit[1], hit[2]
    definition = scenario_robot(scenario)
    model = RobotModel(definition)
    axes = list(definition.task_axes)
    est = scenario.get("controller.estimate_axes")
    est = axes if est == "all" else [a for a in axes if a in est]
    names = (list(model.adapted_names), friction_parameter_names(scenario, model.n), est)
    if len(cache) >= _ROBOTS_KEPT:
        cache.pop(next(iter(cache)))
    cache[id(scenario)] = (scenario, model, names)  # the scenario kept: its id stays its own
    return model, names


def unknown_names(scenario: Any) -> tuple[list[str], list[str], list[str]]:
    """(adapted inertial parameters, adapted friction coefficients, estimated task axes)
    of a scenario: the columns of A."""
    inertial, friction, est = _robot_of(scenario)[1]
    return list(inertial), list(friction), list(est)


def excitation_rows(trace: Trace | dict[str, np.ndarray], scenario: Any, stride: int = 1
                    ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(t, A per row (rows × n × k), the names of A's columns), every ``stride``-th row
    of the log, along the measured q, q̇ and q̈ = dq̇/dt."""
    from ..assembly import friction_columns
    from ..loop.friction import FRICTION_VISCOUS

    data = trace.as_dict() if isinstance(trace, Trace) else trace
    model, (inertial, friction, est) = _robot_of(scenario)
    axes = list(model.definition.task_axes)
    n = model.n
    t_all = data["t"]
    q = np.column_stack([data[f"q_{i}"] for i in range(1, n + 1)])
    qd = np.column_stack([data[f"qd_{i}"] for i in range(1, n + 1)])
    qdd = np.gradient(qd, t_all, axis=0) if len(t_all) > 2 else np.zeros_like(qd)
    keep = np.arange(0, len(t_all), max(int(stride), 1))
    cols = friction_columns(friction)
    rows = [axes.index(a) for a in est]
    k = len(inertial) + len(friction) + len(est)
    A = np.zeros((len(keep), n, k))
    for r, i in enumerate(keep):
        c = 0
        if inertial:
            _, y_phi = model.adapted_regressor(q[i], qd[i], qd[i], qdd[i])
            A[r, :, : len(inertial)] = y_phi
            c = len(inertial)
        for joint, kind in cols:
            v = qd[i, joint]
            A[r, joint, c] = v if kind == FRICTION_VISCOUS else float(np.sign(v))
            c += 1
        if rows:
            A[r, :, c:] = model.jacobian(q[i])[rows].T
    names = inertial + friction + [f"F_{a}" for a in est]
    return t_all[keep], A, names


def _gram_summary(gram: np.ndarray, length_s: float) -> tuple[float, float, np.ndarray]:
    """(λ_min/T, λ_min of the unit-column Gram, its eigenvector) of one window's Gram."""
    k = gram.shape[0]
    if k == 0 or length_s <= 0:
        return math.nan, math.nan, np.zeros(k)
    sym = 0.5 * (gram + gram.T)
    raw = float(np.linalg.eigvalsh(sym)[0]) / length_s
    d = np.sqrt(np.maximum(np.diag(sym), 0.0))
    if np.any(d <= 1e-300):  # a column never excited: nothing to learn about it
        weakest = (d <= 1e-300).astype(float)
        return max(raw, 0.0), 0.0, weakest / np.linalg.norm(weakest)
    w, v = np.linalg.eigh(sym / np.outer(d, d))
    weakest = v[:, 0] * np.sign(v[np.argmax(np.round(np.abs(v[:, 0]), 9)), 0])  # largest > 0
    return max(raw, 0.0), float(max(w[0], 0.0)), weakest


def excitation_along(trace: Trace, scenario: Any, window_s: float = 2.0,
                     step_s: float = 0.1, stride: int = 1) -> Excitation:
    """(6) over a window of ``window_s`` seconds sliding by ``step_s`` along the run
    (every ``stride``-th logged row enters the integrals)."""
    t, A, names = excitation_rows(trace, scenario, stride)
    k = len(names)
    empty = Excitation(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, k)), names,
                       window_s)
    if len(t) < 3 or k == 0:
        return empty
    # ∫AᵀA dτ by the trapezoidal rule, as a running sum
    ata = np.einsum("rni,rnj->rij", A, A)
    dt = np.diff(t)
    inc = 0.5 * (ata[1:] + ata[:-1]) * dt[:, None, None]
    cum = np.concatenate([np.zeros((1, k, k)), np.cumsum(inc, axis=0)])
    ends = np.arange(t[0] + window_s, t[-1] + 1e-9, step_s)
    if not len(ends):
        ends = np.array([t[-1]])
    out_t, raw, norm, weak = [], [], [], []
    for te in ends:
        i1 = int(np.searchsorted(t, te, side="right")) - 1
        i0 = int(np.searchsorted(t, te - window_s, side="left"))
        gram = cum[i1] - cum[i0]
        r, nrm, v = _gram_summary(gram, float(t[i1] - t[i0]))
        out_t.append(float(t[i1]))
        raw.append(r)
        norm.append(nrm)
        weak.append(v)
    return Excitation(np.array(out_t), np.array(raw), np.array(norm), np.array(weak), names,
                      window_s)


def excitation_over(trace: Trace | dict[str, np.ndarray], scenario: Any,
                    t_from: float, t_to: float, stride: int = 1) -> dict[str, Any]:
    """(6) over one window [t_from, t_to]: ``min_eig`` (λ_min/T), ``min_eig_normalized``,
    ``weakest`` ({unknown: weight} of the least excited combination), ``window_s``."""
    data = trace.as_dict() if isinstance(trace, Trace) else trace
    keep = (data["t"] >= t_from - 1e-12) & (data["t"] <= t_to + 1e-12)
    part = {c: v[keep] for c, v in data.items()}
    t, A, names = excitation_rows(part, scenario, stride)
    if len(t) < 2 or not names:
        return {"min_eig": math.nan, "min_eig_normalized": math.nan,
                "instant_min_eig_normalized": math.nan, "weakest": {}, "window_s": 0.0,
                "names": names}
    ata = np.einsum("rni,rnj->rij", A, A)
    gram = np.tensordot(0.5 * np.diff(t), ata[1:] + ata[:-1], axes=(0, 0))
    raw, norm, v = _gram_summary(gram, float(t[-1] - t[0]))
    instant = float(np.mean(_normalized_min_eigs(0.5 * (ata + np.swapaxes(ata, 1, 2)))))
    return {"min_eig": raw, "min_eig_normalized": norm,
            "instant_min_eig_normalized": instant,
            "weakest": {name: float(w) for name, w in zip(names, v, strict=True)},
            "window_s": float(t[-1] - t[0]), "names": names}


def excitation_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``excitation``: (6) over the final ``metrics.window`` seconds —
    ``pe_min_eig`` (λ_min(∫AᵀA)/T), ``pe_min_eig_normalized`` (in [0, 1]),
    ``pe_instant_min_eig_normalized`` (the same at each instant, averaged) and
    ``pe_weight_<unknown>`` (the least excited combination).  NaN without a scenario."""
    nan = math.nan
    if scenario is None or not len(trace):
        return {"pe_min_eig": nan, "pe_min_eig_normalized": nan,
                "pe_instant_min_eig_normalized": nan}
    t = trace.as_dict()["t"]
    window = float(scenario.get("metrics.window"))
    res = excitation_over(trace, scenario, float(t[-1]) - window, float(t[-1]))
    out = {"pe_min_eig": res["min_eig"], "pe_min_eig_normalized": res["min_eig_normalized"],
           "pe_instant_min_eig_normalized": res["instant_min_eig_normalized"]}
    for name, w in res["weakest"].items():
        out[f"pe_weight_{name}"] = w
    return out


def excitation_indicator(sim: Any, window_s: float = 2.0, stride: int = 5) -> dict[str, Any]:
    """(6) over the newest ``window_s`` seconds of a running Simulation's trace, every
    ``stride``-th row (the lab's live indicator): :func:`excitation_over`'s dict, plus
    ``t`` (the window's end).  NaN entries before the first two rows."""
    trace = sim.trace
    if len(trace) < 3:
        return {"min_eig": math.nan, "min_eig_normalized": math.nan,
                "instant_min_eig_normalized": math.nan, "weakest": {}, "window_s": 0.0,
                "t": float(sim.t), "names": []}
    data = trace.as_dict()
    t_end = float(data["t"][-1])
    res = excitation_over(data, sim.scenario, t_end - window_s, t_end, stride)
    res["t"] = t_end
    return res
