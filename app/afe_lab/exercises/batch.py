"""Grading many files: each in its own process (:mod:`.worker`) with a time limit and
resource limits, the rest graded whatever one of them does.

Per file, the worker runs under ``resource.setrlimit``: CPU time (the time limit + 10 s),
address space (``memory_mb``), file size (512 MB) and no core dumps, in a new session
(so a hang is killed with everything it started), in a scratch folder of its own.  A
worker that outlives the time limit is killed and graded "timeout"; one that dies
without writing its grade is graded "crashed" with its exit status and the end of its
output.  Then ``OUT/grades.csv`` (file, exercise, status, one column per check of every
case, message) and ``OUT/<file>/report.html`` per file.

This is isolation for a class's batch, not a sandbox: student code runs with the
instructor's rights.  Grade only files you were given, from the command line.
"""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import AfeLabError
from .exercise import Exercise, load_cases_file, load_exercise
from .grade_report import write_grade_report
from .grading import Grade, column_name
from .runner import warm_up

_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])  # the folder holding afe_lab
_LOG_TAIL = 4000


@dataclass
class Limits:
    """What a grading process may use."""

    timeout_s: float = 300.0
    """Wall-clock time for all the cases of one file [s]."""
    memory_mb: int = 2048
    """Address space [MB]; a grading process needs about 230 MB resident and runs in
    1 GB of address space."""
    file_mb: int = 512
    """Largest file the process may write [MB]."""


def _apply_limits(limits: Limits) -> Callable[[], None]:
    def apply() -> None:  # runs in the child, before it executes anything
        import resource

        cpu = int(limits.timeout_s) + 10
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        memory = limits.memory_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        size = limits.file_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    return apply


def _folders(files: Sequence[Path], out: Path) -> list[Path]:
    """One output folder per file, named after it (``name``, ``name-2``, … if repeated)."""
    seen: dict[str, int] = {}
    folders = []
    for f in files:
        stem = f.stem or "file"
        seen[stem] = seen.get(stem, 0) + 1
        folders.append(out / (stem if seen[stem] == 1 else f"{stem}-{seen[stem]}"))
    return folders


@dataclass
class _Job:
    file: Path
    folder: Path
    process: subprocess.Popen | None = None
    started: float = 0.0
    log: object = None
    grade: Grade | None = None


def _env() -> dict[str, str]:
    env = dict(os.environ)
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([_PACKAGE_ROOT, *[p for p in paths
                                                          if p != _PACKAGE_ROOT]])
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _start(job: _Job, exercise: str, limits: Limits, cases: str | None) -> None:
    job.folder.mkdir(parents=True, exist_ok=True)
    scratch = job.folder / "scratch"
    scratch.mkdir(exist_ok=True)
    for old in ("grade.json", "report.html", "output.txt"):
        (job.folder / old).unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "afe_lab.exercises.worker", exercise,
           str(job.file.resolve()), str((job.folder / "grade.json").resolve()),
           str((job.folder / "report.html").resolve())]
    if cases:
        cmd += ["--cases", str(Path(cases).resolve())]
    job.log = open(job.folder / "output.txt", "wb")  # noqa: SIM115 - closed in _finish
    job.process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=job.log,
                                   stderr=subprocess.STDOUT, cwd=scratch, env=_env(),
                                   start_new_session=True, preexec_fn=_apply_limits(limits))
    job.started = time.monotonic()


def _kill(process: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    process.wait()


def _output_tail(folder: Path) -> str:
    try:
        data = (folder / "output.txt").read_bytes()
    except OSError:
        return ""
    return data[-_LOG_TAIL:].decode("utf-8", "replace")


def _finish(job: _Job, exercise: Exercise, timed_out: bool, limits: Limits) -> Grade:
    assert job.process is not None  # a started job
    job.log.close()  # type: ignore[attr-defined]
    result = job.folder / "grade.json"
    file = str(job.file)
    if result.is_file() and not timed_out:
        import json

        grade = Grade.from_dict(json.loads(result.read_text(encoding="utf-8")))
        grade.file = file
        return grade
    tail = _output_tail(job.folder)
    code = job.process.returncode
    if timed_out:
        grade = Grade(exercise.name, file, "timeout",
                      f"killed after the time limit of {limits.timeout_s:g} s")
    elif code is not None and code < 0:
        name = signal.Signals(-code).name
        why = {"SIGXCPU": "the CPU-time limit", "SIGKILL": "killed (out of memory?)",
               "SIGSEGV": "a segmentation fault"}.get(name, name)
        grade = Grade(exercise.name, file, "crashed", f"the process died: {why}")
    else:
        last = [ln for ln in tail.strip().splitlines() if ln.strip()]
        grade = Grade(exercise.name, file, "crashed",
                      f"the process exited with status {code} without a grade"
                      + (f": {last[-1]}" if last else ""))
    write_grade_report(job.folder / "report.html", grade, exercise, log=tail)
    return grade


def grade_files(exercise_name: str, files: Sequence[str | Path], out: str | Path,
                limits: Limits | None = None, jobs: int = 1, cases: str | None = None,
                progress: Callable[[Grade], None] | None = None) -> list[Grade]:
    """Grade each file in its own process, ``jobs`` at a time; write OUT/grades.csv and
    a report per file; return the grades in the order of ``files``.  Bad input (an
    unknown exercise, a missing file, a bad cases file) raises before anything runs."""
    limits = limits or Limits()
    if limits.timeout_s <= 0:
        raise AfeLabError(f"--timeout must be > 0 s, got {limits.timeout_s:g}")
    exercise = load_exercise(exercise_name, render=False)
    if cases:
        exercise = exercise.with_cases(load_cases_file(cases, exercise))
    paths = [Path(f) for f in files]
    if not paths:
        raise AfeLabError("no files to grade")
    for p in paths:
        if not p.is_file():
            raise AfeLabError(f"{p}: no such file")
        if p.suffix != ".py":
            raise AfeLabError(f"{p}: not a Python file (.py)")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    warm_up()  # compile once, here, not in every worker at once
    queue = [_Job(p, folder) for p, folder in zip(paths, _folders(paths, out), strict=True)]
    pending, running = list(queue), []
    try:
        while pending or running:
            while pending and len(running) < max(int(jobs), 1):
                job = pending.pop(0)
                _start(job, exercise.name, limits, cases)
                running.append(job)
            time.sleep(0.05)
            for job in list(running):
                assert job.process is not None
                late = time.monotonic() - job.started > limits.timeout_s
                if job.process.poll() is None and not late:
                    continue
                if job.process.poll() is None:
                    _kill(job.process)
                job.grade = _finish(job, exercise, late and job.process.returncode != 0,
                                    limits)
                running.remove(job)
                if progress is not None:
                    progress(job.grade)
    finally:
        for job in running:
            if job.process is not None and job.process.poll() is None:
                _kill(job.process)
    grades = [job.grade for job in queue if job.grade is not None]
    write_grades_csv(out / "grades.csv", grades, exercise)
    return grades


def write_grades_csv(path: Path, grades: Sequence[Grade], exercise: Exercise) -> None:
    """file, exercise, status, one column per (case, check), message."""
    columns = [column_name(case, check) for case in exercise.all_cases
               for check in case.checks]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["file", "exercise", "status", *columns, "message"])
        for g in grades:
            cells = g.check_cells(exercise)
            writer.writerow([g.file, g.exercise, g.status, *(cells.get(c, "") for c in columns),
                             g.message])
