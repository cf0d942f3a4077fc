"""Sweeps: a grid of settings simulated in parallel, on one machine or a Dask cluster.

``afe-lab sweep paper-sim1 --grid gains.K_F=1e-3:1e-1:10:log --grid
environment.stiffness=300:3e4:10:log --out maps/kf-ke`` runs every point of the grid
(the product of the ``--grid`` axes) and writes

* ``DIR/results.csv``: one row per point: the grid keys (columns named exactly as the
  keys), ``status`` (completed | diverged | error), ``t_end``, ``message``, the paper's
  sufficient condition (12) at that point (``cond12_satisfied``; ``cond12_margin`` =
  K_p / required K_p, the smallest over the force axes; ``cond12_required``), then the
  summary metrics (``force_rms_error``, ``estimate_rms_error``, ...).  Rows are written
  as they finish (flushed), and the file is rewritten in grid order at the end;
* ``DIR/map.html``: a standalone plotly heatmap of one metric (``--metric``) over the
  first two grid keys (a slider walks the other keys), diverged points marked, the
  simulated stability boundary and the boundary of condition (12) drawn;
* ``DIR/sweep.json``: what was swept (scenario, overrides, grid), for ``--resume``.

A grid axis is ``KEY=START:STOP:N`` (linear), ``KEY=START:STOP:N:log`` (geometric) or
``KEY=A,B,C`` (a list of values, any type, e.g. ``controller.force_update=derived,printed``).

Executors: ``local`` (default) is a process pool (``concurrent.futures`` with the
forkserver start method; spawn where there is no forkserver): each worker loads the
compiled kernel from numba's cache once, at start-up; the parent compiles it first, so
the workers never compile.  ``dask`` runs the points on a Dask cluster:
``--scheduler tcp://host:8786`` names a running scheduler (every worker needs afe-lab
installed), and without it a ``LocalCluster`` of ``--workers`` single-threaded worker
processes starts.  Each point is one deterministic run, so the rows are identical
whichever executor and however many workers.

A diverged run is a result (status ``diverged``), and a point whose run raises is
recorded as ``error`` with the message: neither stops the sweep.  Ctrl-C (or SIGTERM)
stops the sweep, keeps every finished row and writes the map of what is done; ``--resume``
completes it without redoing finished points (completed and diverged rows are kept,
keyed by their grid values; error rows are run again).

Python API::

    import afe_lab.sweep
    rows = afe_lab.sweep.sweep("paper-sim1", {"gains.K_F": [2e-3, 4e-3, 8e-3]},
                               overrides={"sim.duration": 5}, workers=2)
    rows = afe_lab.sweep.sweep("paper-sim1", ["gains.K_F=1e-3:1e-1:10:log"], out="maps/kf")
    afe_lab.sweep.bench(points=24, workers=(1, 2))   # points per minute and the speed-up

As with any process pool, a script that calls :func:`sweep` must do it under
``if __name__ == "__main__":`` (the workers import the script's main module).
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from ..config.scenario import Scenario
from ..config.values import format_cell, parse_cell, point_id
from ..errors import ConfigError
from ..report.sweep_map import DEFAULT_METRIC, STATUSES, write_map_html
from .executors import run_dask, run_local, sigterm_as_interrupt
from .grid import Axis, grid_points, parse_grid, validate_grid
from .point import FIXED_COLUMNS, default_workers, load_base, ordered, warm
from .results import MAP, META, RESULTS, ResultsFile, load_previous, read_results, scenario_hash

__all__ = ["Axis", "parse_grid", "read_results", "sweep"]

















ProgressFn = Callable[[int, int, dict[str, Any]], None]






def sweep(
    scenario: Scenario | str | Path,
    grid: Mapping[str, Any] | Iterable[str | Axis],
    overrides: Mapping[str, Any] | Iterable[str] = (),
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    metric: str = DEFAULT_METRIC,
    progress: ProgressFn | bool | None = None,
    write_map: bool = True,
) -> list[dict[str, Any]]:
    """Run every point of ``grid`` over ``scenario`` (+ ``overrides``) in parallel.

    ``grid``: ``{"gains.K_F": [1e-3, 1e-2], "environment.stiffness": "300:3e4:5:log"}``
    or ``["gains.K_F=1e-3:1e-1:10:log", ...]``.  ``executor``: ``"local"`` (process
    pool of ``workers``, default every core) or ``"dask"`` (``scheduler`` address, or
    a local cluster of ``workers``).  With ``out``, writes results.csv (row by row),
    map.html (``metric`` over the first two keys) and sweep.json; ``resume=True`` keeps
    the finished rows of ``out`` and runs only the rest.  ``progress``: None — a bar on
    a terminal; False — silent; or ``fn(done, total, row)`` after every point.

    Returns one dict per grid point in grid order (the last key fastest): the grid
    values, status, t_end, message, cond12_*, the metrics.  Ctrl-C (KeyboardInterrupt)
    stops the workers, keeps and writes the finished rows, then propagates.
    """
    if executor not in ("local", "dask"):
        raise ConfigError("--executor", f"must be 'local' or 'dask', got {executor!r}")
    if scheduler and executor != "dask":
        raise ConfigError("--scheduler", "needs --executor dask")
    if workers is not None and int(workers) < 1:
        raise ConfigError("--workers", f"must be >= 1, got {workers}")
    base = load_base(scenario, overrides)
    axes = parse_grid(grid)
    validate_grid(base, axes)
    keys = [a.key for a in axes]
    points = grid_points(axes)
    n_workers = int(workers) if workers else default_workers()
    out_dir = Path(out) if out is not None else None

    rows: dict[int, dict[str, Any]] = {}
    columns = [*keys, *FIXED_COLUMNS]
    previous: list[dict[str, str]] = []
    extra: list[dict[str, str]] = []
    ids = [point_id(p, keys) for p in points]
    if out_dir is not None and resume:
        old_columns, done, extra = load_previous(out_dir, base, axes)
        columns += [c for c in old_columns if c not in columns]
        for i, pid in enumerate(ids):
            if pid in done:
                cells = done[pid]
                row = {k: parse_cell(v) for k, v in cells.items() if k not in keys}
                rows[i] = ordered({**points[i], **row}, points[i])
                previous.append(cells)
    todo = [(i, p) for i, p in enumerate(points) if i not in rows]

    if todo:
        warmed = warm(base, todo[0][1])  # compile (or load) the kernel before any worker
        numeric = set((warmed or {}).get("metrics", {})) | {"t_end", "cond12_margin"}
        if warmed is not None and metric not in numeric:
            raise ConfigError("--metric", f"unknown metric {metric!r}; this scenario "
                              f"gives: {sorted(numeric)}")

    results: ResultsFile | None = None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        meta = {"scenario": base.name, "source": base.source,
                "overrides": _jsonable(overrides), "grid": [a.to_dict() for a in axes],
                "scenario_hash": scenario_hash(base), "executor": executor}
        (out_dir / META).write_text(json.dumps(meta, indent=2, default=repr) + "\n",
                                    encoding="utf-8")
        results = ResultsFile(out_dir / RESULTS, columns, previous)

    show = _TerminalProgress(len(points), len(rows)) if progress is None and sys.stderr.isatty() \
        else (progress if callable(progress) else None)
    if isinstance(show, _TerminalProgress):
        for row in rows.values():
            show.count(row)
    interrupted = False
    try:
        if todo:
            if executor == "dask":
                stream = run_dask(base, todo, n_workers, scheduler, todo[0][1])
            else:
                stream = run_local(base, todo, n_workers, todo[0][1])
            with sigterm_as_interrupt(), contextlib.closing(stream):
                for i, row in stream:
                    rows[i] = row
                    if results is not None:
                        results.add(row)
                    if show is not None:
                        show(len(rows), len(points), row)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        if isinstance(show, _TerminalProgress):
            show.close(interrupted)
        if results is not None:
            in_order = [{k: format_cell(v) for k, v in rows[i].items()} for i in sorted(rows)]
            results.finish(in_order + extra)
        if out_dir is not None and write_map and rows:
            done_rows = [rows[i] for i in sorted(rows)]
            title = f"{base.get('title') or base.name}: {metric}"
            write_map_html(out_dir / MAP, done_rows, axes, metric, title,
                           note="interrupted: partial map" if interrupted else "")
    return [rows[i] for i in sorted(rows)]


def _jsonable(overrides: Any) -> Any:
    if isinstance(overrides, Mapping):
        return dict(overrides)
    return list(overrides or [])


class _TerminalProgress:
    """``sweep  37/100 [###.......]  5 diverged  0 errors  12 s  ETA 20 s`` on stderr."""

    def __init__(self, total: int, already: int, stream: Any = None) -> None:
        self.total = total
        self.already = already
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.counts = {s: 0 for s in STATUSES}
        self._shown = False
        self._draw(already)

    def count(self, row: Mapping[str, Any]) -> None:
        self.counts[row.get("status") if row.get("status") in self.counts else "error"] += 1

    def __call__(self, done: int, total: int, row: Mapping[str, Any]) -> None:
        self.count(row)
        self._draw(done)

    def _draw(self, done: int) -> None:
        width = 30
        frac = done / self.total if self.total else 1.0
        bar = "#" * round(frac * width)
        elapsed = time.perf_counter() - self.start
        fresh = done - self.already
        eta = ""
        if fresh > 0 and done < self.total:
            eta = f"  ETA {elapsed / fresh * (self.total - done):.0f} s"
        self.stream.write(f"\rsweep {done:>{len(str(self.total))}}/{self.total} "
                          f"[{bar:<{width}}] {self.counts['diverged']} diverged "
                          f"{self.counts['error']} errors  {elapsed:.0f} s{eta}   ")
        self.stream.flush()
        self._shown = True

    def close(self, interrupted: bool = False) -> None:
        if self._shown:
            self.stream.write("  interrupted\n" if interrupted else "\n")
            self.stream.flush()

