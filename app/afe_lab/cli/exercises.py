"""``afe-lab exercises`` (the shipped exercises, ``--json``) and ``afe-lab exercise new
NAME [--out DIR]`` (a starter to work on: NAME.py, NAME.md, NAME.ipynb)."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``exercises`` and ``exercise`` sub-commands."""
    p = commands.add_parser("exercises", help="list the exercises")
    p.add_argument("--json", action="store_true", help="machine-readable list")
    p.set_defaults(func=cmd_exercises)
    e = commands.add_parser("exercise", help="start an exercise: write its starter")
    sub = e.add_subparsers(dest="action", required=True)
    new = sub.add_parser("new", help="write the starter, the text and the notebook")
    new.add_argument("name", help="an exercise (afe-lab exercises)")
    new.add_argument("--out", default=".", help="folder to write into (default: here)")
    new.add_argument("--force", action="store_true", help="overwrite existing files")
    new.set_defaults(func=cmd_exercise_new)


def cmd_exercises(args: argparse.Namespace) -> int:
    """Print name, kind, scenario and title (or JSON: name, title, kind, scenario,
    summary, checks, cases)."""
    from ..exercises.exercise import list_exercises

    exercises = list_exercises()
    if args.json:
        print(json.dumps([e.to_dict() for e in exercises], indent=2, ensure_ascii=False))
        return 0
    width = max((len(e.name) for e in exercises), default=10)
    for e in exercises:
        print(f"{e.name:<{width}}  [{e.kind}, {e.lesson}]  {e.title}")
    return 0


def cmd_exercise_new(args: argparse.Namespace) -> int:
    """Copy the starter (NAME.py), the text (NAME.md) and the notebook (NAME.ipynb)."""
    from ..errors import AfeLabError
    from ..exercises.exercise import load_exercise

    exercise = load_exercise(args.name, render=False)
    out = Path(args.out)
    targets = [(exercise.starter, out / f"{exercise.name}.py"),
               (exercise.folder / "exercise.md", out / f"{exercise.name}.md")]
    if exercise.notebook is not None:
        targets.append((exercise.notebook, out / f"{exercise.name}.ipynb"))
    existing = [str(t) for _, t in targets if t.exists()]
    if existing and not args.force:
        raise AfeLabError(f"{existing[0]} exists (--force overwrites)")
    out.mkdir(parents=True, exist_ok=True)
    for source, target in targets:
        shutil.copyfile(source, target)
    print(f"wrote {', '.join(str(t) for _, t in targets)}", file=sys.stderr)
    scenario = exercise.lesson
    flag = "--observer" if exercise.kind == "observer" else "--controller"
    print(f"run it:   afe-lab run {scenario} {flag} {targets[0][1]}\n"
          f"grade it: afe-lab grade {exercise.name} {targets[0][1]}", file=sys.stderr)
    return 0
