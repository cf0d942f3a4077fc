"""Tests for afe_lab.sweep.grid: grid specs parsed, bad specs refused naming the key,
every value checked against the scenario's schema."""

from __future__ import annotations

import pytest

import afe_lab.sweep as sw
from afe_lab.config.scenario import load_scenario
from afe_lab.errors import ConfigError
from afe_lab.sweep import grid


def test_parse_axis_linear_log_list() -> None:
    a = grid.parse_axis("gains.K_F=1e-3:1e-1:3:log")
    assert a.key == "gains.K_F" and a.values == (0.001, 0.01, 0.1) and a.log
    b = grid.parse_axis("environment.stiffness=1000:3000:3")
    assert b.values == (1000.0, 2000.0, 3000.0) and not b.log
    assert grid.parse_axis("gains.K_p=150:300:1").values == (150.0,)
    c = grid.parse_axis("controller.force_update=derived,printed")
    assert c.values == ("derived", "printed")
    assert grid.parse_axis("disturbances.noise.seed=0:3:4").values == (0, 1, 2, 3)


@pytest.mark.parametrize(("spec", "needle"), [
    ("gains.K_FF=1:2:3", "unknown key"),
    ("gain.K_F=1:2:3", "unknown key"),
    ("gains.K_F=1e-3:1e-1:0", "N must be >= 1"),
    ("gains.K_F=1e-3:1e-1:-2:log", "N must be >= 1"),
    ("gains.K_F=0:1e-1:5:log", "log scale needs START and STOP > 0"),
    ("gains.K_F=-1e-3:1e-1:5:log", "log scale needs START and STOP > 0"),
    ("gains.K_F=1e-3:1e-1:2.5", "N must be an integer"),
    ("gains.K_F=1e-3:1e-1", "START:STOP:N"),
    ("gains.K_F=1e-3:1e-1:5:cubic", "scale must be 'log'"),
    ("gains.K_F=a:1:5", "START must be a number"),
    ("gains.K_F", "KEY=START:STOP:N"),
    ("controller.force_update=1:2:3", "not a number"),
])
def test_bad_grid_specs_are_refused(spec: str, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        grid.parse_axis(spec)


def test_grid_values_are_checked_against_the_schema() -> None:
    base = load_scenario("paper-sim1")
    with pytest.raises(ConfigError, match=r"gains\.K_F.*must be >= 0"):
        grid.validate_grid(base, sw.parse_grid(["gains.K_F=-1:1:3"]))
    with pytest.raises(ConfigError, match="must be one of"):
        sw.sweep("paper-sim1", {"controller.force_update": ["derived", "sideways"]},
                 progress=False)
    with pytest.raises(ConfigError, match=r"repeats the value 0\.001"):
        sw.parse_grid(["gains.K_F=1e-3:1e-3:3"])
    with pytest.raises(ConfigError, match="appears twice"):
        sw.parse_grid(["gains.K_F=1:2:2", "gains.K_F=3:4:2"])
    with pytest.raises(ConfigError, match="unknown key"):
        sw.sweep("paper-sim1", {"gains.KF": [1.0]}, progress=False)
