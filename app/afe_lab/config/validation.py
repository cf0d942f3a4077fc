"""Validation of a scenario tree against :data:`~afe_lab.config.schema.SCHEMA`: every
value checked for its type and range, a bad one reported as a
:class:`~afe_lab.errors.ConfigError` naming the dotted key and the file.

Besides each key's own range: every number lies within ±1e9 unless its range says
otherwise (:data:`~afe_lab.config.schema.MAGNITUDE_LIMIT`; a signal's fields too), the
noise makes at most :data:`MAX_NOISE_PER_ROW` samples per logged row, and a run's trace
(preallocated: duration / (dt × log_every) rows) fits in :data:`MAX_TRACE_BYTES`
(:func:`check_trace_size`, called where the trace is allocated)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError, short_repr
from ..loop.signals import SIGNAL_TYPES, signal_from_dict
from .expressions import parse_expression
from .schema import (
    AXES,
    CHECK_KEYS,
    MAGNITUDE_LIMIT,
    SCHEMA,
    F,
    Field,
    number_bounds,
    range_text,
)

#: the largest trace a run may preallocate [bytes]
MAX_TRACE_BYTES = 1 << 30
#: noise samples per logged row at most (disturbances.noise.rate × sim.dt × sim.log_every):
#: the simulation draws one block of samples per chunk of 2048 logged rows
MAX_NOISE_PER_ROW = 1000.0


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _check_number(value: Any, spec: Field, key: str, file: str | None) -> float:
    if not _is_number(value):
        raise ConfigError(key, f"must be a number, got {short_repr(value)}", file)
    try:
        v = float(value)
    except OverflowError:  # an integer beyond any float
        v = math.inf
    if not math.isfinite(v):
        raise ConfigError(key, f"must be a finite number, got {short_repr(value)}", file)
    low, low_open, high = number_bounds(spec)
    if v < low or (low_open and v == low) or v > high:
        raise ConfigError(key, f"must be {range_text(spec)}, got {short_repr(value)}", file)
    return v


def check_trace_size(duration: float, dt: float, log_every: int, n_columns: int) -> int:
    """The rows a run of ``duration`` [s] logs; ConfigError when its preallocated trace
    would exceed :data:`MAX_TRACE_BYTES` (instead of a MemoryError)."""
    rows = int(duration / dt / log_every) + 2
    nbytes = rows * n_columns * 8
    if nbytes > MAX_TRACE_BYTES:
        raise ConfigError("sim.duration", f"a run of {duration:g} s at sim.dt = {dt:g} s "
                          f"logs {rows:,} rows of {n_columns} columns ({nbytes / 2**30:.3g} "
                          f"GiB); the trace is limited to {MAX_TRACE_BYTES / 2**30:g} GiB: "
                          "shorten sim.duration or raise sim.dt or sim.log_every")
    return rows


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
            raise ConfigError(key, f"must be an integer, got {short_repr(value)}", file)
        if (spec.low is not None and value < spec.low) or (
                spec.high is not None and value > spec.high):
            raise ConfigError(key, f"must be an integer {range_text(spec)}, got "
                              f"{short_repr(value)}", file)
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {short_repr(value)}", file)
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(key, f"must be a string, got {short_repr(value)}", file)
        return value
    if kind == "choice":
        if value not in spec.choices or isinstance(value, bool):
            raise ConfigError(key, f"must be one of {list(spec.choices)}, got "
                              f"{short_repr(value)}", file)
        return value
    if kind == "gain":
        if isinstance(value, list):
            if not value:
                raise ConfigError(key, "must not be an empty list", file)
            return [_check_number(v, spec, f"{key}[{i}]", file) for i, v in enumerate(value)]
        return _check_number(value, spec, key, file)
    if kind == "floats":
        if not isinstance(value, list) or not value:
            raise ConfigError(key, f"must be a list of numbers, got {short_repr(value)}", file)
        return [_check_number(v, spec, f"{key}[{i}]", file) for i, v in enumerate(value)]
    if kind == "axes":
        if value == "all":
            return "all"
        if not isinstance(value, list) or any(a not in AXES for a in value):
            raise ConfigError(key, f"must be a list of axes from {list(AXES)} or \"all\", "
                              f"got {short_repr(value)}", file)
        if len(set(value)) != len(value):
            raise ConfigError(key, f"repeated axis in {short_repr(value)}", file)
        return list(value)
    if kind == "table":
        if not isinstance(value, dict):
            raise ConfigError(key, f"must be a table name = number, got {short_repr(value)}",
                              file)
        return {k: _check_number(v, F(0, ""), f"{key}.{k}", file) for k, v in value.items()}
    if kind == "signals":
        if not isinstance(value, dict):
            raise ConfigError(key, f"must be a table axis = {{type = ...}}, got "
                              f"{short_repr(value)}", file)
        out = {}
        for axis, sig in value.items():
            if axis not in AXES:
                raise ConfigError(f"{key}.{axis}", f"unknown axis; valid: {list(AXES)}", file)
            out[axis] = _validate_signal(sig, f"{key}.{axis}", file)
        return out
    if kind == "signal_list":
        if not isinstance(value, list):
            raise ConfigError(key, f"must be an array of signal tables, got "
                              f"{short_repr(value)}", file)
        return [_validate_signal(s, f"{key}[{i}]", file) for i, s in enumerate(value)]
    if kind == "checks":
        return _validate_checks(value, key, file)
    if kind == "strings":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ConfigError(key, f"must be a list of strings, got {short_repr(value)}",
                              file)
        return list(value)
    if kind == "any":
        return value
    raise AssertionError(f"unknown schema kind {kind}")  # pragma: no cover - schema bug


def _validate_signal(spec: Any, key: str, file: str | None) -> dict[str, Any]:
    if not isinstance(spec, dict):
        raise ConfigError(key, f"must be a signal table {{type = ...}}; types: "
                          f"{sorted(SIGNAL_TYPES)}", file)
    try:
        out = signal_from_dict(spec, where=key).to_dict()
    except ValueError as exc:
        text = str(exc)
        sub = text[len(key):].lstrip(".: ") if text.startswith(key) else text
        subkey, _, problem = sub.partition(": ")
        if problem:
            raise ConfigError(f"{key}.{subkey}" if subkey else key, problem, file) from None
        raise ConfigError(key, text, file) from None
    for name, v in out.items():  # every field within ±1e9 (1e308 overflows the loop)
        if _is_number(v) and not -MAGNITUDE_LIMIT <= v <= MAGNITUDE_LIMIT:
            raise ConfigError(f"{key}.{name}", f"must be >= {-MAGNITUDE_LIMIT:g} and <= "
                              f"{MAGNITUDE_LIMIT:g}, got {short_repr(v)}", file)
    return out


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
                              f"final; got {short_repr(check['reduce'])}", file)
        if "expr" in check:
            try:
                parse_expression(str(check["expr"]))
            except ValueError as exc:
                raise ConfigError(f"{k}.expr", str(exc), file) from None
        out.append(dict(check))
    return out


def _check_noise_rate(tree: Mapping[str, Any], file: str | None) -> None:
    """disturbances.noise.rate × sim.dt × sim.log_every ≤ :data:`MAX_NOISE_PER_ROW` when the
    noise is on (a full tree only: a partial one is checked once merged)."""
    try:
        noise = tree["disturbances"]["noise"]
        on, rate = noise["enabled"], noise["rate"]
        dt, every = tree["sim"]["dt"], tree["sim"]["log_every"]
    except (KeyError, TypeError):
        return
    if on and rate * dt * every > MAX_NOISE_PER_ROW:
        raise ConfigError("disturbances.noise.rate", f"{rate:g} Hz × sim.dt ({dt:g} s) × "
                          f"sim.log_every ({every}) is {rate * dt * every:g} noise samples "
                          f"per logged row; at most {MAX_NOISE_PER_ROW:g}", file)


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
                raise ConfigError(dotted, f"must be a table, got {short_repr(value)}", file)
            out[key] = validate(value, file, spec, dotted + ".")
        else:
            out[key] = _validate_leaf(value, spec, dotted, file)
    if not prefix:
        _check_noise_rate(out, file)
    return out

