"""Scenario errors on the command line, and the compiled kernel's cache key (the
scenario tests are in tests/config/)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from afe_lab.model.jit import KERNEL_MODULES

ROOT = Path(__file__).resolve().parents[1]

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


def test_every_compiled_module_is_in_the_cache_key():
    app = ROOT / "app" / "afe_lab"
    compiled = {p.stem for p in app.glob("*.py") if "@njit" in p.read_text()}
    assert compiled <= set(KERNEL_MODULES)
