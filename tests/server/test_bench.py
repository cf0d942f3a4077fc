"""``afe-lab bench --clients``: the lab under simulated students, as a subprocess — a
row per class size whose figures are read from the students' side and the server's
(no figure is asserted against a speed: benchmarks print, tests check behaviour)."""

from __future__ import annotations

import re
import subprocess
import sys


def test_the_server_bench_prints_a_row_per_class_size() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "afe_lab.cli", "bench", "--clients", "1", "2",
         "--seconds", "2", "--processes", "1"],
        capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    head = next(i for i, line in enumerate(lines) if line.lstrip().startswith("clients"))
    assert "step µs" in lines[head] and "plots/s/client" in lines[head]
    rows = [line.split() for line in lines[head + 2:] if line.strip()]
    assert [r[0] for r in rows] == ["1", "2"]
    for r in rows:
        plots_per_s = float(r[8])
        step_us = float(r[12])
        assert plots_per_s > 1.0  # the students received plot updates
        assert 0.5 < step_us < 1e4  # the sessions stepped, and their CPU was measured
        assert re.fullmatch(r"\d+(\.\d+)?", r[3])  # min RTF


def test_more_students_than_the_lab_processes_hold_is_refused_before_it_starts() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "afe_lab.cli", "bench", "--clients", "1", "31",
         "--seconds", "1", "--processes", "1"],
        capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert lines == ["error: --clients: 31 students do not fit 1 lab process of 30 each "
                     "(at most 30; more with --processes)"], lines
    assert "clients  procs" not in done.stdout  # nothing was measured
