"""A sweep's grid: axes of one scenario key each (``KEY=START:STOP:N[:log]`` or
``KEY=A,B,C``) and their product, every value checked against the scenario."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.scenario import Scenario
from ..config.schema import schema_field
from ..config.values import format_cell, parse_value
from ..errors import ConfigError

SPEC_HELP = "a grid axis is KEY=START:STOP:N[:log] or KEY=A,B,C, e.g. gains.K_F=1e-3:1e-1:10:log"


_NUMERIC_KINDS = ("float", "gain", "int")


@dataclass(frozen=True)
class Axis:
    """One grid axis: a dotted scenario key and its values."""

    key: str
    values: tuple[Any, ...]
    log: bool = False
    spec: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "values": list(self.values), "log": self.log,
                "spec": self.spec}


def _number(text: str, key: str, what: str) -> float:
    """START or STOP of a range as a finite float (ConfigError naming ``key``)."""
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(key, f"{what} must be a number, got {text!r} ({SPEC_HELP})") from None
    if not math.isfinite(value):
        raise ConfigError(key, f"{what} must be a finite number, got {text!r}")
    return value


def nice(value: float) -> float:
    """12 significant digits: ``1e-3:1e-1:3:log`` gives 0.001, 0.01, 0.1 in the CSV."""
    return float(f"{value:.12g}")


def parse_axis(text: str) -> Axis:
    """``KEY=START:STOP:N[:log]`` or ``KEY=A,B,C`` → :class:`Axis` (ConfigError if bad).

    The key must be a scenario key (:func:`afe_lab.config.schema.schema_field`); N >= 1; a log
    scale needs START and STOP > 0.  The values themselves are checked against the
    schema by :func:`validate_grid` (they depend on nothing else).
    """
    key, sep, rng = str(text).partition("=")
    key = key.strip()
    if not sep or not key or not rng.strip():
        raise ConfigError(str(text) or "--grid", SPEC_HELP)
    field = schema_field(key)  # unknown key: ConfigError listing the valid keys
    rng = rng.strip()
    if ":" not in rng:  # a list of values
        values = tuple(parse_value(v.strip()) for v in rng.split(",") if v.strip())
        if not values:
            raise ConfigError(key, f"no values in {rng!r} ({SPEC_HELP})")
        return Axis(key, values, _looks_geometric(values), str(text))
    parts = [p.strip() for p in rng.split(":")]
    if len(parts) not in (3, 4):
        raise ConfigError(key, f"grid range {rng!r} must be START:STOP:N or START:STOP:N:log")
    scale = parts[3].lower() if len(parts) == 4 else "lin"
    if scale not in ("log", "lin"):
        raise ConfigError(key, f"the scale must be 'log' (or 'lin'), got {parts[3]!r}")
    if field.kind not in _NUMERIC_KINDS:
        raise ConfigError(key, f"is a {field.kind} setting, not a number: give its values "
                          f"as {key}=A,B,C instead of a range")
    start = _number(parts[0], key, "START")
    stop = _number(parts[1], key, "STOP")
    try:
        n = int(parts[2])
    except ValueError:
        raise ConfigError(key, f"N must be an integer, got {parts[2]!r}") from None
    if n < 1:
        raise ConfigError(key, f"N must be >= 1, got {n}")
    log = scale == "log"
    if log and (start <= 0.0 or stop <= 0.0):
        raise ConfigError(key, f"a log scale needs START and STOP > 0, got {parts[0]}:{parts[1]}")
    if n == 1:
        raw = np.array([start])
    else:
        raw = np.geomspace(start, stop, n) if log else np.linspace(start, stop, n)
    if field.kind == "int":
        ints: list[int] = []
        for v in raw:
            if round(float(v)) not in ints:
                ints.append(round(float(v)))
        return Axis(key, tuple(ints), log, str(text))
    return Axis(key, tuple(nice(float(v)) for v in raw), log, str(text))


def _looks_geometric(values: Sequence[Any]) -> bool:
    """Whether listed values (three or more, positive) are evenly spaced on a log scale
    and not on a linear one: the map then draws the axis on a log scale."""
    nums = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
    if len(nums) != len(values) or len(nums) < 3 or min(nums) <= 0:
        return False
    ratios = np.diff(np.log(np.asarray(nums, dtype=float)))
    steps = np.diff(np.asarray(nums, dtype=float))
    geometric = bool(np.allclose(ratios, ratios[0], rtol=1e-6, atol=0))
    linear = bool(np.allclose(steps, steps[0], rtol=1e-6, atol=0))
    return geometric and not linear


def parse_grid(grid: Mapping[str, Any] | Iterable[str | Axis]) -> list[Axis]:
    """A grid from ``{"key": [values] or "START:STOP:N[:log]"}`` or ``["KEY=..."]``."""
    axes: list[Axis] = []
    if isinstance(grid, str):
        grid = [grid]
    if isinstance(grid, Mapping):
        for key, values in grid.items():
            if isinstance(values, str):
                axes.append(parse_axis(f"{key}={values}"))
                continue
            schema_field(key)
            if isinstance(values, int | float) and not isinstance(values, bool):
                values = [values]
            vals = tuple(v.item() if isinstance(v, np.generic) else v for v in values)
            if not vals:
                raise ConfigError(key, "no values in the grid")
            axes.append(Axis(key, vals, _looks_geometric(vals), ""))
    else:
        for item in grid:
            axes.append(item if isinstance(item, Axis) else parse_axis(item))
    if not axes:
        raise ConfigError("--grid", f"give at least one grid axis ({SPEC_HELP})")
    seen: set[str] = set()
    for axis in axes:
        if axis.key in seen:
            raise ConfigError(axis.key, "appears twice in the grid")
        seen.add(axis.key)
        cells = [format_cell(v) for v in axis.values]
        if len(set(cells)) != len(cells):
            twice = next(c for c in cells if cells.count(c) > 1)
            raise ConfigError(axis.key, f"the grid repeats the value {twice} "
                              f"(values: {', '.join(cells)})")
    return axes


def validate_grid(scenario: Scenario, axes: Sequence[Axis]) -> None:
    """Every value of every axis applied to the scenario (ConfigError naming the key)."""
    for axis in axes:
        for value in axis.values:
            try:
                scenario.with_overrides({axis.key: value})
            except ConfigError as exc:
                raise ConfigError(exc.key, f"{exc.problem} (grid value {value!r})",
                                  "--grid") from None


def grid_points(axes: Sequence[Axis]) -> list[dict[str, Any]]:
    """Every point of the grid, the last axis fastest."""
    keys = [a.key for a in axes]
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(a.values for a in axes))]

