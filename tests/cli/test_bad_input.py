"""Every bad input to the command line is one line ``error: …`` on stderr, exit status 2,
no traceback: RecursionError and MemoryError included (a TOML nested 5000 deep, a huge
check expression, NaN, a negative noise seed, 1e308 amplitudes, a trace too large to
preallocate, unknown keys).  Each case runs ``afe-lab run`` in a real subprocess."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

DEEP = 5000
SINE = '[signals.force.x]\ntype = "sine"\noffset = 10.0\nomega = 1.0\n'

FILES = {
    "nested-array": ("toml", f"a = {'[' * DEEP}{']' * DEEP}\n"),
    "nested-table": ("toml", f"a = {'{b = ' * DEEP}1{'}' * DEEP}\n"),
    "huge-expression": ("checks[0].expr", 'extends = "paper-sim1"\n[[checks]]\nname = "x"\n'
                        f'expr = "{"+".join(["f_x"] * 50000)}"\nmax = 1.0\n'),
    "deep-expression": ("checks[0].expr", 'extends = "paper-sim1"\n[[checks]]\nname = "x"\n'
                        f'expr = "{"(" * 240}f_x{")" * 240}"\nmax = 1.0\n'),
    "nan-gain": ("gains.K_F", 'extends = "paper-sim1"\n[gains]\nK_F = nan\n'),
    "inf-stiffness": ("environment.stiffness",
                      'extends = "paper-sim1"\n[environment]\nstiffness = inf\n'),
    "negative-seed": ("disturbances.noise.seed", 'extends = "paper-sim1"\n'
                      "[disturbances.noise]\nenabled = true\nseed = -1\n"),
    "huge-amplitude": ("signals.force.x.amplitude",
                       f'extends = "paper-sim1"\n{SINE}amplitude = 1e308\n'),
    "huge-gain": ("gains.Lambda", 'extends = "paper-sim1"\n[gains]\nLambda = 1e308\n'),
    "huge-trace": ("sim.duration", 'extends = "paper-sim1"\n[sim]\nduration = 1e5\n'
                   "dt = 1e-6\n"),
    "huge-log-every": ("sim.log_every", 'extends = "paper-sim1"\n[sim]\n'
                       "log_every = 1000000000000000000000000000000\n"),
    "huge-noise-rate": ("disturbances.noise.rate", 'extends = "paper-sim1"\n'
                        "[disturbances.noise]\nenabled = true\nrate = 1e300\n"),
    "unknown-key": ("nonsense", 'extends = "paper-sim1"\nnonsense = 1\n'),
    "not-utf8": ("scenario", None),
}

OVERRIDES = {
    "set-nested": ("gains.K_F=" + "[" * DEEP + "]" * DEEP, "nested too deeply"),
    "set-nan": ("gains.K_F=nan", "gains.K_F"),
    "set-seed": ("disturbances.noise.seed=-1", "disturbances.noise.seed"),
    "set-huge-dt": ("sim.dt=1e-9", "sim.duration"),
}


def run_cli(*args: str, tmp: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "afe_lab.cli", "run", *args, "--out",
                           str(tmp / "out"), "--no-report"], capture_output=True, text=True,
                          timeout=300)


def assert_one_error_line(proc: subprocess.CompletedProcess[str], *words: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr[-2000:]
    line = lines[0]
    assert line.startswith("error: ") and len(line) <= 500, line
    for w in words:
        assert w in line, line
    return line


@pytest.mark.parametrize("case", sorted(FILES))
def test_a_bad_file_is_one_line(case: str, tmp_path: Path) -> None:
    key, text = FILES[case]
    path = tmp_path / f"{case}.toml"
    if text is None:
        path.write_bytes(b'title = "\xff\xfe"\n')
    else:
        path.write_text(text)
    assert_one_error_line(run_cli(str(path), tmp=tmp_path), key)
    assert not (tmp_path / "out").exists(), "a refused scenario wrote output"


@pytest.mark.parametrize("case", sorted(OVERRIDES))
def test_a_bad_override_is_one_line(case: str, tmp_path: Path) -> None:
    override, word = OVERRIDES[case]
    assert_one_error_line(run_cli("paper-sim1", "--set", override, tmp=tmp_path), word)


def test_an_unwritable_output_folder_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    proc = subprocess.run([sys.executable, "-m", "afe_lab.cli", "run", "paper-sim1",
                           "--set", "sim.duration=0.01", "--out", str(blocker / "out"),
                           "--no-report"], capture_output=True, text=True, timeout=300)
    assert_one_error_line(proc, str(blocker))
