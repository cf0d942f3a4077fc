"""afe-lab: sensorless hybrid force/position control with an adaptive force estimator.

Dehghan, Danesh & Sheikholeslam, "Adaptive hybrid force/position control of robot
manipulators using an adaptive force estimator in the presence of parametric
uncertainty", Advanced Robotics 29:4 (2015).
"""

from typing import Any

from .api import run
from .config.scenario import Scenario, load_scenario
from .errors import AfeLabError, ConfigError
from .model.robot import RobotModel, load_robot
from .simulation import Simulation
from .trace import Trace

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
    """``afe_lab.sweep`` (``afe_lab.sweep.sweep(scenario, grid, ...)``), imported on first
    use: it pulls in the process pool and plotly."""
    if name == "sweep":
        import importlib

        return importlib.import_module(".sweep", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
