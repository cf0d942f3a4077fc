"""The shipped lessons, loaded and run once per test session (shared by the lesson,
analysis and CLI tests), and a small lesson file for the format tests."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import afe_lab
from afe_lab.analysis.summary import summarize
from afe_lab.course.catalog import lesson_names, load_lesson

NAMES = lesson_names()
PAPER = ("paper-sim1", "paper-sim2-friction", "paper-sim3-stiff", "paper-flex-noise",
         "paper-afe-bandwidth", "paper-force-bandwidth", "paper-singular")
PRESETS = [(les, t.name) for les in NAMES for t in load_lesson(les, render=False).presets]


@cache
def lesson(name: str):
    return load_lesson(name)


@cache
def main_run(name: str):
    sim = afe_lab.Simulation(lesson(name).scenario)
    trace = sim.run()
    return sim, trace, summarize(sim, trace)


@cache
def preset_sim(name: str, preset: str):
    """(Simulation, trace, summary) of a lesson's preset, run once per session."""
    sim = afe_lab.Simulation(lesson(name).preset_scenario(preset))
    trace = sim.run()
    return sim, trace, summarize(sim, trace)


def preset_run(name: str, preset: str):
    return preset_sim(name, preset)[2]


def failed(summary: dict) -> set[str]:
    return {c["name"] for c in summary["checks"] if not c["passed"]}


# ------------------------------------------------------------------ a lesson file

GOOD_TOML = """
title = "t"
[sim]
duration = 0.1
[lesson]
summary = "s"
[[lesson.controls]]
key = "gains.K_F"
min = 1e-4
max = 1e-2
[[lesson.tasks]]
title = "run"
checks = ["completes"]
[[lesson.tasks]]
title = "printed"
set = { "controller.force_update" = "printed" }
expect = "fail"
[[checks]]
name = "completes"
expr = "t"
reduce = "final"
min = 0.0999
"""


def write_lesson(folder: Path, toml: str, md: str | None = "# text\n\n$x$\n") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "lesson.toml").write_text(toml, encoding="utf-8")
    if md is not None:
        (folder / "lesson.md").write_text(md, encoding="utf-8")
    return folder / "lesson.toml"
