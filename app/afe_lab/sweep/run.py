""":func:`sweep`: every point of a grid run over one scenario, start to end: the points
already finished (``resume``), the kernel warmed once, the points run by an executor, the
rows written as they finish, the map drawn at the end (also after Ctrl-C)."""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..config.scenario import Scenario, load_scenario
from ..config.values import format_cell, parse_cell, point_id
from ..errors import ConfigError
from ..report.sweep_map import DEFAULT_METRIC, write_map_html
from ..warmup import ensure_compiled
from .executors import default_workers, run_dask, run_local, sigterm_as_interrupt
from .grid import Axis, grid_points, parse_grid, validate_grid
from .point import FIXED_COLUMNS, ordered, warm
from .progress import TerminalProgress
from .results import MAP, META, RESULTS, ResultsFile, load_previous, scenario_hash

#: ``fn(done, total, row)``, called after every point.
ProgressFn = Callable[[int, int, dict[str, Any]], None]


def load_base(scenario: Scenario | str | Path, overrides: Mapping[str, Any] | Iterable[str]
              ) -> Scenario:
    """The scenario every point starts from: ``scenario`` (a Scenario, a name or a TOML
    file) with ``overrides``."""
    if isinstance(scenario, Scenario):
        return scenario.with_overrides(overrides) if overrides else scenario
    return load_scenario(scenario, overrides or {})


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
    batch: int | None = None,
) -> list[dict[str, Any]]:
    """Run every point of ``grid`` over ``scenario`` (+ ``overrides``) in parallel.

    ``grid``: ``{"gains.K_F": [1e-3, 1e-2], "environment.stiffness": "300:3e4:5:log"}``
    or ``["gains.K_F=1e-3:1e-1:10:log", ...]``.  ``executor``: ``"local"`` (process
    pool of ``workers``, default every core) or ``"dask"`` (``scheduler`` address, or
    a local cluster of ``workers``).  With ``out``, writes results.csv (row by row),
    map.html (``metric`` over the first two keys) and sweep.json; ``resume=True`` keeps
    the finished rows of ``out`` and runs only the rest.  ``progress``: None — a bar on
    a terminal; False — silent; or ``fn(done, total, row)`` after every point.
    ``batch``: grid points per task of the local pool (default 1; the rows are the same
    whatever the batching).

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
    if batch is not None and int(batch) < 1:
        raise ConfigError("--batch", f"must be >= 1 point per task, got {batch}")
    base = load_base(scenario, overrides)
    axes = parse_grid(grid)
    validate_grid(base, axes)
    keys = [a.key for a in axes]
    points = grid_points(axes)
    n_workers = int(workers) if workers else default_workers()
    out_dir = Path(out) if out is not None else None

    columns = [*keys, *FIXED_COLUMNS]
    rows: dict[int, dict[str, Any]] = {}
    previous: list[dict[str, str]] = []
    extra: list[dict[str, str]] = []
    if out_dir is not None and resume:
        old_columns, rows, previous, extra = _finished(out_dir, base, axes, points)
        columns += [c for c in old_columns if c not in columns]
    todo = [(i, p) for i, p in enumerate(points) if i not in rows]

    if todo:
        ensure_compiled()  # an empty cache: compiled on two cores, before any worker
        warmed = warm(base, todo[0][1])  # load the kernel before any worker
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

    show = TerminalProgress(len(points), len(rows)) if progress is None and sys.stderr.isatty() \
        else (progress if callable(progress) else None)
    if isinstance(show, TerminalProgress):
        for row in rows.values():
            show.count(row)
    interrupted = False
    try:
        if todo:
            if executor == "dask":
                stream = run_dask(base, todo, n_workers, scheduler, todo[0][1])
            else:
                stream = run_local(base, todo, n_workers, todo[0][1], int(batch or 1))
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
        if isinstance(show, TerminalProgress):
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


def _finished(out_dir: Path, base: Scenario, axes: Sequence[Axis],
              points: Sequence[dict[str, Any]]
              ) -> tuple[list[str], dict[int, dict[str, Any]], list[dict[str, str]],
                         list[dict[str, str]]]:
    """For ``resume``: the columns of the old results.csv, its finished rows by point
    index (values parsed), the same rows as cells, and its rows outside this grid."""
    keys = [a.key for a in axes]
    old_columns, done, extra = load_previous(out_dir, base, axes)
    rows: dict[int, dict[str, Any]] = {}
    previous: list[dict[str, str]] = []
    for i, point in enumerate(points):
        pid = point_id(point, keys)
        if pid in done:
            cells = done[pid]
            row = {k: parse_cell(v) for k, v in cells.items() if k not in keys}
            rows[i] = ordered({**point, **row}, point)
            previous.append(cells)
    return old_columns, rows, previous, extra


def _jsonable(overrides: Any) -> Any:
    """The overrides as sweep.json records them."""
    if isinstance(overrides, Mapping):
        return dict(overrides)
    return list(overrides or [])
