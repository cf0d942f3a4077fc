"""The scenario schema: every key's type, default, unit, valid range and one-line
description (:data:`SCHEMA`), from which validation, the lab's controls and the
reference ``docs/scenario.md`` (``afe-lab schema``) are all derived.

Stable public keys: ``sim.duration``, ``sim.dt``, ``environment.stiffness``,
``environment.position``, ``gains.Lambda``, ``gains.K_V``, ``gains.K_p``,
``gains.Gamma_phi``, ``gains.Gamma_F``, ``gains.Gamma_Xi``, ``gains.K_F``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from .expressions import FUNCTIONS


@dataclass(frozen=True)
class Field:
    """A leaf of the schema: kind, default, range and description."""

    kind: str  # float int bool str choice gain floats axes strings table signals
    #            signal_list checks any (see validation._validate_leaf)
    default: Any
    doc: str
    unit: str = ""
    low: float | None = None  # inclusive lower bound
    low_open: bool = False  # True: value must be > low
    high: float | None = None
    choices: tuple[Any, ...] = ()
    nullable: bool = False


def F(default: Any, doc: str, unit: str = "", low: float | None = None, low_open: bool = False,
      high: float | None = None, nullable: bool = False) -> Field:
    """A float in [low, high] (``low_open``: > low)."""
    return Field("float", default, doc, unit, low, low_open, high, nullable=nullable)


def G(default: Any, doc: str, unit: str = "", low: float = 0.0, low_open: bool = True) -> Field:
    """A gain: one number, or a list of one per axis/joint/parameter (> 0 unless told)."""
    return Field("gain", default, doc, unit, low, low_open)


def C(default: Any, choices: Iterable[Any], doc: str) -> Field:
    """One of ``choices``."""
    return Field("choice", default, doc, choices=tuple(choices))


AXES = ("x", "y", "z")

#: the largest magnitude of any number without a range of its own: no physical quantity of
#: the lab comes near it, and a larger one (1e308) overflows the simulation to inf/NaN
MAGNITUDE_LIMIT = 1e9


SCHEMA: dict[str, Any] = {
    "title": Field("str", "", "Human-readable title."),
    "description": Field("str", "", "One-paragraph summary of what the scenario shows."),
    "robot": Field("str", "scara", "Robot name (a folder of robots/) or a path to a robot.toml."),
    "extends": Field("str", None, "Scenario this one starts from: a name or a TOML path.",
                     nullable=True),
    "sim": {
        "duration": F(20.0, "Simulated time.", "s", 0.0, True, 1e5),
        "dt": F(1e-3, "Fixed integration step (Runge–Kutta 4).", "s", 0.0, True, 0.05),
        "control": C("continuous", ("continuous", "sampled"),
                     "continuous: the controller is evaluated at every RK4 stage and its "
                     "adaptive states integrated with the plant (the paper's simulations); "
                     "sampled: the controller runs once per step, torque held (zero-order "
                     "hold), adaptive states updated by Euler, as on a real 1/dt Hz computer."),
        "log_every": Field("int", 1, "Log one trace row every N steps.", low=1, high=1000),
        "max_joint_speed": F(200.0, "Divergence: any |q̇| above this ends the run.", "rad/s",
                             0.0, True),
        "max_force": F(1e6, "Divergence: any |F| or |F̂| above this ends the run.", "N",
                       0.0, True),
    },
    "initial": {
        "tool_position": Field("floats", None, "Initial tool position p(0) per task axis "
                               "(inverse kinematics from robot home).", "m", nullable=True),
        "q": Field("floats", None, "Initial joint angles (overrides tool_position).", "rad",
                   nullable=True),
        "qd": Field("floats", None, "Initial joint velocities (default 0).", "rad/s",
                    nullable=True),
        "phi_hat": Field("table", {}, "Initial estimates φ̂(0) by parameter name (default: "
                         "the URDF's values)."),
        "force_hat": G(0.0, "Initial force estimate F̂(0) per task axis.", "N", -math.inf,
                       False),
        "xi_hat": G(0.0, "Initial compliance estimate Ξ̂(0) per force axis.", "m/N",
                    -math.inf, False),
    },
    "plant": {
        "phi": Field("table", {}, "True values of the adapted parameters by name (default: "
                     "the URDF's)."),
        "friction": {
            "viscous": G(0.0, "Joint friction B(q̇) of eq. (1), viscous part B_v per joint: "
                         "B_i = B_v,i q̇_i + B_c,i sgn(q̇_i) on the link side (0: none).",
                         "N·m·s/rad", 0.0, False),
            "coulomb": G(0.0, "Joint friction B(q̇) of eq. (1), Coulomb part B_c per joint "
                         "(sgn(0) = 0, no smoothing; 0: none).", "N·m", 0.0, False),
        },
    },
    "environment": {
        "type": C("wall", ("wall", "spring", "force", "none"),
                  "wall: unilateral spring (eq. 3); spring: bilateral spring on the tool; "
                  "force: prescribed force per axis (signals.applied); none: free space."),
        "axis": C("x", AXES, "Task axis normal to the wall / along the spring."),
        "position": F(0.8, "Wall position x_e / spring rest position.", "m"),
        "stiffness": F(1500.0, "Environment stiffness K_e.", "N/m", 0.0, True),
        "side": C(1, (1, -1), "+1: the wall occupies p_axis > position; −1: p_axis < position."),
        "friction": {
            "enabled": Field("bool", False, "Contact friction tangential to the wall."),
            "c0": F(1.0, "Coulomb part: F_t = sgn(v)(c0 + c1|v|).", "N", 0.0),
            "c1": F(2.0, "Viscous part.", "N·s/m", 0.0),
        },
    },
    "controller": {
        "reference": C("task", ("task", "joint"),
                       "task: q̇_r = J†(Λe_p + ṗ_d); joint: q̇_r = q̇_d + Λ(q_d − q) "
                       "(signals.joints)."),
        "force_axes": Field("axes", ["x"], "Force-controlled task axes N (the rest are T)."),
        "estimate_axes": Field("axes", ["x", "y"], "Task axes in which F̂ is estimated "
                               "(Remark 1)."),
        "force_estimate_sign": C(1, (1, 0, -1), "Keep sign·F̂_N ≥ 0 (Section 5); 0: free."),
        "force_update": C("derived", ("derived", "printed"),
                          "derived: dF̂/dt = +Γ_F S_p (from the proof); printed: −Γ_F S_p "
                          "(eq. 10 as printed: unstable)."),
        "velocity_filter": F(0.0, "First-order low-pass cut-off on measured q̇ (0: off).",
                             "rad/s", 0.0),
        "friction": {
            "model": C("none", ("none", "known", "adapted"),
                       "The joint friction B(q̇) in the controller's model (5): none; known "
                       "(B̂ = the coefficients below); adapted (the coefficients below are "
                       "φ̂(0) of 2n more adapted parameters viscous_i, coulomb_i, whose "
                       "regressor columns q̇_i, sgn(q̇_i) join Y in (7) and (9))."),
            "viscous": G(0.0, "The controller's B̂_v per joint: known value, or initial "
                         "estimate.", "N·m·s/rad", -math.inf, False),
            "coulomb": G(0.0, "The controller's B̂_c per joint: known value, or initial "
                         "estimate.", "N·m", -math.inf, False),
        },
    },
    "gains": {
        "Lambda": G(2.5, "Λ, per task axis (per joint with reference = joint).", "1/s"),
        "K_V": G(150.0, "K_V, per joint.", "N·m·s/rad"),
        "K_p": G(150.0, "K_p, per task axis.", "N·s/m"),
        "Gamma_phi": G(5.0, "Γ_φ, per adapted parameter (0: no adaptation).", "", 0.0, False),
        "Gamma_F": G(5e4, "Γ_F, per task axis.", "N/m"),
        "Gamma_Xi": G(7e-6, "Γ_Ξ, per force axis (0: no compliance adaptation).", "",
                      0.0, False),
        "K_F": G(4e-3, "K_F, per force axis.", "m/(N·s)", 0.0, False),
        "Gamma_friction": G(1.0, "Γ_φ of the adapted joint-friction coefficients "
                            "(controller.friction.model = adapted), per coefficient in the "
                            "order viscous_1…n, coulomb_1…n.", "", 0.0, False),
    },
    "signals": {
        "force": Field("signals", {}, "Desired force F_d per force axis: {x = {type = "
                       "\"sine\", offset = 10, amplitude = 5, omega = 3}} (unused on "
                       "position axes; default 0).", "N"),
        "position": Field("signals", {}, "Desired position p_d per position axis (unused on "
                          "force axes, whose p_d comes from eq. (8); default: hold p(0)).", "m"),
        "joints": Field("signal_list", [], "Desired joint angles q_d (reference = joint).",
                        "rad"),
        "applied": Field("signals", {}, "Force the robot exerts per axis (environment.type = "
                         "force).", "N"),
    },
    "disturbances": {
        "noise": {
            "enabled": Field("bool", False, "White noise on measured joint velocities."),
            "sigma": F(1e-3, "Standard deviation.", "rad/s", 0.0),
            "rate": F(1000.0, "Sample rate (each sample held for 1/rate); rate × sim.dt × "
                      "sim.log_every at most 1000.", "Hz", 0.0, True, 1e6),
            "seed": Field("int", 0, "Random seed (runs are deterministic).", low=0,
                          high=2**63 - 1),
        },
        "flexibility": {
            "enabled": Field("bool", False, "Joint flexibility, eq. (36) with consistent signs."),
            "stiffness": G(1e4, "Joint stiffness K_m, per joint.", "N·m/rad"),
            "damping": G(10.0, "Joint damping B_m, per joint.", "N·m·s/rad", 0.0, False),
            "motor_inertia": G(1.0, "Motor inertia I_m (reflected), per joint; K_V/I_m must "
                               "stay well below 2.8/dt for RK4.", "kg·m²"),
            "measured": C("motor", ("motor", "link"), "Which side the encoders measure."),
        },
    },
    "observers": {
        "momentum": {
            "enabled": Field("bool", False, "Generalised momentum observer (De Luca)."),
            "gain": G(200.0, "K_O, observer gain.", "1/s"),
            "model": C("estimate", ("estimate", "exact"),
                       "estimate: the observer uses φ̂(0); exact: the true parameters."),
        },
        "disturbance": {
            "enabled": Field("bool", False, "Disturbance observer on joint torques, mapped "
                             "through J⁻ᵀ."),
            "gain": G(200.0, "Observer bandwidth.", "1/s"),
            "model": C("estimate", ("estimate", "exact"), "As for the momentum observer."),
        },
    },
    "metrics": {
        "window": F(5.0, "Length of the final window for the RMS metrics.", "s", 0.0, True),
        "extra": Field("strings", [], "Extra metrics by name (analysis.registry."
                       "EXTRA_METRICS), e.g. afe_bandwidth."),
    },
    "checks": Field("checks", [], "Machine checks on the run: [[checks]] name, metric or "
                    "expr, reduce, t_from, t_to, max and/or min."),
    "lesson": Field("any", {}, "Lesson text and lab settings (see lessons/README.md)."),
}


PUBLIC_KEYS = (
    "sim.duration", "sim.dt", "environment.stiffness", "environment.position", "gains.Lambda",
    "gains.K_V", "gains.K_p", "gains.Gamma_phi", "gains.Gamma_F", "gains.Gamma_Xi", "gains.K_F",
)


CHECK_KEYS = {"name", "metric", "expr", "reduce", "t_from", "t_to", "max", "min", "description"}


def schema_defaults(schema: Mapping[str, Any]) -> dict[str, Any]:
    """The tree of every key's default."""
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        out[key] = schema_defaults(spec) if isinstance(spec, dict) else copy.deepcopy(spec.default)
    return out


