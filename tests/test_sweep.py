"""Tests for afe_lab.sweep: grid specs, executors give identical rows, divergence and
errors are results, an interrupted sweep resumes, the CSV/map outputs."""

from __future__ import annotations

import csv
import importlib

import pytest

from afe_lab.config.scenario import load_scenario
from afe_lab.errors import ConfigError

sw = importlib.import_module("afe_lab.sweep")
from afe_lab.report import sweep_map  # noqa: E402
from afe_lab.sweep import executors, grid, results, throughput  # noqa: E402

# 2 s runs keep the sweeps quick; K_F = 1.0 diverges in the first step at dt = 1 ms.
SHORT = {"sim.duration": 2.0}
GRID = {"gains.K_F": [2e-3, 4e-3, 1.0], "environment.stiffness": "1000:3000:2"}
N_POINTS = 6


@pytest.fixture(scope="module")
def reference() -> list[dict]:
    return sw.sweep("paper-sim1", GRID, overrides=SHORT, workers=1, progress=False)


# ------------------------------------------------------------------ grid specs


def test_parse_axis_linear_log_list() -> None:
    a = grid.parse_axis("gains.K_F=1e-3:1e-1:3:log")
    assert a.key == "gains.K_F" and a.values == (0.001, 0.01, 0.1) and a.log
    b = grid.parse_axis("environment.stiffness=1000:3000:3")
    assert b.values == (1000.0, 2000.0, 3000.0) and not b.log
    assert grid.parse_axis("gains.K_p=150:300:1").values == (150.0,)
    c = grid.parse_axis("controller.force_update=derived,printed")
    assert c.values == ("derived", "printed")
    assert grid.parse_axis("disturbances.noise.seed=0:3:4").values == (0, 1, 2, 3)


@pytest.mark.parametrize(("spec", "needle"), [
    ("gains.K_FF=1:2:3", "unknown key"),
    ("gain.K_F=1:2:3", "unknown key"),
    ("gains.K_F=1e-3:1e-1:0", "N must be >= 1"),
    ("gains.K_F=1e-3:1e-1:-2:log", "N must be >= 1"),
    ("gains.K_F=0:1e-1:5:log", "log scale needs START and STOP > 0"),
    ("gains.K_F=-1e-3:1e-1:5:log", "log scale needs START and STOP > 0"),
    ("gains.K_F=1e-3:1e-1:2.5", "N must be an integer"),
    ("gains.K_F=1e-3:1e-1", "START:STOP:N"),
    ("gains.K_F=1e-3:1e-1:5:cubic", "scale must be 'log'"),
    ("gains.K_F=a:1:5", "START must be a number"),
    ("gains.K_F", "KEY=START:STOP:N"),
    ("controller.force_update=1:2:3", "not a number"),
])
def test_bad_grid_specs_are_refused(spec: str, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        grid.parse_axis(spec)


def test_grid_values_are_checked_against_the_schema() -> None:
    base = load_scenario("paper-sim1")
    with pytest.raises(ConfigError, match=r"gains\.K_F.*must be >= 0"):
        grid.validate_grid(base, sw.parse_grid(["gains.K_F=-1:1:3"]))
    with pytest.raises(ConfigError, match="must be one of"):
        sw.sweep("paper-sim1", {"controller.force_update": ["derived", "sideways"]},
                 progress=False)
    with pytest.raises(ConfigError, match=r"repeats the value 0\.001"):
        sw.parse_grid(["gains.K_F=1e-3:1e-3:3"])
    with pytest.raises(ConfigError, match="appears twice"):
        sw.parse_grid(["gains.K_F=1:2:2", "gains.K_F=3:4:2"])
    with pytest.raises(ConfigError, match="unknown key"):
        sw.sweep("paper-sim1", {"gains.KF": [1.0]}, progress=False)


def test_cli_refuses_a_bad_spec(capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    from afe_lab.cli import main

    assert main(["sweep", "paper-sim1", "--grid", "gains.K_F=0:1:3:log",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "log scale" in err and "Traceback" not in err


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


def test_map_with_three_keys_and_condition_boundary(tmp_path) -> None:
    # the boundary of (12) crosses this grid: K_p = 150 > (1 + Γ_F/K_e)²/K_F at the corner
    axes = sw.parse_grid(["gains.K_F=1e-2:1e-1:3:log", "environment.stiffness=3e3:3e4:3:log",
                          "gains.K_p=150:300:2"])
    rows = []
    for point in grid.grid_points(axes):
        margin = point["gains.K_p"] * point["gains.K_F"] / (
            1 + 5e4 / point["environment.stiffness"]) ** 2
        rows.append({**point, "status": "completed" if point["gains.K_F"] < 0.1 else "diverged",
                     "cond12_satisfied": margin > 1, "cond12_margin": margin,
                     "force_rms_error": 1.0 / point["gains.K_F"]})
    fig = sweep_map.map_figure(rows, axes)
    names = {t.name for t in fig.data}
    assert "boundary of (12): K_p = required" in names and "diverged" in names
    assert "simulated stability boundary" in names
    assert len(fig.layout.sliders[0].steps) == 2
    summary = sweep_map.map_summary(rows)
    assert summary["diverged_satisfying_cond12"] >= 1
    sweep_map.write_map_html(tmp_path / "map.html", rows, axes)
    assert (tmp_path / "map.html").stat().st_size > 100_000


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
