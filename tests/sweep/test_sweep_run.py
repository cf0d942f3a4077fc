"""Tests for afe_lab.sweep.run and its executors: identical rows whichever executor and
however many workers, divergence and errors are results, an interrupted sweep resumes,
the CSV/map outputs, the bench."""

from __future__ import annotations

import csv
import importlib

import pytest

import afe_lab.sweep as sw
from afe_lab.errors import ConfigError
from afe_lab.sweep import executors, grid, results, throughput

# 2 s runs keep the sweeps quick; K_F = 1.0 diverges in the first step at dt = 1 ms.
SHORT = {"sim.duration": 2.0}
GRID = {"gains.K_F": [2e-3, 4e-3, 1.0], "environment.stiffness": "1000:3000:2"}
N_POINTS = 6


@pytest.fixture(scope="module")
def reference() -> list[dict]:
    return sw.sweep("paper-sim1", GRID, overrides=SHORT, workers=1, progress=False)


# ------------------------------------------------------------------- executors


def test_rows_and_divergence(reference: list[dict]) -> None:
    assert len(reference) == N_POINTS
    assert [(r["gains.K_F"], r["environment.stiffness"]) for r in reference] == [
        (2e-3, 1000.0), (2e-3, 3000.0), (4e-3, 1000.0), (4e-3, 3000.0), (1.0, 1000.0),
        (1.0, 3000.0)]
    for r in reference[:4]:
        assert r["status"] == "completed" and r["t_end"] == pytest.approx(2.0)
        assert r["force_rms_error"] > 0 and "estimate_rms_error" in r
        assert r["cond12_satisfied"] is False and 0 < r["cond12_margin"] < 1
    for r in reference[4:]:  # a diverged point is a result, not a crash
        assert r["status"] == "diverged" and "diverged at t" in r["message"]


def test_identical_rows_with_two_workers(reference: list[dict]) -> None:
    rows = sw.sweep("paper-sim1", GRID, overrides=SHORT, workers=2, progress=False)
    assert rows == reference


@pytest.mark.parametrize("batch", [2, 4])
def test_identical_rows_whatever_the_batching(reference: list[dict], batch: int) -> None:
    rows = sw.sweep("paper-sim1", GRID, overrides=SHORT, workers=2, progress=False,
                    batch=batch)
    assert rows == reference


def test_batches_cover_every_point_once_in_order() -> None:
    todo = [(i, {"k": i}) for i in range(7)]
    tasks = executors.batches(todo, 3)
    assert [len(t) for t in tasks] == [3, 3, 1]
    assert [p for t in tasks for p in t] == todo
    with pytest.raises(ConfigError, match="--batch"):
        sw.sweep("paper-sim1", GRID, overrides=SHORT, batch=0, progress=False)


def test_the_forkserver_forks_workers_with_the_kernel_loaded() -> None:
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=1, mp_context=executors.mp_context()) as pool:
        assert pool.submit(_kernel_in_memory, None).result() is True


def _kernel_in_memory(_: object) -> bool:
    """In a pool worker: the preload module ran in the forkserver and the step's
    compiled code is in memory (no cache to load)."""
    import sys

    from afe_lab.loop.closed_loop import advance

    return "afe_lab.sweep.preload" in sys.modules and \
        sys.modules["afe_lab.sweep.preload"].KERNEL_LOADED and bool(advance.overloads)


def test_identical_rows_on_a_local_dask_cluster(reference: list[dict]) -> None:
    pytest.importorskip("distributed")
    rows = sw.sweep("paper-sim1", GRID, overrides=SHORT, workers=2, executor="dask",
                    progress=False)
    assert rows == reference


def test_a_point_that_raises_is_an_error_row() -> None:
    # valid for the schema, but SCARA has 2 task axes: the Simulation refuses 3 gains
    rows = sw.sweep("paper-sim1", {"gains.K_p": [150.0, [1.0, 2.0, 3.0]]}, overrides=SHORT,
                    workers=2, progress=False)
    assert [r["status"] for r in rows] == ["completed", "error"]
    assert "must have 2 entries" in rows[1]["message"]


# -------------------------------------------------------- outputs, interrupt, resume


