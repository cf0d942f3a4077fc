"""``afe-lab lessons``: the shipped lessons, one a line (``--json``: machine-readable)."""

from __future__ import annotations

import argparse
import json


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``lessons`` sub-command and its options."""
    p = commands.add_parser("lessons", help="list the lessons")
    p.add_argument("--json", action="store_true", help="machine-readable list")
    p.set_defaults(func=cmd_lessons)


def cmd_lessons(args: argparse.Namespace) -> int:
    """Print the lessons: name, robot and title (or name, title, robot, summary as JSON)."""
    from ..course.catalog import list_lessons

    lessons = list_lessons()
    if args.json:
        print(json.dumps([{k: les[k] for k in ("name", "title", "robot", "summary")}
                          for les in lessons], indent=2))
    else:
        width = max((len(les["name"]) for les in lessons), default=10)
        for les in lessons:
            print(f"{les['name']:<{width}}  [{les['robot']}]  {les['title']}")
    return 0
