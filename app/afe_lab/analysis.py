"""What a run shows: metrics, machine checks and the paper's gain condition (12).

Metrics are computed from a :class:`~afe_lab.trace.Trace` alone (the same numbers a
reader gets from ``trace.csv``), over the final ``metrics.window`` seconds:

* ``force_rms_error`` / ``force_max_error``: F − F_d on the force-controlled axes [N];
* ``estimate_rms_error`` / ``estimate_max_error``: F̂ − F on the force-controlled axes
  (on every estimated axis when there is no force loop) [N];
* ``estimate_rms_error_<a>``, ``force_rms_error_<a>``, ``position_rms_error_<a>`` per axis;
* ``position_rms_error`` / ``position_max_error``: p − p_d on the position axes [m];
* ``xi_rel_error_final``: |Ξ̂ − Ξ| / Ξ at the end; ``phi_<k>_final``, ``phi_<k>_rel_error``;
* ``peak_torque_<i>`` [N·m] over the whole run.

Lessons add metrics by name (``metrics.extra``) from :data:`EXTRA_METRICS`.

Checks (``[[checks]]`` in a scenario): a metric, or an expression over trace columns
(``abs(f_x - f_x_des)``; + − * / ** abs sqrt minimum maximum), reduced over a time
window (rms | max | maxabs | mean | min | final), compared with ``max`` and/or ``min``.

Condition (12) (= (25)): for each force axis i,
    K_p^i > max((1 + Ξ̄ Γ_F)², (Ξ̄ Γ_F)² Λ) / K_F,
with Ξ̄ the largest compliance expected (here 1/K_e of the configured environment).
Re-deriving (19)–(24) with the corrected sign of (10) gives (1 − Ξ̄Γ_F)² in place of
(1 + Ξ̄Γ_F)², and (24)'s H > 0 (K_F/2 > α²) carries a factor 2 that (25) drops:
K_p > 2 max((1 − Ξ̄Γ_F)², (Ξ̄Γ_F)² Λ) / K_F (``required_derived``).
The condition is sufficient, not necessary: the paper's own Simulation 1 gains violate
it by three orders of magnitude and are stable.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from .trace import Trace

EXTRA_METRICS: dict[str, Callable[[Trace, Any], dict[str, float]]] = {}

_FUNCTIONS: dict[str, Callable[..., Any]] = {
    "abs": np.abs, "sqrt": np.sqrt, "minimum": np.minimum, "maximum": np.maximum,
    "sign": np.sign, "exp": np.exp, "log": np.log, "sin": np.sin, "cos": np.cos,
}
_BINOPS = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
           ast.Div: np.divide, ast.Pow: np.power}
_ALLOWED_NODES = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Name, ast.Constant, ast.Load,
                  ast.USub, ast.UAdd, ast.Call, *_BINOPS)


def parse_expression(text: str) -> ast.Expression:
    """Parse a check expression; ValueError for anything but arithmetic on names."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"not an expression: {text!r} ({exc.msg})") from None
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
                raise ValueError(f"unknown function in {text!r}; allowed: {sorted(_FUNCTIONS)}")
        elif not isinstance(node, _ALLOWED_NODES):
            raise ValueError(f"{type(node).__name__} is not allowed in {text!r}")
    return tree


def evaluate_expression(text: str, columns: dict[str, np.ndarray]) -> np.ndarray:
    """The value of a check expression over trace columns (numpy arrays)."""
    tree = parse_expression(text)

    def ev(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            if not isinstance(node.value, int | float) or isinstance(node.value, bool):
                raise ValueError(f"only numbers are allowed, got {node.value!r}")
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id not in columns:
                raise ValueError(f"no trace column {node.id!r}; columns: {sorted(columns)}")
            return columns[node.id]
        if isinstance(node, ast.UnaryOp):
            value = ev(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.BinOp):
            return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.Call):
            return _FUNCTIONS[node.func.id](*[ev(a) for a in node.args])  # type: ignore[union-attr]
        raise ValueError(f"cannot evaluate {ast.dump(node)}")  # pragma: no cover

    with np.errstate(all="ignore"):
        return np.asarray(ev(tree), dtype=float) * np.ones(len(columns["t"]))


def _reduce(values: np.ndarray, how: str) -> float:
    if values.size == 0:
        return math.nan
    if how == "rms":
        return float(np.sqrt(np.mean(values**2)))
    if how == "max":
        return float(np.max(values))
    if how == "maxabs":
        return float(np.max(np.abs(values)))
    if how == "min":
        return float(np.min(values))
    if how == "mean":
        return float(np.mean(values))
    if how == "final":
        return float(values[-1])
    raise ValueError(f"unknown reduction {how!r}")


def _axes(trace: Trace) -> tuple[list[str], list[str], list[str]]:
    """(task axes, force axes, adapted parameter names) from the column names."""
    task = [c for c in ("x", "y", "z") if c in trace and f"{c}_des" in trace]
    force = [a for a in task if f"f_{a}_des" in trace]
    phis = [c[4:-4] for c in trace.columns if c.startswith("phi_") and c.endswith("_hat")]
    return task, force, phis


