"""Fewer samples for plotly: every k-th sample, so that a panel draws at most
:data:`MAX_POINTS` points per trace (a 20 s run at 1 ms has 20 001)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

#: The most samples a report's trace draws.
MAX_POINTS = 4000


def decimation_step(n_samples: int, max_points: int = MAX_POINTS) -> int:
    """k such that every k-th of ``n_samples`` samples is at most ``max_points`` (k >= 1)."""
    return max(int(math.ceil(n_samples / max_points)), 1)


def decimate(data: Mapping[str, np.ndarray], max_points: int = MAX_POINTS
             ) -> dict[str, np.ndarray]:
    """Every column of ``data`` (equal lengths, e.g. :meth:`Trace.as_dict`) at the same
    every-k-th sample (:func:`decimation_step` of the ``t`` column)."""
    step = decimation_step(len(data["t"]), max_points)
    return {k: v[::step] for k, v in data.items()}
