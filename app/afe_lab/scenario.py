"""Scenarios: one typed configuration tree, loaded from TOML, overridable with dotted keys.

A scenario is a TOML file (a lesson's ``lesson.toml`` is one).  Every key has a type,
a default, a valid range and a one-line description in :data:`SCHEMA`; the reference
``docs/scenario.md`` is generated from it (``afe-lab schema``).  Loading merges, in
order: the defaults, the file named by ``extends`` (recursively), the file itself, and
``--set KEY=VALUE`` overrides; then validates everything.  A bad value is reported as a
:class:`~afe_lab.errors.ConfigError` naming the dotted key and the file.

Stable public keys: ``sim.duration``, ``sim.dt``, ``environment.stiffness``,
``environment.position``, ``gains.Lambda``, ``gains.K_V``, ``gains.K_p``,
``gains.Gamma_phi``, ``gains.Gamma_F``, ``gains.Gamma_Xi``, ``gains.K_F``.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from .errors import ConfigError
from .resources import lessons_dir
from .signals import SIGNAL_TYPES, signal_from_dict

# --------------------------------------------------------------------- schema


@dataclass(frozen=True)
class Field:
    """A leaf of the schema: kind, default, range and description."""

    kind: str  # float | int | bool | str | choice | gain | floats | axes | table | signal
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
    return Field("float", default, doc, unit, low, low_open, high, nullable=nullable)


def G(default: Any, doc: str, unit: str = "", low: float = 0.0, low_open: bool = True) -> Field:
    return Field("gain", default, doc, unit, low, low_open)


def C(default: Any, choices: Iterable[Any], doc: str) -> Field:
    return Field("choice", default, doc, choices=tuple(choices))


AXES = ("x", "y", "z")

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
        "log_every": Field("int", 1, "Log one trace row every N steps.", low=1),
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
            "rate": F(1000.0, "Sample rate (each sample held for 1/rate).", "Hz", 0.0, True),
            "seed": Field("int", 0, "Random seed (runs are deterministic)."),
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
        "extra": Field("strings", [], "Extra metrics by name (analysis.EXTRA_METRICS), e.g. "
                       "afe_bandwidth."),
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


def _defaults(schema: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        out[key] = _defaults(spec) if isinstance(spec, dict) else copy.deepcopy(spec.default)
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


# ------------------------------------------------------------------ validation


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _check_number(value: Any, spec: Field, key: str, file: str | None) -> float:
    if not _is_number(value):
        raise ConfigError(key, f"must be a number, got {value!r}", file)
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(key, f"must be a finite number, got {value!r}", file)
    rng = _range_text(spec)
    if spec.low is not None and (v < spec.low or (spec.low_open and v == spec.low)):
        raise ConfigError(key, f"must be {rng}, got {value!r}", file)
    if spec.high is not None and v > spec.high:
        raise ConfigError(key, f"must be {rng}, got {value!r}", file)
    return v


def _range_text(spec: Field) -> str:
    parts = []
    if spec.low is not None and spec.low != -math.inf:
        parts.append(f"{'>' if spec.low_open else '>='} {spec.low:g}")
    if spec.high is not None:
        parts.append(f"<= {spec.high:g}")
    return " and ".join(parts) if parts else "any finite number"


def _validate_leaf(value: Any, spec: Field, key: str, file: str | None) -> Any:
    if value is None:
        if spec.nullable or spec.default is None:
            return None
        raise ConfigError(key, "must not be empty", file)
    kind = spec.kind
    if kind == "float":
        return _check_number(value, spec, key, file)
    if kind == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(key, f"must be an integer, got {value!r}", file)
        if spec.low is not None and value < spec.low:
            raise ConfigError(key, f"must be >= {spec.low:g}, got {value!r}", file)
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {value!r}", file)
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, got {value!r}", file)
        return value
    if kind == "choice":
        if value not in spec.choices or isinstance(value, bool):
            raise ConfigError(key, f"must be one of {list(spec.choices)}, got {value!r}", file)
        return value
    if kind == "gain":
        if isinstance(value, list):
            if not value:
                raise ConfigError(key, "must not be an empty list", file)
            return [_check_number(v, spec, f"{key}[{i}]", file) for i, v in enumerate(value)]
        return _check_number(value, spec, key, file)
    if kind == "floats":
        if not isinstance(value, list) or not value:
            raise ConfigError(key, f"must be a list of numbers, got {value!r}", file)
        return [_check_number(v, spec, f"{key}[{i}]", file) for i, v in enumerate(value)]
    if kind == "axes":
        if value == "all":
            return "all"
        if not isinstance(value, list) or any(a not in AXES for a in value):
            raise ConfigError(key, f"must be a list of axes from {list(AXES)} or \"all\", "
                              f"got {value!r}", file)
        if len(set(value)) != len(value):
            raise ConfigError(key, f"repeated axis in {value!r}", file)
        return list(value)
    if kind == "table":
        if not isinstance(value, dict):
            raise ConfigError(key, f"must be a table name = number, got {value!r}", file)
        return {k: _check_number(v, F(0, ""), f"{key}.{k}", file) for k, v in value.items()}
    if kind == "signals":
        if not isinstance(value, dict):
            raise ConfigError(key, f"must be a table axis = {{type = ...}}, got {value!r}", file)
        out = {}
        for axis, sig in value.items():
            if axis not in AXES:
                raise ConfigError(f"{key}.{axis}", f"unknown axis; valid: {list(AXES)}", file)
            out[axis] = _validate_signal(sig, f"{key}.{axis}", file)
        return out
    if kind == "signal_list":
        if not isinstance(value, list):
            raise ConfigError(key, f"must be an array of signal tables, got {value!r}", file)
        return [_validate_signal(s, f"{key}[{i}]", file) for i, s in enumerate(value)]
    if kind == "checks":
        return _validate_checks(value, key, file)
    if kind == "strings":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(key, f"must be a list of strings, got {value!r}", file)
        return list(value)
    if kind == "any":
        return value
    raise AssertionError(f"unknown schema kind {kind}")  # pragma: no cover - schema bug


def _validate_signal(spec: Any, key: str, file: str | None) -> dict[str, Any]:
    if not isinstance(spec, dict):
        raise ConfigError(key, f"must be a signal table {{type = ...}}; types: "
                          f"{sorted(SIGNAL_TYPES)}", file)
    try:
        return signal_from_dict(spec, where=key).to_dict()
    except ValueError as exc:
        text = str(exc)
        sub = text[len(key):].lstrip(".: ") if text.startswith(key) else text
        subkey, _, problem = sub.partition(": ")
        if problem:
            raise ConfigError(f"{key}.{subkey}" if subkey else key, problem, file) from None
        raise ConfigError(key, text, file) from None


def _validate_checks(value: Any, key: str, file: str | None) -> list[dict[str, Any]]:
    if not isinstance(value, list):
        raise ConfigError(key, "must be an array of tables [[checks]]", file)
    out = []
    for i, check in enumerate(value):
        k = f"{key}[{i}]"
        if not isinstance(check, dict):
            raise ConfigError(k, "must be a table", file)
        for name in check:
            if name not in CHECK_KEYS:
                raise ConfigError(f"{k}.{name}", f"unknown key; valid: {sorted(CHECK_KEYS)}", file)
        if not isinstance(check.get("name"), str) or not check["name"]:
            raise ConfigError(f"{k}.name", "missing or not a string", file)
        if ("metric" in check) == ("expr" in check):
            raise ConfigError(k, "give exactly one of 'metric' or 'expr'", file)
        if "max" not in check and "min" not in check:
            raise ConfigError(k, "give 'max' and/or 'min'", file)
        for bound in ("max", "min", "t_from", "t_to"):
            if bound in check:
                _check_number(check[bound], F(0, ""), f"{k}.{bound}", file)
        if check.get("reduce", "rms") not in ("rms", "max", "mean", "final", "min", "maxabs"):
            raise ConfigError(f"{k}.reduce", "must be one of rms, max, maxabs, mean, min, "
                              f"final; got {check['reduce']!r}", file)
        if "expr" in check:
            from .analysis import parse_expression  # local: analysis imports this module

            try:
                parse_expression(str(check["expr"]))
            except ValueError as exc:
                raise ConfigError(f"{k}.expr", str(exc), file) from None
        out.append(dict(check))
    return out


def validate(data: Mapping[str, Any], file: str | None = None,
             schema: Mapping[str, Any] = SCHEMA, prefix: str = "") -> dict[str, Any]:
    """Check every key of ``data`` against the schema; return the validated tree."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if key not in schema:
            raise ConfigError(dotted, f"unknown key; valid keys: {sorted(schema)}", file)
        spec = schema[key]
        if isinstance(spec, dict):
            if not isinstance(value, dict):
                raise ConfigError(dotted, f"must be a table, got {value!r}", file)
            out[key] = validate(value, file, spec, dotted + ".")
        else:
            out[key] = _validate_leaf(value, spec, dotted, file)
    return out


