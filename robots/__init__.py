"""Package data: the shipped robots, one folder each (URDF + robot.toml)."""
