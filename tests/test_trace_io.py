"""A trace's files: trace.csv and joints.csv read back bit for bit (and byte for byte as
the per-value ``repr`` writer wrote them), Parquet too, and ``afe-lab run`` writes the
same tables whether it streams them during the run or writes them at the end."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from afe_lab.float_text import format_rows, scalar_text
from afe_lab.simulation import Simulation
from afe_lab.trace import Trace


def repr_writer(data: np.ndarray) -> bytes:
    """The writer Trace.to_csv used to be: one Python call per value."""
    return "".join(",".join(scalar_text(v) for v in row) + "\n"
                   for row in data.tolist()).encode()


def awkward_values(rng: np.random.Generator) -> np.ndarray:
    """Values that are hard to print: every exponent, random bit patterns, short
    decimals, integers, powers of two and ten and their neighbours, ties, zeros,
    non-finite values."""
    parts = [
        rng.standard_normal(20_000) * 10.0 ** rng.integers(-12, 18, 20_000),
        rng.integers(0, 2**63, 20_000, dtype=np.uint64).view(np.float64),
        np.concatenate([np.round(rng.standard_normal(2_000) * 1000, k) for k in range(8)]),
        np.arange(-500, 500) * 1e-3, np.arange(20_000) * 1e-3,
        rng.integers(-10**6, 10**6, 2_000).astype(float),
        10.0 ** rng.uniform(-300, 300, 10_000) * rng.choice([-1, 1], 10_000),
        10.0 ** np.arange(-20, 20), np.nextafter(10.0 ** np.arange(-20, 20), np.inf),
        np.nextafter(10.0 ** np.arange(-20, 20), -np.inf), 2.0 ** np.arange(-100, 100),
        np.nextafter(2.0 ** np.arange(-100, 100), 0),
        np.array([0.0, -0.0, 1e15, -1e15, 1e15 + 1, 2e15, 1e16, 9007199254740993.0,
                  1 + 2**-17, 2.0**-24, 109547203663753.375, 5e-324, 2.2250738585072014e-308,
                  1.7976931348623157e308, 1e-4, 1e-5, 0.1, 0.30000000000000004, 1 / 3,
                  np.inf, -np.inf, np.nan]),
    ]
    x = np.concatenate(parts)
    return x[: x.size // 6 * 6].reshape(-1, 6)


@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
@pytest.mark.parametrize("seed", [0, 1])
def test_both_writers_print_what_repr_printed(seed: int, compiled: bool) -> None:
    data = awkward_values(np.random.default_rng(seed))
    assert format_rows(data, compiled=compiled) == repr_writer(data)


@pytest.mark.parametrize("width", [1, 3, 7])
def test_the_compiled_writer_hands_repr_the_values_it_cannot_decide(width: int) -> None:
    """Out of range (repr prints them), ties, and the rest: every cell of a row, the
    first and the last of the table, runs of them, at every position of a row."""
    rng = np.random.default_rng(width)
    hard = np.array([1e-300, 5e-324, 1.7976931348623157e308, -2.5e290, 109547203663753.375,
                     9007199254740993.0, np.nan, -np.inf])
    easy = rng.standard_normal(40)
    cells = np.concatenate([hard, easy, np.repeat(hard[:3], width), easy, hard[::-1]])
    data = cells[: cells.size // width * width].reshape(-1, width)
    assert format_rows(data, compiled=True) == repr_writer(data) == \
        format_rows(data, compiled=False)
    tiny = np.full((5, width), 1e-290)  # nothing the compiled writer prints itself
    assert format_rows(tiny, compiled=True) == repr_writer(tiny)


def test_the_compiled_writers_python_body_prints_the_same(tmp_path) -> None:
    """With AFE_LAB_NO_JIT=1 the compiled writer's functions run as plain Python: the
    same bytes (the shared arithmetic of afe_lab.float_digits means the same on one
    value as on arrays)."""
    code = textwrap.dedent("""
        import sys
        import numpy as np
        sys.path.insert(0, sys.argv[1])
        from test_trace_io import awkward_values, repr_writer
        from afe_lab.float_text import format_rows
        from afe_lab.model.jit import JIT_ENABLED
        rng = np.random.default_rng(5)
        rows = awkward_values(rng)
        picked = rng.choice(len(rows) - 4, 400, replace=False)
        data = np.concatenate([rows[picked], rows[-4:]])  # the special values are last
        print(JIT_ENABLED, format_rows(data, compiled=True) == repr_writer(data))
    """)
    done = subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)],
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "AFE_LAB_NO_JIT": "1"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "True"]


def test_a_large_table_takes_the_compiled_writer_a_small_one_numpy(monkeypatch) -> None:
    from afe_lab import float_text

    calls: list[int] = []
    real = float_text._compiled_rows
    monkeypatch.setattr(float_text, "_compiled_rows",
                        lambda flat, width: calls.append(flat.size) or real(flat, width))
    small = np.random.default_rng(3).standard_normal((10, 15))
    large = np.random.default_rng(4).standard_normal((float_text.COMPILED_MIN_VALUES // 15 + 1, 15))
    assert format_rows(small) == repr_writer(small)
    assert format_rows(large) == repr_writer(large)
    assert calls == ([large.size] if float_text._compiled_writer_on() else [])


def test_csv_reads_back_bit_for_bit(tmp_path) -> None:
    data = awkward_values(np.random.default_rng(2))
    data = data[np.isfinite(data).all(axis=1)]
    trace = Trace(["t", "a", "b", "c d", "e", "f"], capacity=4)
    trace.extend(data)
    text = trace.to_csv(tmp_path / "t.csv")
    back = Trace.from_csv(tmp_path / "t.csv")
    assert back.columns == trace.columns
    assert np.array_equal(back.array(), trace.array())  # == on every float64
    assert text == (tmp_path / "t.csv").read_text()
    with open(tmp_path / "t.csv", newline="") as fh:  # what any CSV reader sees
        header = next(csv.reader(fh))
    assert header == ["t", "a", "b", "c d", "e", "f"]


def test_an_empty_trace_writes_its_header_and_reads_back(tmp_path) -> None:
    trace = Trace(["t", "x"])
    assert trace.to_csv(tmp_path / "e.csv") == "t,x\n"
    back = Trace.from_csv(tmp_path / "e.csv")
    assert back.columns == ["t", "x"] and len(back) == 0


def test_a_simulated_trace_round_trips_through_csv_and_parquet(tmp_path) -> None:
    pytest.importorskip("pyarrow")
    sim = Simulation("paper-sim1", {"sim.duration": 0.5})
    trace = sim.run()
    trace.to_csv(tmp_path / "t.csv")
    trace.to_parquet(tmp_path / "t.parquet")
    for back in (Trace.from_csv(tmp_path / "t.csv"), Trace.from_parquet(tmp_path / "t.parquet")):
        assert back.columns == trace.columns
        assert np.array_equal(back.array(), trace.array())
    assert Trace.from_parquet(tmp_path / "t.parquet").meta["status"] == "completed"
    assert (tmp_path / "t.csv").read_bytes().split(b"\n", 1)[1] == \
        repr_writer(trace.array())


def run_cli(tmp_path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "afe_lab.cli", "run", "paper-sim1", "--quiet",
                           "--no-report", "--set", "sim.duration=1.5", *args],
                          capture_output=True, text=True, timeout=600)


def test_afe_lab_run_streams_the_same_tables_it_would_write_at_the_end(tmp_path) -> None:
    out = tmp_path / "out"
    proc = run_cli(tmp_path, "--out", str(out))
    assert proc.returncode in (0, 1), proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["joints.csv", "summary.json", "trace.csv"]
    sim = Simulation("paper-sim1", {"sim.duration": 1.5})
    trace = sim.run()
    from afe_lab.outputs import write_tables

    ref = tmp_path / "ref"
    ref.mkdir()
    write_tables(ref, sim, trace)
    for name in ("trace.csv", "joints.csv"):
        assert (out / name).read_bytes() == (ref / name).read_bytes()
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    back = Trace.from_csv(out / "trace.csv")
    assert len(back) == len(trace) and back["t"][-1] == pytest.approx(1.5)


def test_afe_lab_run_writes_parquet_on_request(tmp_path) -> None:
    pytest.importorskip("pyarrow")
    out = tmp_path / "out"
    proc = run_cli(tmp_path, "--out", str(out), "--format", "parquet")
    assert proc.returncode in (0, 1), proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["joints.parquet", "summary.json",
                                                     "trace.parquet"]
    sim = Simulation("paper-sim1", {"sim.duration": 1.5})
    trace = sim.run()
    back = Trace.from_parquet(out / "joints.parquet")
    assert back.columns[:2] == ["t", "q_1"]
    assert np.array_equal(back["q_1"], trace["q_1"])


def test_import_afe_lab_loads_no_simulator_and_no_plotting() -> None:
    code = ("import sys, afe_lab; heavy = ['plotly', 'numba', 'pinocchio', 'viser', 'dask', "
            "'markdown_it']; print([m for m in heavy if m in sys.modules]); "
            "afe_lab.Trace; print('afe_lab.trace' in sys.modules, 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.split("\n")
    assert out[0] == "[]"
    assert out[1] == "True False"  # a public name loads its own module, not the kernel


def test_a_headless_run_loads_no_plotting_or_lab_server(tmp_path) -> None:
    code = ("import sys; from afe_lab.cli import main; "
            f"main(['run', 'paper-sim1', '--set', 'sim.duration=0.01', '--no-report', "
            f"'--quiet', '--out', {str(tmp_path)!r}]); "
            "print([m for m in ('plotly', 'viser', 'dask', 'distributed', 'markdown_it', "
            "'latex2mathml') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True).stdout.strip()
    assert out == "[]"
    assert (tmp_path / "trace.csv").is_file()
