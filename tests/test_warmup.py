"""afe_lab.warmup: the kernel made ready before a first run (on an empty cache, half of
it compiled by a helper process), coordinated between processes by file locks."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter

from afe_lab import warmup
from afe_lab.simulation import Simulation


def test_a_warm_cache_needs_nothing() -> None:
    assert warmup.kernel_cached()
    assert warmup.ensure_compiled() == "cached"


def test_the_helper_process_builds_its_half_and_exits() -> None:
    # on a warm cache the helper loads its half (no compiling) and leaves the step alone
    proc = subprocess.run([sys.executable, "-m", "afe_lab.warmup", "plant"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr


def test_a_half_held_by_another_process_is_left_to_it() -> None:
    code = ("import sys; from afe_lab import warmup\n"
            "with warmup._locked('part-control', wait=False) as mine: print(mine)\n")
    with warmup._locked("part-control") as held:
        assert held
        other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                               timeout=120, check=True).stdout.strip()
    assert other == "False"  # the other process would take the plant half instead
    free = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=True).stdout.strip()
    assert free == "True"


def test_compiling_a_half_from_python_gives_the_step_its_specialisation() -> None:
    # the halves are compiled by calling them from Python; the step must find exactly
    # those specialisations in the cache, not compile others: one cached overload each
    from afe_lab.model.jit import cache_dir

    warmup.compile_part("control")
    warmup.compile_part("plant")
    Simulation("paper-sim1", {"sim.duration": 0.01}).run()
    for name in ("controller.control_law_into", "plant.plant_rhs_into",
                 "observers.observers_rhs_into"):
        # one folder per source location (an installed copy has its own): one overload each
        files = list(cache_dir().rglob(f"{name}-*.nbc"))
        folders = Counter(f.parent for f in files)
        assert files and set(folders.values()) == {1}, files


def test_the_helper_compiles_the_csv_writer_a_long_table_uses() -> None:
    # the helper compiles the writer by formatting one value; a long run's table (a
    # slice of the trace, in blocks) must find that specialisation, not compile another
    import numpy as np

    from afe_lab.float_text import COMPILED_MIN_VALUES, format_rows
    from afe_lab.model.jit import cache_dir

    warmup.compile_writer()
    trace = Simulation("paper-sim1", {"sim.duration": 2.0}).run().array()
    assert trace.size >= COMPILED_MIN_VALUES
    format_rows(trace[:, [0, 2, 3]])  # columns picked out, as trace.csv's are
    format_rows(np.ascontiguousarray(trace[:5000, :7]))
    files = list(cache_dir().rglob("float_text_compiled.format_cells_into-*.nbc"))
    folders = Counter(f.parent for f in files)
    assert files and set(folders.values()) == {1}, files


def test_on_one_core_the_warm_up_compiles_the_writer_itself(monkeypatch) -> None:
    # no helper process (parallel=False, or one core): this process builds the step and
    # then the writer; with a helper, the helper compiles the writer (above)
    done: list[str] = []
    monkeypatch.setattr(warmup, "kernel_cached", lambda: False)
    monkeypatch.setattr(warmup, "build", lambda first, step=True: done.append(f"build {first}"))
    monkeypatch.setattr(warmup, "compile_writer", lambda: done.append("writer"))
    assert warmup.ensure_compiled(parallel=False) == "compiled"
    assert done == ["build control", "writer"]
