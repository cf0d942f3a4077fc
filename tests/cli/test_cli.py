"""Tests for afe_lab.cli: user errors are one line ``error: …`` with exit status 2, the
commands' output, ``python -m afe_lab(.cli)``, and a parser that imports nothing heavy."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from afe_lab import cli
from afe_lab.course.catalog import lesson_names, list_lessons


@pytest.mark.parametrize("args", [
    ["run", "paper-sim9", "--out", "OUT"],
    ["run", "paper-sim1", "--set", "sim.dt=0", "--out", "OUT"],
    ["run", "paper-sim1", "--set", "gains.nope=1", "--out", "OUT"],
    ["run", "MISSING.toml", "--out", "OUT"],
])
def test_cli_errors_are_one_line_without_traceback(args, tmp_path):
    args = [str(tmp_path / "o") if a == "OUT" else a for a in args]
    args = [str(tmp_path / a) if a == "MISSING.toml" else a for a in args]
    proc = subprocess.run([sys.executable, "-m", "afe_lab.cli", *args], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("command", ["run", "bench"])
def test_a_set_without_equals_is_one_error_line(command: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([command, "paper-sim1", "--set", "nonsense"]) == 2
    err = capsys.readouterr().err
    assert err == "error: nonsense: an override must be KEY=VALUE, e.g. gains.K_F=0.01\n"


def test_cli_refuses_a_bad_spec(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    from afe_lab.cli import main

    assert main(["sweep", "paper-sim1", "--grid", "gains.K_F=0:1:3:log",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "log scale" in err and "Traceback" not in err


def test_lessons_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["lessons", "--json"]) == 0
    items = json.loads(capsys.readouterr().out)
    assert [i["name"] for i in items] == lesson_names()
    for item in items:
        assert set(item) == {"name", "title", "robot", "summary", "objectives",
                             "prerequisites", "minutes", "level", "part", "order"}
        assert item["title"] and item["summary"] and item["robot"]
    assert {i["name"]: i for i in list_lessons()}["paper-sim1"]["robot"] == "scara"


def test_help_lists_every_command_in_order(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "{serve,run,lessons,exercises,exercise,grade,sweep,bench,schema}" in out


@pytest.mark.parametrize("module", ["afe_lab", "afe_lab.cli"])
def test_python_dash_m(module: str) -> None:
    proc = subprocess.run([sys.executable, "-m", module, "sweep", "--help"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: afe-lab sweep")


def test_the_parser_imports_nothing_heavy() -> None:
    """Building the parser imports no more than ``import afe_lab`` does, apart from the
    CLI's own modules and the constants of the sweep map: no plotly, viser, Dask, server,
    sweep machinery or report figures."""
    code = ("import sys, afe_lab; before = set(sys.modules); import afe_lab.cli; "
            "afe_lab.cli.build_parser(); print('\\n'.join(sorted(set(sys.modules) - before)))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, check=True)
    new = set(proc.stdout.split())
    # import afe_lab loads nothing itself: the sweep map's constants bring its config
    # helpers (no numpy)
    allowed_afe = {"afe_lab.report", "afe_lab.report.sweep_map", "afe_lab.config",
                   "afe_lab.config.values", "afe_lab.config.toml_text", "afe_lab.errors"}
    afe = {m for m in new if m.startswith("afe_lab.") and not m.startswith("afe_lab.cli")}
    assert afe <= allowed_afe, afe
    heavy = ("plotly", "viser", "dask", "distributed", "pinocchio", "numba", "numpy")
    assert not {m for m in new if m.split(".")[0] in heavy}


def test_run_prints_numbers_and_the_report_sets_the_paper_beside(tmp_path) -> None:
    """`afe-lab run` prints each check's value as a number (no ``np.float64(…)``), and a
    paper lesson's report.html has the section "The paper beside afe-lab"."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "afe_lab", "run", "paper-force-bandwidth",
                           "--out", str(out)], capture_output=True, text=True, timeout=900,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert "np.float64" not in proc.stderr and "float64" not in proc.stderr
    assert "[ok  ] bandwidth ≈ K_e K_F: 1.02702 (limit 0.8 … 1.2)" in proc.stderr
    report = (out / "report.html").read_text(encoding="utf-8")
    assert "The paper beside afe-lab" in report and "33.11 rad/s (5.27 Hz)" in report
    assert "Fig. 10a" in report
