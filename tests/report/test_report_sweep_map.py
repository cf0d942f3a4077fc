"""Tests for afe_lab.report.sweep_map: the map of a sweep over three keys, the boundary
of condition (12), the standalone map.html."""

from __future__ import annotations

import afe_lab.sweep as sw
from afe_lab.report import sweep_map
from afe_lab.sweep import grid


def test_map_with_three_keys_and_condition_boundary(tmp_path) -> None:
    # the boundary of (12) crosses this grid: K_p = 150 > (1 + Γ_F/K_e)²/K_F at the corner
    axes = sw.parse_grid(["gains.K_F=1e-2:1e-1:3:log", "environment.stiffness=3e3:3e4:3:log",
                          "gains.K_p=150:300:2"])
    rows = []
    for point in grid.grid_points(axes):
        margin = point["gains.K_p"] * point["gains.K_F"] / (
            1 + 5e4 / point["environment.stiffness"]) ** 2
        rows.append({**point, "status": "completed" if point["gains.K_F"] < 0.1 else "diverged",
                     "cond12_satisfied": margin > 1, "cond12_margin": margin,
                     "force_rms_error": 1.0 / point["gains.K_F"]})
    fig = sweep_map.map_figure(rows, axes)
    names = {t.name for t in fig.data}
    assert "boundary of (12): K_p = required" in names and "diverged" in names
    assert "simulated stability boundary" in names
    assert len(fig.layout.sliders[0].steps) == 2
    summary = sweep_map.map_summary(rows)
    assert summary["diverged_satisfying_cond12"] >= 1
    sweep_map.write_map_html(tmp_path / "map.html", rows, axes)
    assert (tmp_path / "map.html").stat().st_size > 100_000
