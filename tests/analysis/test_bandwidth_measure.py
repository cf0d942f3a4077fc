"""Bandwidths measured from step responses (analysis.measure), on systems with known
answers."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.analysis import measure


def _second_order_trace(wn: float, zeta: float, dt: float = 1e-3, t0: float = 0.2,
                        duration: float = 3.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration + dt / 2, dt)
    u = (t >= t0).astype(float)
    y = measure.second_order_step(t - t0, np.array([wn]), np.array([zeta]))[0]
    return t, u, y


@pytest.mark.parametrize(("wn", "zeta"), [(20.0, 0.3), (50.0, 0.707), (10.0, 2.0)])
def test_bandwidth_of_a_known_second_order_system(wn: float, zeta: float) -> None:
    t, u, y = _second_order_trace(wn, zeta)
    k = t >= 0.199
    bw, dc = measure.measured_bandwidth(t[k], u[k], y[k], 0.199)
    exact = measure.second_order_bandwidth(wn, zeta)
    assert abs(bw - exact) / exact < 0.01
    assert abs(dc - 1.0) < 1e-3
    fit = measure.fit_second_order(t, u, y + 0.01 * np.random.default_rng(0).standard_normal(
        t.size))
    assert abs(fit["wn"] - wn) / wn < 0.03 and abs(fit["zeta"] - zeta) / zeta < 0.05


def test_bandwidth_of_a_first_order_system() -> None:
    t = np.arange(0.0, 5.0, 1e-3)
    u = (t >= 1.0).astype(float)
    y = np.where(t >= 1.0, 1.0 - np.exp(-6.0 * (t - 1.0)), 0.0)
    bw, _ = measure.measured_bandwidth(t[t >= 0.999], u[t >= 0.999], y[t >= 0.999], 0.999)
    assert abs(bw - 6.0) / 6.0 < 0.01
