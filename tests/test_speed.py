"""afe-lab bench: the speed table prints each figure with its target and the load, and
records them (--json); --clients stays the server bench."""

from __future__ import annotations

import json

import pytest

from afe_lab import cli, speed


def test_bench_prints_the_step_figure_and_records_it(tmp_path, capsys) -> None:
    record = tmp_path / "bench.json"
    assert cli.main(["bench", "--only", "step", "--set", "sim.duration=2",
                     "--json", str(record)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("host: ") and "ns per iteration" in out[1]
    assert out[2].split()[:3] == ["figure", "value", "unit"]
    assert out[3].startswith("µs per step")
    [figure] = json.loads(record.read_text())
    assert figure["name"] == "µs per step" and figure["unit"] == "µs"
    assert 0.5 < figure["value"] < 1000 and figure["target"] == "<= 8"
    assert figure["met"] == (figure["value"] <= 8.0)


def test_the_end_to_end_figure_is_the_difference_of_two_runs(monkeypatch) -> None:
    walls = iter([0.9, 1.2, 2.1] * 4)  # load-once run, then (short, long) pairs
    monkeypatch.setattr(speed, "_cli", lambda *a, **k: next(walls))
    fig = speed.end_to_end_figure("paper-sim1", [], repeats=1, long=100.0, short=10.0)
    assert fig.value == pytest.approx(90.0 / (2.1 - 1.2))
    assert not fig.met  # 100x needs (100 - 10) s simulated in at most 0.9 s more


def test_every_figure_has_a_measure() -> None:
    assert set(speed.MEASURES) == set(speed.FIGURES) == set(cli.bench.FIGURE_NAMES)


def test_the_host_yardstick_is_a_positive_time_per_iteration() -> None:
    ns = speed.python_loop_ns(20_000)
    assert 1.0 < ns < 10_000.0
    assert isinstance(speed.cpu_model(), str)