def schema_field(key: str) -> Field:
    """The Field of a dotted key, or ConfigError listing the valid keys."""
    node: Any = SCHEMA
    parts = key.split(".")
    for i, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            prefix = ".".join(parts[:i])
            valid = sorted(node) if isinstance(node, dict) else []
            where = f" under {prefix!r}" if prefix else ""
            raise ConfigError(key, f"unknown key{where}; valid keys: {valid}")
        node = node[part]
        nested = node.kind in ("signals", "table", "any") if isinstance(node, Field) else False
        if nested and i < len(parts) - 1:
            return node
    if isinstance(node, dict):
        raise ConfigError(key, f"is a table; set one of its keys: {sorted(node)}")
    return node


def number_bounds(spec: Field) -> tuple[float, bool, float]:
    """``(low, low_open, high)`` of a number field: its own range, and
    ±:data:`MAGNITUDE_LIMIT` where it has none."""
    low = -MAGNITUDE_LIMIT if spec.low is None or spec.low == -math.inf else spec.low
    high = MAGNITUDE_LIMIT if spec.high is None else spec.high
    return low, spec.low_open and spec.low is not None, high


def range_text(spec: Field) -> str:
    """A number field's valid range as text (``> 0 and <= 0.05``)."""
    if spec.kind == "int":
        low = "" if spec.low is None else f">= {int(spec.low)}"
        high = "" if spec.high is None else f"<= {int(spec.high)}"
        return " and ".join(p for p in (low, high) if p) or "any integer"
    low, low_open, high = number_bounds(spec)
    return f"{'>' if low_open else '>='} {low:g} and <= {high:g}"