def compute_metrics(trace: Trace, window: float = 5.0, extra: list[str] | None = None,
                    scenario: Any = None) -> dict[str, float]:
    """The standard metrics of a run over its last ``window`` seconds (see module doc)."""
    out: dict[str, float] = {}
    if not len(trace):
        return out
    data = trace.as_dict()
    t = data["t"]
    tail = t >= t[-1] - window - 1e-12
    task, force, phis = _axes(trace)
    est_axes = force or [a for a in task if np.any(data[f"f_{a}_hat"] != 0.0)]

    def rms(v: np.ndarray) -> float:
        return float(np.sqrt(np.mean(v[tail] ** 2)))

    def mx(v: np.ndarray) -> float:
        return float(np.max(np.abs(v[tail])))

    if force:
        errs = [data[f"f_{a}"] - data[f"f_{a}_des"] for a in force]
        for a, e in zip(force, errs, strict=True):
            out[f"force_rms_error_{a}"] = rms(e)
        out["force_rms_error"] = float(np.sqrt(np.mean([rms(e) ** 2 for e in errs])))
        out["force_max_error"] = max(mx(e) for e in errs)
    if est_axes:
        errs = [data[f"f_{a}_hat"] - data[f"f_{a}"] for a in est_axes]
        out["estimate_rms_error"] = float(np.sqrt(np.mean([rms(e) ** 2 for e in errs])))
        out["estimate_max_error"] = max(mx(e) for e in errs)
    for a in task:
        if np.any(data[f"f_{a}_hat"] != 0.0) or a in force:
            out[f"estimate_rms_error_{a}"] = rms(data[f"f_{a}_hat"] - data[f"f_{a}"])
    pos = [a for a in task if a not in force]
    if pos:
        errs = [data[a] - data[f"{a}_des"] for a in pos]
        for a, e in zip(pos, errs, strict=True):
            out[f"position_rms_error_{a}"] = rms(e)
        out["position_rms_error"] = float(np.sqrt(np.mean([rms(e) ** 2 for e in errs])))
        out["position_max_error"] = max(mx(e) for e in errs)
    for a in force:
        xi_true = data[f"xi_{a}_true"][-1]
        if xi_true > 0:
            out[f"xi_{a}_final"] = float(data[f"xi_{a}_hat"][-1])
            out["xi_rel_error_final"] = float(abs(data[f"xi_{a}_hat"][-1] - xi_true) / xi_true)
    for k in phis:
        hat, true = data[f"phi_{k}_hat"][-1], data[f"phi_{k}_true"][-1]
        out[f"phi_{k}_final"] = float(hat)
        if true != 0:
            out[f"phi_{k}_rel_error"] = float(abs(hat - true) / abs(true))
    i = 1
    while f"tau_{i}" in trace:
        out[f"peak_torque_{i}"] = float(np.max(np.abs(data[f"tau_{i}"])))
        i += 1
    out["contact_fraction"] = float(np.mean(data["contact"][tail])) if "contact" in data else 0.0
    if extra:
        from . import lessons as _lessons  # noqa: F401  (registers the lesson metrics)
    for name in extra or []:
        if name not in EXTRA_METRICS:
            from .errors import ConfigError

            raise ConfigError("metrics.extra", f"unknown metric {name!r}; known: "
                              f"{sorted(EXTRA_METRICS)}")
        out.update(EXTRA_METRICS[name](trace, scenario))
    return out


def evaluate_checks(checks: list[dict[str, Any]], trace: Trace,
                    metrics: dict[str, float]) -> list[dict[str, Any]]:
    """[{name, passed, value, limit, ...}] for each check of a scenario."""
    results = []
    columns = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    for check in checks:
        how = check.get("reduce", "rms")
        if "metric" in check:
            name = check["metric"]
            value = metrics.get(name, math.nan)
        else:
            try:
                values = evaluate_expression(check["expr"], columns)
            except ValueError as exc:
                results.append({"name": check["name"], "passed": False, "value": None,
                                 "limit": None, "error": str(exc)})
                continue
            t = columns["t"]
            keep = np.ones(len(t), dtype=bool)
            if "t_from" in check:
                keep &= t >= float(check["t_from"]) - 1e-12
            if "t_to" in check:
                keep &= t <= float(check["t_to"]) + 1e-12
            value = _reduce(values[keep], how)
        passed = math.isfinite(value)
        limit: dict[str, float] = {}
        if "max" in check:
            limit["max"] = float(check["max"])
            passed = passed and value <= float(check["max"])
        if "min" in check:
            limit["min"] = float(check["min"])
            passed = passed and value >= float(check["min"])
        results.append({
            "name": check["name"], "passed": bool(passed),
            "value": value if math.isfinite(value) else None,
            "limit": limit.get("max", limit.get("min")) if len(limit) == 1 else limit,
            "description": check.get("description", ""),
        })
    return results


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


def summarize(sim: Any, trace: Trace) -> dict[str, Any]:
    """summary.json: status, t_end, robot, message, metrics, checks, condition (12)."""
    scenario = sim.scenario
    window = float(scenario.get("metrics.window"))
    extra = list(scenario.get("metrics.extra"))
    metrics = compute_metrics(trace, window, extra, scenario)
    for i, peak in enumerate(sim.peak_torque, start=1):
        metrics[f"peak_torque_{i}"] = float(peak)
    checks = evaluate_checks(scenario.checks, trace, metrics)
    return {
        "scenario": scenario.name,
        "status": sim.state.status,
        "t_end": round(float(sim.t), 9),
        "robot": sim.definition.name,
        "message": sim.state.message,
        "metrics": {k: (v if math.isfinite(v) else None) for k, v in metrics.items()},
        "checks": checks,
        "gain_condition": gain_condition(sim),
    }
