"""The course through the command line, in real subprocesses: ``afe-lab lessons`` grouped
by the recommended path (``--json`` with the course fields, ``--instructor NAME``), and
``afe-lab run LESSON --worksheet --student NAME --predictions FILE``."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from afe_lab.course.worksheet import read_worksheet_data


def afe_lab(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("afe-lab")
    cmd = [exe] if exe else [sys.executable, "-m", "afe_lab.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=900,
                          check=False, cwd=cwd)


def test_lessons_are_listed_along_the_path() -> None:
    proc = afe_lab("lessons")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    heads = [ln.split(" — ")[0] for ln in lines if ln and not ln.startswith(" ")]
    assert heads[1:] == ["pre-lab", "lab", "homework", "advanced"]
    lab = lines.index(next(ln for ln in lines if ln.startswith("lab — ")))
    order = [ln.split()[0] for ln in lines[lab + 1: lab + 7]]
    assert order == ["paper-sim1", "paper-afe-bandwidth", "paper-force-bandwidth",
                     "excitation", "estimators", "gain-condition"]
    sim1 = next(ln for ln in lines if ln.strip().startswith("paper-sim1"))
    assert "20 min" in sim1 and "core" in sim1 and "[scara]" in sim1
    assert "(discussion)" in next(ln for ln in lines if ln.strip().startswith("gain-condition"))
    assert any(ln.strip().startswith("by hand") and "(10)" in ln for ln in lines)


def test_lessons_json_has_the_course_fields() -> None:
    proc = afe_lab("lessons", "--json")
    assert proc.returncode == 0, proc.stderr
    items = {i["name"]: i for i in json.loads(proc.stdout)}
    spring = items["virtual-spring"]
    assert spring["robot"] == "one-link" and spring["level"] == "introductory"
    assert spring["minutes"] == 20 and spring["part"] == "pre-lab" and spring["order"] == 1
    assert spring["objectives"] and spring["prerequisites"]
    assert items["errata"]["part"] == "advanced"
    assert all({"name", "title", "robot", "summary"} <= set(i) for i in items.values())


def test_instructor_notes_on_request_only() -> None:
    proc = afe_lab("lessons", "--instructor", "virtual-spring")
    assert proc.returncode == 0, proc.stderr
    assert "## Misconceptions" in proc.stdout and "## Solutions" in proc.stdout
    assert "How the predict tasks are graded" in proc.stdout
    assert "push-the-tool" in proc.stdout
    assert "Misconceptions" not in afe_lab("lessons").stdout
    bad = afe_lab("lessons", "--instructor", "no-such-lesson")
    assert bad.returncode == 2 and bad.stderr.startswith("error: ")
    assert len(bad.stderr.strip().splitlines()) == 1


def test_run_writes_the_worksheet(tmp_path: Path) -> None:
    preds = tmp_path / "predictions.toml"
    preds.write_text('force-loop-bandwidth = 10\npush-the-tool = "200 rad/s"\n'
                     'slow-estimator = "c"\n', encoding="utf-8")
    out = tmp_path / "out"
    proc = afe_lab("run", "virtual-spring", "--out", str(out), "--no-report", "--student",
                   "Ada Lovelace", "--predictions", str(preds))
    assert proc.returncode == 0, proc.stderr  # the lesson's own checks pass
    assert "running preset 'push-the-tool'" in proc.stderr
    sheet = out / "worksheet-Ada-Lovelace.html"
    assert sheet.is_file() and (out / "summary.json").is_file()
    data = read_worksheet_data(sheet.read_text(encoding="utf-8"))
    tasks = {t["name"]: t for t in data["tasks"]}
    assert data["student"] == "Ada Lovelace"
    assert tasks["force-loop-bandwidth"]["status"] == "right"
    assert tasks["push-the-tool"]["status"] == "right"
    assert tasks["slow-estimator"]["status"] == "wrong"
    assert tasks["runaway-rate"]["status"] == "no prediction"
    presets = [r["preset"] for r in data["runs"]]
    assert presets[0] == "" and {"push-the-tool", "printed-sign", "runaway-rate"} <= set(presets)


def test_worksheet_errors_are_one_line_before_the_run(tmp_path: Path) -> None:
    bad = tmp_path / "p.toml"
    bad.write_text('force-loop-bandwidth = "fast"\n', encoding="utf-8")
    proc = afe_lab("run", "virtual-spring", "--out", str(tmp_path / "o"), "--predictions",
                   str(bad))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"error: {bad}: force-loop-bandwidth: ")
    assert not (tmp_path / "o" / "summary.json").exists()  # refused before running
    scenario = tmp_path / "plain.toml"
    scenario.write_text('title = "no lesson"\n[sim]\nduration = 0.01\n', encoding="utf-8")
    proc = afe_lab("run", str(scenario), "--out", str(tmp_path / "o2"), "--worksheet")
    assert proc.returncode == 2 and "[lesson]" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
