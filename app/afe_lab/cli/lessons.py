"""``afe-lab lessons``: the lessons grouped by the course's recommended path
(``lessons/course.toml``) with their minutes and level; ``--json``: machine-readable;
``--instructor NAME``: a lesson's instructor notes (never shown to students)."""

from __future__ import annotations

import argparse
import json
from typing import Any


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``lessons`` sub-command and its options."""
    p = commands.add_parser("lessons", help="list the lessons along the course's path")
    p.add_argument("--json", action="store_true", help="machine-readable list")
    p.add_argument("--instructor", metavar="LESSON",
                   help="print a lesson's instructor notes (misconceptions, solutions, "
                        "discussion prompts) and how its predictions are graded")
    p.add_argument("--course", metavar="FILE",
                   help="another course path (default: the shipped lessons/course.toml)")
    p.set_defaults(func=cmd_lessons)


def _minutes(value: int | None) -> str:
    return f"{value} min" if value else "—"


def _lesson_columns(les: dict[str, Any]) -> str:
    """level, [robot] and title, aligned."""
    robot = f"[{les['robot']}]"
    return f"{les['level'] or '—':<12}  {robot:<10}  {les['title']}"


def cmd_lessons(args: argparse.Namespace) -> int:
    """Print the lessons along the path (or as JSON, or one lesson's instructor notes)."""
    from ..course.catalog import list_lessons
    from ..course.path import course_path

    if args.instructor:
        from ..course.catalog import load_lesson
        from ..course.instructor import grading_appendix, load_instructor_notes

        lesson = load_lesson(args.instructor)
        print(load_instructor_notes(lesson).rstrip() + "\n" + grading_appendix(lesson), end="")
        return 0
    lessons = list_lessons()
    path = course_path(args.course)
    where: dict[str, tuple[str, int]] = {}
    for k, name in enumerate(path.lessons):
        where[name] = (path.part_of(name) or "", k + 1)
    if args.json:
        keys = ("name", "title", "robot", "summary", "objectives", "prerequisites", "minutes",
                "level")
        out: list[dict[str, Any]] = []
        for les in lessons:
            entry = {k: les[k] for k in keys}
            part, order = where.get(les["name"], (None, None))
            entry["part"], entry["order"] = part, order
            out.append(entry)
        print(json.dumps(out, indent=2, ensure_ascii=False))
        return 0
    by_name = {les["name"]: les for les in lessons}
    width = max((len(n) for n in by_name), default=10)
    print(f"{path.title}")
    if path.summary:
        print(f"  {path.summary}")
    for part in path.parts:
        print(f"\n{part.name} — {part.title} ({_minutes(part.minutes)})")
        for step in part.steps:
            mode = "" if step.mode == "hands-on" else f"  ({step.mode})"
            if step.kind == "activity":
                print(f"  {'by hand':<{width}}  {_minutes(step.minutes):>7}  {step.title}{mode}")
                continue
            les = by_name[step.lesson]
            print(f"  {step.lesson:<{width}}  {_minutes(step.minutes):>7}  {_lesson_columns(les)}"
                  f"{mode}")
    if path.unlisted:
        print("\nnot in the path")
        for name in path.unlisted:
            les = by_name[name]
            print(f"  {name:<{width}}  {_minutes(les['minutes']):>7}  {_lesson_columns(les)}")
    return 0
