"""Per-axis settings: a gain (or any per-axis value) is one number, the same on every axis,
or a list with one entry per axis, joint or parameter."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ConfigError


def expand(value: float | list[float], size: int, key: str) -> np.ndarray:
    """``value`` as ``size`` floats: a number repeated, or a list of exactly ``size`` entries
    (ConfigError naming ``key`` otherwise)."""
    if isinstance(value, list | tuple | np.ndarray):
        if len(value) != size:
            raise ConfigError(key, f"must have {size} entries (or be one number), "
                              f"got {len(value)}")
        return np.array(value, dtype=float)
    return np.full(size, float(value))


def first(value: Any) -> float:
    """A per-axis setting's first entry (its value, when it is one number)."""
    if isinstance(value, list | tuple | np.ndarray):
        return float(value[0]) if len(value) else 0.0
    return float(value)