# --------------------------------------------------------------------- merging


def deep_merge(base: dict[str, Any], top: Mapping[str, Any], path: str = "") -> dict[str, Any]:
    """``top`` over ``base``; tables merge key by key, everything else is replaced.

    A signal table (``signals.<group>.<axis>``) is replaced whole: a sine that extends a
    step must not inherit the step's ``t0``.
    """
    out = copy.deepcopy(base)
    for key, value in top.items():
        dotted = f"{path}{key}"
        is_signal = dotted.startswith("signals.") and dotted.count(".") >= 2
        if isinstance(value, dict) and isinstance(out.get(key), dict) and not is_signal:
            out[key] = deep_merge(out[key], value, dotted + ".")
        else:
            out[key] = copy.deepcopy(value)
    return out


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (``1e-3``, ``[1, 2]``, ``true``, ``"sine"``,
    ``{type = "step"}``), or a bare word taken as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    schema_field(key)  # unknown keys are refused before anything changes
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(key, f"{part!r} is not a table")
    node[parts[-1]] = value


def get_dotted(data: Mapping[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        node = node[part]
    return node


# -------------------------------------------------------------------- loading


@dataclass
class Scenario:
    """A validated scenario: ``data`` is the full tree with every default filled in."""

    name: str
    data: dict[str, Any]
    source: str | None = None

    def get(self, key: str) -> Any:
        return get_dotted(self.data, key)

    def with_overrides(self, overrides: Mapping[str, Any] | Iterable[str]) -> Scenario:
        """A copy with dotted-key overrides ({"gains.K_F": 0.01} or ["gains.K_F=0.01"])."""
        raw = copy.deepcopy(self.data)
        apply_overrides(raw, overrides)
        return Scenario(self.name, validate(raw, None), self.source)

    def to_toml(self) -> str:
        """The whole tree as TOML (loads back to the same scenario)."""
        data = {k: v for k, v in self.data.items() if v is not None and k != "extends"}
        return tomli_w.dumps(_strip_none(data))

    @property
    def checks(self) -> list[dict[str, Any]]:
        return list(self.data.get("checks", []))


def _strip_none(tree: Any) -> Any:
    if isinstance(tree, dict):
        return {k: _strip_none(v) for k, v in tree.items() if v is not None}
    if isinstance(tree, list):
        return [_strip_none(v) for v in tree]
    return tree


def apply_overrides(raw: dict[str, Any], overrides: Mapping[str, Any] | Iterable[str]) -> None:
    items: Iterable[tuple[str, Any]]
    if isinstance(overrides, Mapping):
        items = overrides.items()
    else:
        pairs = []
        for text in overrides:
            key, sep, value = str(text).partition("=")
            if not sep or not key.strip():
                raise ConfigError(str(text), "an override must be KEY=VALUE, e.g. gains.K_F=0.01")
            pairs.append((key.strip(), parse_value(value.strip())))
        items = pairs
    for key, value in items:
        set_dotted(raw, key, value)
        # an override is validated with the rest; name the key in the message
        try:
            validate({key.split(".")[0]: raw[key.split(".")[0]]})
        except ConfigError as exc:
            raise ConfigError(exc.key, exc.problem, "override") from None


def available_scenarios() -> dict[str, Path]:
    """Named scenarios: ``lessons/<nn>-<name>/lesson.toml`` → name."""
    out = {}
    for path in sorted(lessons_dir().glob("*/lesson.toml")):
        folder = path.parent.name
        head, _, tail = folder.partition("-")
        out[tail if head.isdigit() and tail else folder] = path
    return out


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    text = str(name_or_path)
    if text.endswith(".toml") or "/" in text or Path(text).is_file():
        path = Path(text)
        if path.is_dir():
            path = path / "lesson.toml"
        if not path.is_file():
            raise ConfigError("scenario", f"file {text!r} not found")
        return path
    named = available_scenarios()
    if text not in named:
        raise ConfigError("scenario", f"unknown scenario {text!r}; available: {sorted(named)}")
    return named[text]


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("toml", f"malformed TOML: {exc}", str(path)) from None
    except OSError as exc:
        raise ConfigError("scenario", f"cannot read: {exc.strerror}", str(path)) from None


def load_raw(path: Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The file merged over everything it ``extends``, not yet over the defaults."""
    path = path.resolve()
    if path in _seen:
        raise ConfigError("extends", "circular extends", str(path))
    raw = _read_toml(path)
    validate(raw, str(path))  # name the file that holds a bad key
    parent = raw.get("extends")
    if parent:
        base_path = resolve_scenario_path(parent) if not str(parent).endswith(".toml") else (
            path.parent / str(parent)
        )
        base = load_raw(base_path, (*_seen, path))
        base.pop("lesson", None)
        base.pop("checks", None) if "checks" in raw else None
        raw = deep_merge(base, raw)
    return raw


def load_scenario(
    name_or_path: str | Path,
    overrides: Mapping[str, Any] | Iterable[str] = (),
    file_text: str | None = None,
) -> Scenario:
    """Load a named scenario or a TOML file (or TOML text), merge defaults and overrides."""
    if file_text is not None:
        try:
            raw = tomllib.loads(file_text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("toml", f"malformed TOML: {exc}", str(name_or_path)) from None
        validate(raw, str(name_or_path))
        path = None
        name = str(name_or_path)
    else:
        path = resolve_scenario_path(name_or_path)
        raw = load_raw(path)
        name = path.parent.name.partition("-")[2] if path.name == "lesson.toml" else path.stem
        if path.name == "lesson.toml" and not path.parent.name.partition("-")[0].isdigit():
            name = path.parent.name
    data = deep_merge(_defaults(SCHEMA), raw)
    data.pop("extends", None)
    data["extends"] = None
    apply_overrides(data, overrides)
    return Scenario(name, validate(data, str(path) if path else None),
                    str(path) if path else None)


def schema_markdown() -> str:
    """The scenario reference, generated from :data:`SCHEMA`."""
    lines = [
        "# Scenario reference",
        "",
        "Generated from `afe_lab.scenario.SCHEMA` by `afe-lab schema`; do not edit by hand.",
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
                _range_text(spec) if spec.kind in ("float", "gain") else "")
            default = "—" if spec.default in (None, {}, []) else f"`{spec.default}`"
            lines.append(f"| `{dotted}` | {spec.kind} | {default} | {spec.unit} | {rng} | "
                         f"{spec.doc} |")

    walk(SCHEMA, "")
    lines += [
        "",
        "Signal tables: `{type = \"constant\", value}`, `{type = \"step\", offset, amplitude, "
        "t0, rise_time}`, `{type = \"sine\"|\"cosine\", offset, amplitude, omega, phase}`, "
        "`{type = \"square\", offset, amplitude, omega, sharpness}`, `{type = \"chirp\", "
        "offset, amplitude, omega_start, omega_end, duration}`; omega in rad/s.",
        "",
        "Checks: `[[checks]]` with `name`, either `metric` (a key of summary.json's metrics) "
        "or `expr` (an expression over trace columns: + − * / ** abs sqrt), `reduce` (rms, "
        "max, maxabs, mean, min, final; default rms), optional `t_from`/`t_to` [s], and "
        "`max` and/or `min`.",
    ]
    return "\n".join(lines) + "\n"


Validator = Callable[[Any], Any]
