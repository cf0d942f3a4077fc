"""afe-lab: sensorless hybrid force/position control with an adaptive force estimator.

Dehghan, Danesh & Sheikholeslam, "Adaptive hybrid force/position control of robot
manipulators using an adaptive force estimator in the presence of parametric
uncertainty", Advanced Robotics 29:4 (2015).

The public names are imported on first use (a module ``__getattr__``): ``import
afe_lab`` alone loads neither numba, pinocchio nor plotly, so a command or a script
pays only for what it touches (``afe_lab.Simulation`` loads the simulator,
``afe_lab.sweep`` the process pool).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # for type checkers and editors; at run time see __getattr__
    from . import sweep
    from .api import run
    from .config.scenario import Scenario, load_scenario
    from .errors import AfeLabError, ConfigError
    from .model.robot import RobotModel, load_robot
    from .simulation import Simulation
    from .trace import Trace

#: Public name → the module that defines it (imported when the name is first read).
_LAZY = {
    "AfeLabError": ".errors",
    "ConfigError": ".errors",
    "RobotModel": ".model.robot",
    "Scenario": ".config.scenario",
    "Simulation": ".simulation",
    "Trace": ".trace",
    "load_robot": ".model.robot",
    "load_scenario": ".config.scenario",
    "run": ".api",
}

__all__ = [
    "AfeLabError",
    "ConfigError",
    "RobotModel",
    "Scenario",
    "Simulation",
    "Trace",
    "load_robot",
    "load_scenario",
    "run",
    "sweep",
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    """A public name, imported on first use (and then kept in the module)."""
    if name == "sweep":  # the subpackage: afe_lab.sweep.sweep(scenario, grid, ...)
        return importlib.import_module(".sweep", __name__)
    where = _LAZY.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(where, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
