"""``afe-lab grade NAME FILE... [--out DIR] [--timeout S]``: each file graded in a
process of its own (time and resource limits) on the exercise and its held-out cases;
DIR/grades.csv and DIR/<file>/report.html.  Exit 0 if every file passed, 1 if any
failed, 2 on bad input."""

from __future__ import annotations

import argparse
import os
import sys


def add_parser(commands: argparse._SubParsersAction) -> None:
    """The ``grade`` sub-command and its options."""
    p = commands.add_parser("grade", help="grade students' files on an exercise")
    p.add_argument("name", help="the exercise (afe-lab exercises)")
    p.add_argument("files", nargs="+", metavar="FILE", help="students' .py files")
    p.add_argument("--out", default="grades", help="output folder (default ./grades)")
    p.add_argument("--timeout", type=float, default=300.0,
                   help="wall-clock limit per file, all cases [s] (default 300)")
    p.add_argument("--memory", type=int, default=2048,
                   help="address-space limit per file [MB] (default 2048)")
    p.add_argument("--jobs", type=int, default=None,
                   help="files graded at once (default: the cores, at most 4)")
    p.add_argument("--cases", default=None, metavar="TOML",
                   help="more held-out [[cases]] (an instructor's private file)")
    p.set_defaults(func=cmd_grade)


def cmd_grade(args: argparse.Namespace) -> int:
    """Grade, print one line per file, write the outputs; the exit status."""
    from ..exercises.batch import Limits, grade_files

    jobs = args.jobs or min(os.cpu_count() or 1, 4)

    def show(grade) -> None:  # type: ignore[no-untyped-def]
        print(f"{grade.status:8s} {grade.file}: {grade.message}", file=sys.stderr)

    grades = grade_files(args.name, args.files, args.out,
                         Limits(timeout_s=args.timeout, memory_mb=args.memory), jobs,
                         args.cases, progress=show)
    passed = sum(g.passed for g in grades)
    print(f"{passed}/{len(grades)} passed; wrote {args.out}/grades.csv and a report.html "
          "per file", file=sys.stderr)
    return 0 if passed == len(grades) else 1
