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
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import tomli_w

from ..errors import ConfigError
from ..resources import lessons_dir
from .schema import SCHEMA, schema_defaults, schema_field
from .toml_text import parse_toml
from .validation import validate
from .values import parse_override

if TYPE_CHECKING:  # the robot model (pinocchio) is imported only when a robot is loaded
    from ..model.robot import RobotDefinition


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


def flat_settings(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A scenario's data as {dotted key: value}; a ``signals.*`` table is one value (a
    waveform is compared whole)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value and not name.startswith("signals."):
            out.update(flat_settings(value, name + "."))
        else:
            out[name] = value
    return out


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
    """Set and validate each override in ``raw``, in order: ``{"gains.K_F": 0.01}`` or
    ``["gains.K_F=0.01"]`` (text parsed by :func:`~afe_lab.config.values.parse_override`).
    A bad key or value is a ConfigError naming the key, from file ``override``."""
    items: Iterable[tuple[str, Any]]
    if isinstance(overrides, Mapping):
        items = overrides.items()
    else:
        items = [parse_override(text) for text in overrides]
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
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError("scenario", "not a UTF-8 text file", str(path)) from None
    except OSError as exc:
        raise ConfigError("scenario", f"cannot read: {exc.strerror}", str(path)) from None
    return parse_toml(text, str(path))


def load_raw(path: Path, _seen: tuple[Path, ...] = (),
             sources: list[Path] | None = None) -> dict[str, Any]:
    """The file merged over everything it ``extends``, not yet over the defaults.
    ``sources``, if given, receives every file read (the file, then what it extends)."""
    path = path.resolve()
    if path in _seen:
        raise ConfigError("extends", "circular extends", str(path))
    if sources is not None:
        sources.append(path)
    raw = _read_toml(path)
    validate(raw, str(path))  # name the file that holds a bad key
    parent = raw.get("extends")
    if parent:
        base_path = resolve_scenario_path(parent) if not str(parent).endswith(".toml") else (
            path.parent / str(parent)
        )
        base = load_raw(base_path, (*_seen, path), sources)
        base.pop("lesson", None)
        base.pop("checks", None) if "checks" in raw else None
        raw = deep_merge(base, raw)
    return raw


def load_scenario(
    name_or_path: str | Path,
    overrides: Mapping[str, Any] | Iterable[str] = (),
    file_text: str | None = None,
    sources: list[Path] | None = None,
) -> Scenario:
    """Load a named scenario or a TOML file (or TOML text), merge defaults and overrides.
    ``sources``, if given, receives the files read (the file and its ``extends`` chain)."""
    if file_text is not None:
        raw = parse_toml(file_text, str(name_or_path))
        validate(raw, str(name_or_path))
        path = None
        name = str(name_or_path)
    else:
        path = resolve_scenario_path(name_or_path)
        raw = load_raw(path, sources=sources)
        name = path.parent.name.partition("-")[2] if path.name == "lesson.toml" else path.stem
        if path.name == "lesson.toml" and not path.parent.name.partition("-")[0].isdigit():
            name = path.parent.name
    data = deep_merge(schema_defaults(SCHEMA), raw)
    data.pop("extends", None)
    data["extends"] = None
    apply_overrides(data, overrides)
    return Scenario(name, validate(data, str(path) if path else None),
                    str(path) if path else None)


def scenario_robot(scenario: Scenario) -> RobotDefinition:
    """The scenario's robot: a shipped robot by name, or the path of a ``robot.toml``
    (relative to the scenario's own file).  An unknown robot is a ConfigError naming the
    scenario's file."""
    from ..model.robot import load_robot

    name = scenario.get("robot")
    if str(name).endswith(".toml") and scenario.source and not Path(name).is_absolute():
        name = Path(scenario.source).parent / name
    try:
        return load_robot(name)
    except ConfigError as exc:
        if exc.key == "robot":
            raise ConfigError("robot", exc.problem, scenario.source) from None
        raise
