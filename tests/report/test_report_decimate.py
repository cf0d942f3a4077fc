"""Tests for afe_lab.report.decimate: the one decimation of a trace for plotly."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.report.decimate import MAX_POINTS, decimate, decimation_step


@pytest.mark.parametrize(("n", "step"), [(0, 1), (1, 1), (4000, 1), (4001, 2), (8000, 2),
                                         (8001, 3), (20001, 6)])
def test_step_keeps_at_most_max_points(n: int, step: int) -> None:
    assert MAX_POINTS == 4000
    assert decimation_step(n) == step
    assert len(range(0, n, step)) <= MAX_POINTS


def test_every_column_at_the_same_samples() -> None:
    t = np.linspace(0.0, 20.0, 20001)
    data = {"t": t, "x": np.sin(t)}
    d = decimate(data)
    assert len(d["t"]) == 3334 and np.array_equal(d["t"], t[::6])
    assert np.array_equal(d["x"], np.sin(t)[::6])
    small = {"t": t[:100], "x": t[:100] * 2}
    assert all(np.array_equal(decimate(small)[k], small[k]) for k in small)
