"""``afe-lab run LESSON --worksheet [--student NAME] [--predictions FILE]``: the student's
worksheet beside the run's outputs (the options and the work; :mod:`.run` calls these).

The lesson and the predictions file are read before the run, so a bad file is reported
at once; after the run, every preset whose task asks for a prediction is run too (the
prediction is graded against the run it is about), and ``worksheet-<student>.html`` is
written into the output folder.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any


def add_worksheet_arguments(p: argparse.ArgumentParser) -> None:
    """``--worksheet``, ``--student``, ``--predictions`` (the last two imply the first)."""
    p.add_argument("--worksheet", action="store_true",
                   help="also write the student's worksheet (a lesson only)")
    p.add_argument("--student", metavar="NAME", help="the student's name on the worksheet")
    p.add_argument("--predictions", metavar="FILE",
                   help="the student's predictions (.toml or .json: task-name = value)")


@dataclass
class WorksheetPlan:
    """What the worksheet needs, read before the run."""

    lesson: Any
    predictions: dict[str, float | str]
    student: str | None


def plan_worksheet(args: argparse.Namespace) -> WorksheetPlan | None:
    """The lesson and the predictions for ``--worksheet`` (None without it); ConfigError
    for a scenario that is no lesson or a bad predictions file."""
    if not (args.worksheet or args.student or args.predictions):
        return None
    from ..course.catalog import load_lesson
    from ..course.grading import load_predictions

    lesson = load_lesson(args.scenario)
    predictions: dict[str, float | str] = {}
    student = args.student
    if args.predictions:
        predictions, named = load_predictions(args.predictions, lesson)
        student = student or named
    return WorksheetPlan(lesson, predictions, student)


def write_run_worksheet(plan: WorksheetPlan, sim: Any, trace: Any, summary: dict[str, Any],
                        out: Path, quiet: bool) -> Path:
    """Run the presets the predictions need, then write the worksheet into ``out``."""
    from ..course.worksheet import WorksheetRun, run_from_simulation
    from ..outputs import write_worksheet
    from ..simulation import Simulation

    runs = [WorksheetRun("", sim.scenario, trace, summary)]
    done: dict[str, WorksheetRun] = {}  # presets with the same overrides run once
    for task in plan.lesson.predict_tasks:
        if not task.preset:
            continue
        key = json.dumps(task.preset, sort_keys=True, default=str)
        if key in done:
            same = done[key]
            runs.append(WorksheetRun(task.name, same.scenario, same.trace, same.summary))
            continue
        if not quiet:
            print(f"  running preset {task.name!r} for its prediction", file=sys.stderr)
        preset_sim = Simulation(plan.lesson.preset_scenario(task.name))
        done[key] = run_from_simulation(preset_sim, preset_sim.run(), task.name)
        runs.append(done[key])
    path = write_worksheet(out, plan.lesson, runs, plan.predictions, plan.student)
    if not quiet:
        print(f"wrote {path}", file=sys.stderr)
    return path
