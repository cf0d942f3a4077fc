"""The lessons through the command line: `afe-lab lessons [--json]` and `afe-lab run
LESSON` (the lessons themselves are tested in tests/course/, their metrics in
tests/analysis/)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from afe_lab import cli
from afe_lab.course.figures import report_figures
from lesson_runs import GOOD_TOML, main_run, write_lesson


def test_afe_lab_lessons_names_the_bad_file(tmp_path: Path, monkeypatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import afe_lab.course.catalog as lessons_module

    path = write_lesson(tmp_path / "99-bad", GOOD_TOML.replace('summary = "s"', 'sumary = "s"'))
    monkeypatch.setattr(lessons_module, "available_scenarios", lambda: {"bad": path})
    assert cli.main(["lessons"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and str(path) in err and "lesson.sumary" in err
    assert "\n" not in err


# ----------------------------------------------------------------- outputs


def test_report_figures_and_run_command(tmp_path: Path) -> None:
    from afe_lab.report.run_report import write_report

    sim, trace, summary = main_run("paper-afe-bandwidth")
    figs = report_figures(sim.scenario, trace)
    assert len(figs) == 3  # the lesson's plots, the Bode plot, Fig. 10a
    out = tmp_path / "report.html"
    write_report(out, trace, summary, title="t", figures=figs)
    assert "Bode plot" in out.read_text(encoding="utf-8")
    assert "Fig. 10a" in out.read_text(encoding="utf-8")
    rc = cli.main(["run", "paper-afe-bandwidth", "--out", str(tmp_path / "run"), "--quiet",
                   "--no-report"])
    data = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert rc == 0 and data["metrics"]["afe_bandwidth_rad_s"] > 100
    assert all(c["passed"] for c in data["checks"])


def test_run_lesson_with_extra_metrics_from_the_shell(tmp_path: Path) -> None:
    """`afe-lab run` in a fresh process knows the lesson metrics (the registry is explicit:
    nothing depends on which module happened to be imported)."""
    exe = shutil.which("afe-lab")
    cmd = [exe] if exe else [sys.executable, "-m", "afe_lab.cli"]
    proc = subprocess.run([*cmd, "run", "paper-force-bandwidth", "--out", str(tmp_path),
                           "--quiet", "--no-report"], capture_output=True, text=True,
                          timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["metrics"]["force_loop_bandwidth_rad_s"] > 5
