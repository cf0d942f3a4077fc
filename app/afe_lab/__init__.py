"""afe-lab: sensorless hybrid force/position control with an adaptive force estimator.

Dehghan, Danesh & Sheikholeslam, "Adaptive hybrid force/position control of robot
manipulators using an adaptive force estimator in the presence of parametric
uncertainty", Advanced Robotics 29:4 (2015).
"""

from .errors import AfeLabError, ConfigError
from .robot import RobotModel, load_robot
from .scenario import Scenario, load_scenario
from .simulation import Simulation, run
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
]
__version__ = "0.1.0"