def test_results_csv_and_map(tmp_path, reference: list[dict]) -> None:
    rows = sw.sweep("paper-sim1", GRID, overrides=SHORT, workers=2, out=tmp_path,
                    progress=False)
    assert rows == reference
    with (tmp_path / "results.csv").open(newline="") as f:
        header = next(csv.reader(f))
    assert header[:5] == ["gains.K_F", "environment.stiffness", "status", "t_end", "message"]
    for metric in ("force_rms_error", "estimate_rms_error", "position_rms_error"):
        assert metric in header
    assert sw.read_results(tmp_path / "results.csv") == reference
    page = (tmp_path / "map.html").read_text(encoding="utf-8")
    assert "plotly" in page.lower() and "diverged" in page and "force_rms_error" in page
    assert "<script src=\"http" not in page  # standalone


def test_interrupted_sweep_resumes(tmp_path, reference: list[dict]) -> None:
    calls = []

    def ctrl_c_after_three(done: int, total: int, row: dict) -> None:
        calls.append(row)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sw.sweep("paper-sim1", GRID, overrides=SHORT, workers=2, out=tmp_path,
                 progress=ctrl_c_after_three)
    kept = sw.read_results(tmp_path / "results.csv")
    assert len(kept) == 3 and all(r in reference for r in kept)
    assert (tmp_path / "map.html").is_file()

    # mark one finished row: if --resume ran it again, the mark would be gone
    path = tmp_path / "results.csv"
    lines = path.read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    cells = next(csv.reader([lines[1]]))
    marked_point = (float(cells[0]), float(cells[1]))
    cells[header.index("force_rms_error")] = "12345.0"
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerow(cells)
        f.writelines(lines[2:])
        f.write("0.004,3000.0,compl")  # a row cut short by a kill: not a result

    fresh = []
    rows = sw.sweep("paper-sim1", GRID, overrides=SHORT, workers=2, out=tmp_path,
                    resume=True, progress=lambda d, t, r: fresh.append(r))
    assert len(fresh) == N_POINTS - 3
    by_point = {(r["gains.K_F"], r["environment.stiffness"]): r for r in rows}
    assert by_point[marked_point]["force_rms_error"] == 12345.0
    unmarked = [r for r in rows if (r["gains.K_F"], r["environment.stiffness"]) != marked_point]
    assert all(r in reference for r in unmarked) and len(rows) == N_POINTS
    assert sw.read_results(path) == rows

    # nothing left to do: no point runs again
    again = []
    sw.sweep("paper-sim1", GRID, overrides=SHORT, out=tmp_path, resume=True,
             progress=lambda d, t, r: again.append(r))
    assert again == []


def test_resume_refuses_another_sweep(tmp_path) -> None:
    sw.sweep("paper-sim1", {"gains.K_F": [4e-3]}, overrides=SHORT, workers=1, out=tmp_path,
             progress=False)
    with pytest.raises(ConfigError, match="different scenario"):
        sw.sweep("paper-sim1", {"gains.K_F": [4e-3]}, overrides={"sim.duration": 3.0},
                 out=tmp_path, resume=True, progress=False)
    with pytest.raises(ConfigError, match="sweep over"):
        sw.sweep("paper-sim1", {"gains.K_p": [150.0]}, overrides=SHORT, out=tmp_path,
                 resume=True, progress=False)


def test_sweep_is_reachable_from_the_package() -> None:
    import afe_lab

    assert afe_lab.sweep.sweep is sw.sweep
    assert afe_lab.sweep.bench is throughput.bench
    assert afe_lab.sweep.read_results is results.read_results
    assert afe_lab.sweep.parse_grid is grid.parse_grid


def test_forkserver_preloads_modules_that_exist() -> None:
    # multiprocessing skips a preload name that does not import, silently
    for name in executors.FORKSERVER_PRELOAD:
        importlib.import_module(name)


def _afe_lab_file(_: object) -> str:
    import afe_lab

    return afe_lab.__file__


def test_pool_workers_run_the_code_under_test() -> None:
    from concurrent.futures import ProcessPoolExecutor

    import afe_lab

    with ProcessPoolExecutor(max_workers=1, mp_context=executors.mp_context()) as pool:
        assert pool.submit(_afe_lab_file, None).result() == afe_lab.__file__


def test_bench_reports_points_per_minute() -> None:
    import io

    text = io.StringIO()
    result = sw.bench(points=2, workers=(1, 2), overrides={"sim.duration": 0.5}, file=text)
    assert [r["workers"] for r in result["results"]] == [1, 2]
    assert all(r["points_per_minute"] > 0 for r in result["results"])
    assert result["identical"] and result["speedup"] > 0
    assert "points/min" in text.getvalue()
