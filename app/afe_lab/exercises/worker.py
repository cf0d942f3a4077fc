"""The grading worker: one student's file, in a process of its own.

``python -m afe_lab.exercises.worker EXERCISE FILE RESULT.json REPORT.html [--cases F]``
imports the file, grades its class (:func:`~afe_lab.exercises.grading.grade_class`),
writes the grade as JSON and the report page, and exits 0.  Whatever the student's
code does — raise at import or in a step, return NaN, call ``sys.exit`` — the grade says
so; the parent (:mod:`.batch`) handles what the worker cannot report itself (a hang, a
crash of the interpreter, a resource limit).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path

from ..errors import AfeLabError
from .base import Controller, Observer
from .exercise import load_cases_file, load_exercise
from .grade_report import write_grade_report
from .grading import Grade, grade_class
from .loader import StudentCodeError, load_class


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1), encoding="utf-8")
    tmp.replace(path)


def grade_file(exercise_name: str, file: str, result: Path, report: Path,
               cases: str | None = None) -> Grade:
    """Grade one file here; write RESULT.json and REPORT.html."""
    exercise = load_exercise(exercise_name, render=False)
    if cases:
        exercise = exercise.with_cases(load_cases_file(cases, exercise))
    kind = Observer if exercise.kind == "observer" else Controller
    keep: dict = {}
    try:
        cls = load_class(file, kind)
    except StudentCodeError as exc:
        grade = Grade(exercise.name, file, "error", f"does not load: {exc}")
    else:
        try:
            grade = grade_class(exercise, cls, file=file, keep=keep)
        except SystemExit as exc:
            frame = traceback.extract_tb(exc.__traceback__)[-1]
            grade = Grade(exercise.name, file, "error", f"{frame.filename}:{frame.lineno}: "
                          f"the code called sys.exit({exc.code!r})")
    _write_json(result, grade.to_dict())
    sim = keep.get("simulation")
    write_grade_report(report, grade, exercise, keep.get("trace"),
                       sim.scenario if sim is not None else None)
    return grade


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="afe_lab.exercises.worker")
    parser.add_argument("exercise")
    parser.add_argument("file")
    parser.add_argument("result", type=Path)
    parser.add_argument("report", type=Path)
    parser.add_argument("--cases", default=None)
    args = parser.parse_args(argv)
    try:
        grade_file(args.exercise, args.file, args.result, args.report, args.cases)
    except AfeLabError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sys.stdout.flush()
    sys.stderr.flush()
    return 0


if __name__ == "__main__":
    # os._exit: a thread the student's code left running must not keep the process alive
    os._exit(main())
