"""The lab's lesson and robot menus: what a client may choose, by name only.

A value a client sends is never a path: the lesson menu accepts only the names of the
lessons the lab found at start (``config.scenario.available_scenarios``), resolved to
their files here, and the robot menu only the shipped robots' names.  A refusal names
the value and the valid names, never a file of the server.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

from ..config.scenario import Scenario, available_scenarios, load_scenario
from ..course.catalog import load_lesson
from ..errors import ConfigError, short_repr
from ..model.robot import available_robots
from ..simulation import Simulation
from .course_note import shipped_path


class LessonMenu:
    """The lessons (name → file) and robots the lab offers, found once at start."""

    def __init__(self) -> None:
        self.robots: list[str] = available_robots()
        self.paths: dict[str, Path] = {}
        self.by_robot: dict[str, list[str]] = {}
        for name, path in available_scenarios().items():
            robot = robot_of(path)
            if robot is None:
                continue
            self.paths[name] = path
            self.by_robot.setdefault(robot, []).append(name)

    @property
    def names(self) -> list[str]:
        return list(self.paths)

    def scenario(self, name: Any) -> Scenario:
        """The lesson ``name`` (a value from a client): one of the menu's names, or a
        ConfigError naming the valid ones."""
        path = self.paths.get(name) if isinstance(name, str) else None
        if path is None:
            raise ConfigError("lesson", f"no lesson {short_repr(name, 60)}; lessons: "
                              f"{self.names}")
        return load_scenario(path)

    def robot(self, name: Any) -> str:
        """``name`` (a value from a client) if it is a shipped robot, else ConfigError."""
        if not isinstance(name, str) or name not in self.robots:
            raise ConfigError("robot", f"no robot {short_repr(name, 60)}; robots: "
                              f"{self.robots}")
        return name

    def smallest_dt(self) -> float:
        """The smallest sim.dt of the menu's lessons [s] (1.0 without any)."""
        steps = []
        for path in self.paths.values():
            try:
                steps.append(float(load_scenario(path).get("sim.dt")))
            except ConfigError:
                continue
        return min(steps, default=1.0)


def robot_of(path: Any) -> str | None:
    """The robot of the scenario at ``path`` (None if it does not load)."""
    try:
        return str(load_scenario(path).get("robot"))
    except ConfigError:
        return None


def scenario_with_robot(scenario: Scenario, robot: str,
                        lessons_by_robot: dict[str, list[str]] | None = None) -> Scenario:
    """The lesson's settings on another robot; the robot's own defaults where the
    lesson's do not fit it (initial pose and estimates).  ConfigError naming the lessons
    written for that robot when neither builds."""
    attempts = [{"robot": robot},
                {"robot": robot, "initial.tool_position": None, "initial.q": None,
                 "initial.phi_hat": {}}]
    error: ConfigError | None = None
    for overrides in attempts:
        try:
            candidate = scenario.with_overrides(overrides)
            Simulation(candidate)
            return candidate
        except ConfigError as exc:
            error = exc
    others = (lessons_by_robot or {}).get(robot) or [
        n for n, p in available_scenarios().items() if robot_of(p) == robot]
    hint = f"; lessons for {robot}: {others}" if others else ""
    raise ConfigError("robot", f"lesson {scenario.name!r} does not run on robot {robot!r}"
                      f" ({error}){hint}")


def lesson_scenario(lesson: str, robot: str | None = None,
                    lessons_by_robot: dict[str, list[str]] | None = None) -> Scenario:
    """The scenario the lab opens: ``lesson`` (a name or TOML path, from the instructor's
    command line), on ``robot`` if given; a lesson that does not build is refused here
    (ConfigError), before anybody connects."""
    scenario = load_scenario(lesson)
    if robot and robot != scenario.get("robot"):
        scenario = scenario_with_robot(scenario, robot, lessons_by_robot)
    Simulation(scenario)
    return scenario


def read_ahead(lesson: str | Path) -> None:
    """Read, at the lab's start, what every student's page shows: the course's path
    (reading it validates every shipped lesson, 0.5 s) and the lesson with its text
    rendered.  Both are kept (:func:`~.course_note.shipped_path`,
    :func:`~afe_lab.course.catalog.load_lesson`), so the first student in does not wait
    for them, nor does a class that opens the page together (measured: 30 students
    arriving within 1.5 s had their labs after 21–32 s when each read them, 3–5 s now)."""
    shipped_path()
    with contextlib.suppress(ConfigError, OSError, ValueError):  # a plain scenario file
        load_lesson(lesson)
