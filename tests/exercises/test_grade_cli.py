"""The exercise commands through real subprocesses, as an instructor and a student use
them: afe-lab exercises, exercise new, grade (a class's batch with every kind of broken
file), run --controller / --observer, bench --controller."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from submissions import BROKEN, SOLUTION_FILES, SOLUTIONS, write_broken

from afe_lab.exercises import load_exercise
from afe_lab.exercises.grading import column_name
from afe_lab.trace import Trace


def afe_lab(*args: str, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "afe_lab.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def read_grades(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_grading_a_batch_with_broken_files(tmp_path):
    """Each file in its own process: a hang is killed at the time limit, a crash at
    import, an exception in a step, NaN, the wrong shape, sys.exit and a file that reads
    the true plant get a row saying so — and the rest are still graded meanwhile."""
    broken = write_broken(tmp_path)
    ex = load_exercise("afe-update", render=False)
    files = list(map(str, broken.values()))
    out = tmp_path / "grades"
    proc = afe_lab("grade", "afe-update", *files, "--out", str(out), "--timeout", "20",
                   "--jobs", "2")
    assert proc.returncode == 1, proc.stderr
    rows = read_grades(out / "grades.csv")
    assert [r["file"] for r in rows] == files
    columns = [column_name(case, check) for case in ex.all_cases for check in case.checks]
    assert list(rows[0]) == ["file", "exercise", "status", *columns, "message"]
    for row, (name, (_, status, phrase)) in zip(rows, BROKEN.items(), strict=True):
        assert row["status"] == status, (name, row)
        assert phrase in row["message"], (name, row["message"])
        assert all(row[c] == "" for c in columns)  # nothing graded after the failure
    for f in files:
        report = out / Path(f).stem / "report.html"
        assert report.is_file(), report
    assert "time limit" in (out / "hang" / "report.html").read_text()
    assert "0/7 passed" in proc.stderr
    # the hang did not hold the others up: they were graded while it ran
    assert proc.stderr.index("step_exception.py") < proc.stderr.index("hang.py")


def test_a_passing_batch_exits_0_and_an_observer_is_graded(tmp_path):
    solution = SOLUTION_FILES["momentum-observer"]
    copy = tmp_path / "student" / solution.name  # a second file of the same name
    copy.parent.mkdir()
    copy.write_text(solution.read_text())
    proc = afe_lab("grade", "momentum-observer", str(solution), str(copy), "--out",
                   str(tmp_path / "g"))
    assert proc.returncode == 0, proc.stderr
    rows = read_grades(tmp_path / "g" / "grades.csv")
    ex = load_exercise("momentum-observer", render=False)
    columns = [column_name(case, check) for case in ex.all_cases for check in case.checks]
    assert [r["status"] for r in rows] == ["passed", "passed"]
    assert all(r[c] == "pass" for r in rows for c in columns)
    page = (tmp_path / "g" / "momentum_observer-2" / "report.html").read_text()
    assert "passed" in page and "bent-elbow" in page and "plotly" in page
    assert "2/2 passed" in proc.stderr


@pytest.mark.parametrize("args, phrase", [
    (["grade", "nope", "FILE"], "unknown exercise 'nope'"),
    (["grade", "afe-update", "MISSING.py"], "no such file"),
    (["grade", "afe-update", "NOTPY"], "not a Python file"),
    (["grade", "afe-update", "FILE", "--timeout", "0"], "--timeout must be > 0"),
    (["exercise", "new", "nope"], "unknown exercise 'nope'"),
    (["run", "paper-sim1", "--controller", "MISSING.py"], "no such file"),
    (["run", "paper-sim1", "--controller", "FILE:Nope"], "defines no class 'Nope'"),
])
def test_bad_input_is_one_line_and_status_2(args, phrase, tmp_path):
    notpy = tmp_path / "notes.txt"
    notpy.write_text("x")
    mapping = {"FILE": str(SOLUTION_FILES["afe-update"]), "MISSING.py": str(tmp_path / "m.py"),
               "NOTPY": str(notpy), "FILE:Nope": f"{SOLUTION_FILES['afe-update']}:Nope"}
    extra = ["--out", str(tmp_path / "o")] if args[0] in ("run", "grade") else []
    proc = afe_lab(*[mapping.get(a, a) for a in args], *extra, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and phrase in lines[0], lines
    assert not (tmp_path / "o").exists()


def test_exercises_listing_and_a_new_starter(tmp_path):
    proc = afe_lab("exercises", "--json")
    assert proc.returncode == 0
    items = json.loads(proc.stdout)
    assert [i["name"] for i in items] == list(SOLUTION_FILES)
    assert {"name", "title", "kind", "scenario", "summary", "checks", "cases"} <= set(items[0])
    plain = afe_lab("exercises").stdout
    assert "momentum-observer" in plain and "[observer, paper-singular]" in plain
    work = tmp_path / "mywork"
    proc = afe_lab("exercise", "new", "force-loop", "--out", str(work))
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in work.iterdir()) == ["force-loop.ipynb", "force-loop.md",
                                                      "force-loop.py"]
    assert "afe-lab grade force-loop" in proc.stderr
    again = afe_lab("exercise", "new", "force-loop", "--out", str(work))
    assert again.returncode == 2 and "exists (--force overwrites)" in again.stderr
    assert afe_lab("exercise", "new", "force-loop", "--out", str(work), "--force").returncode == 0


def test_run_with_a_controller_writes_the_usual_outputs(tmp_path):
    """The same files as a built-in run, and the same numbers as the built-in sampled law."""
    mine, ref = tmp_path / "mine", tmp_path / "ref"
    proc = afe_lab("run", "paper-sim1", "--controller", str(SOLUTIONS / "reference_afe.py"),
                   "--set", "sim.duration=4", "--out", str(mine))
    assert proc.returncode == 1, proc.stderr  # 4 s: the lesson's 15–20 s checks cannot pass
    assert afe_lab("run", "paper-sim1", "--set", "sim.duration=4", "--set",
                   "sim.control=sampled", "--out", str(ref)).returncode == 1
    for name in ("trace.csv", "joints.csv", "summary.json", "report.html"):
        assert (mine / name).is_file(), name
    a, b = Trace.from_csv(mine / "trace.csv"), Trace.from_csv(ref / "trace.csv")
    assert a.columns == b.columns
    assert np.max(np.abs(a.array() - b.array())) < 1e-6
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (mine, ref))
    assert [c["name"] for c in sa["checks"]] == [c["name"] for c in sb["checks"]]
    assert sa["status"] == "completed"


def test_run_with_an_observer_and_with_a_failing_controller(tmp_path):
    proc = afe_lab("run", "paper-singular", "--observer", str(SOLUTION_FILES["momentum-observer"]),
                   "--set", "sim.duration=3", "--out", str(tmp_path / "o"))
    trace = Trace.from_csv(tmp_path / "o" / "trace.csv")
    assert "f_x_hat_mob" in trace.columns and proc.returncode in (0, 1)
    assert "completed" in proc.stderr
    broken = write_broken(tmp_path, ["step_exception.py"])["step_exception.py"]
    proc = afe_lab("run", "paper-sim1", "--controller", str(broken), "--out",
                   str(tmp_path / "e"))
    assert proc.returncode == 1
    assert "step_exception.py:7: ZeroDivisionError" in proc.stderr
    summary = json.loads((tmp_path / "e" / "summary.json").read_text())
    assert summary["status"] == "error" and "Traceback" not in proc.stderr


def test_bench_prints_the_real_time_factor_of_a_python_controller():
    proc = afe_lab("bench", "paper-sim1", "--controller", str(SOLUTIONS / "reference_afe.py"),
                   "--set", "sim.duration=2")
    assert proc.returncode == 0, proc.stderr
    assert "real-time factor" in proc.stdout and "your step" in proc.stdout
    assert "2000 steps (completed)" in proc.stdout
    lab = re.search(r"in the lab +([\d.]+) µs of CPU per step beside the built-in law .*: "
                    r"([\d.]+)x real time", proc.stdout)
    assert lab and float(lab.group(1)) > 0 and float(lab.group(2)) > 0, proc.stdout