def schema_markdown() -> str:
    """The scenario reference, generated from :data:`SCHEMA`."""
    lines = [
        "# Scenario reference",
        "",
        "Generated from `afe_lab.config.schema.SCHEMA` by `afe-lab schema`; do not edit by hand.",
        "Every key can be set in a scenario TOML file or overridden with "
        "`--set KEY=VALUE` (TOML syntax for the value).",
        "Gains take a number (the same on every axis) or a list (one entry per axis/joint).",
        "",
        "| key | type | default | unit | range / choices | meaning |",
        "|---|---|---|---|---|---|",
    ]

    def walk(schema: Mapping[str, Any], prefix: str) -> None:
        for key, spec in schema.items():
            dotted = f"{prefix}{key}"
            if isinstance(spec, dict):
                walk(spec, dotted + ".")
                continue
            rng = ", ".join(map(str, spec.choices)) if spec.choices else (
                range_text(spec) if spec.kind in ("float", "gain", "int") else "")
            default = "—" if spec.default in (None, {}, []) else f"`{spec.default}`"
            doc = spec.doc.replace("|", "\\|")  # |q̇| must not end the table cell
            lines.append(f"| `{dotted}` | {spec.kind} | {default} | {spec.unit} | {rng} | "
                         f"{doc} |")

    walk(SCHEMA, "")
    lines += [
        "",
        "Signal tables: `{type = \"constant\", value}`, `{type = \"step\", offset, amplitude, "
        "t0, rise_time}`, `{type = \"sine\"|\"cosine\", offset, amplitude, omega, phase}`, "
        "`{type = \"square\", offset, amplitude, omega, sharpness}`, `{type = \"chirp\", "
        "offset, amplitude, omega_start, omega_end, duration}`; omega in rad/s.",
        "",
        "Every number without a range of its own lies between −1e9 and 1e9; a signal's fields "
        "too.",
        "",
        "Checks: `[[checks]]` with `name`, either `metric` (a key of summary.json's metrics) "
        "or `expr` (an expression over trace columns: + − * / **, numbers and "
        f"{' '.join(FUNCTIONS)}; at most 500 characters), `reduce` (rms, max, maxabs, mean, "
        "min, final; default rms), optional `t_from`/`t_to` [s], and `max` and/or `min`.",
    ]
    return "\n".join(lines) + "\n"

