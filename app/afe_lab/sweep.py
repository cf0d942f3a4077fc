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
    rows = afe_lab.sweep("paper-sim1", {"gains.K_F": [2e-3, 4e-3, 8e-3]},
                         overrides={"sim.duration": 5}, workers=2)
    rows = afe_lab.sweep.sweep("paper-sim1", ["gains.K_F=1e-3:1e-1:10:log"], out="maps/kf")
    afe_lab.sweep.bench(points=24, workers=(1, 2))   # points per minute and the speed-up

As with any process pool, a script that calls :func:`sweep` must do it under
``if __name__ == "__main__":`` (the workers import the script's main module).
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import itertools
import json
import math
import os
import sys
import time
import types
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .scenario import Scenario, load_scenario, parse_value, schema_field

DEFAULT_METRIC = "force_rms_error"
COND_COLOUR = "#ff7f0e"  # condition (12) on the map
#: Statuses of a row: a run that reached its end time, one that diverged, one that raised.
STATUSES = ("completed", "diverged", "error")
#: Statuses kept by ``--resume`` (an error is tried again).
FINISHED = ("completed", "diverged")
#: Columns after the grid keys, before the metrics.
FIXED_COLUMNS = ("status", "t_end", "message", "cond12_satisfied", "cond12_margin",
                 "cond12_required")
RESULTS = "results.csv"
MAP = "map.html"
META = "sweep.json"

ProgressFn = Callable[[int, int, dict[str, Any]], None]


# ------------------------------------------------------------------------ grid


@dataclass(frozen=True)
class Axis:
    """One grid axis: a dotted scenario key and its values."""

    key: str
    values: tuple[Any, ...]
    log: bool = False
    spec: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"key": self.key, "values": list(self.values), "log": self.log,
                "spec": self.spec}


_SPEC_HELP = "a grid axis is KEY=START:STOP:N[:log] or KEY=A,B,C, e.g. gains.K_F=1e-3:1e-1:10:log"
_NUMERIC_KINDS = ("float", "gain", "int")


def _number(text: str, key: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(key, f"{what} must be a number, got {text!r} ({_SPEC_HELP})") from None
    if not math.isfinite(value):
        raise ConfigError(key, f"{what} must be a finite number, got {text!r}")
    return value


def _nice(value: float) -> float:
    """12 significant digits: ``1e-3:1e-1:3:log`` gives 0.001, 0.01, 0.1 in the CSV."""
    return float(f"{value:.12g}")


def parse_axis(text: str) -> Axis:
    """``KEY=START:STOP:N[:log]`` or ``KEY=A,B,C`` → :class:`Axis` (ConfigError if bad).

    The key must be a scenario key (:func:`afe_lab.scenario.schema_field`); N >= 1; a log
    scale needs START and STOP > 0.  The values themselves are checked against the
    schema by :func:`validate_grid` (they depend on nothing else).
    """
    key, sep, rng = str(text).partition("=")
    key = key.strip()
    if not sep or not key or not rng.strip():
        raise ConfigError(str(text) or "--grid", _SPEC_HELP)
    field = schema_field(key)  # unknown key: ConfigError listing the valid keys
    rng = rng.strip()
    if ":" not in rng:  # a list of values
        values = tuple(parse_value(v.strip()) for v in rng.split(",") if v.strip())
        if not values:
            raise ConfigError(key, f"no values in {rng!r} ({_SPEC_HELP})")
        return Axis(key, values, _looks_geometric(values), str(text))
    parts = [p.strip() for p in rng.split(":")]
    if len(parts) not in (3, 4):
        raise ConfigError(key, f"grid range {rng!r} must be START:STOP:N or START:STOP:N:log")
    scale = parts[3].lower() if len(parts) == 4 else "lin"
    if scale not in ("log", "lin"):
        raise ConfigError(key, f"the scale must be 'log' (or 'lin'), got {parts[3]!r}")
    if field.kind not in _NUMERIC_KINDS:
        raise ConfigError(key, f"is a {field.kind} setting, not a number: give its values "
                          f"as {key}=A,B,C instead of a range")
    start = _number(parts[0], key, "START")
    stop = _number(parts[1], key, "STOP")
    try:
        n = int(parts[2])
    except ValueError:
        raise ConfigError(key, f"N must be an integer, got {parts[2]!r}") from None
    if n < 1:
        raise ConfigError(key, f"N must be >= 1, got {n}")
    log = scale == "log"
    if log and (start <= 0.0 or stop <= 0.0):
        raise ConfigError(key, f"a log scale needs START and STOP > 0, got {parts[0]}:{parts[1]}")
    if n == 1:
        raw = np.array([start])
    else:
        raw = np.geomspace(start, stop, n) if log else np.linspace(start, stop, n)
    if field.kind == "int":
        ints: list[int] = []
        for v in raw:
            if round(float(v)) not in ints:
                ints.append(round(float(v)))
        return Axis(key, tuple(ints), log, str(text))
    return Axis(key, tuple(_nice(float(v)) for v in raw), log, str(text))


def _looks_geometric(values: Sequence[Any]) -> bool:
    nums = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
    if len(nums) != len(values) or len(nums) < 3 or min(nums) <= 0:
        return False
    ratios = np.diff(np.log(np.asarray(nums, dtype=float)))
    steps = np.diff(np.asarray(nums, dtype=float))
    geometric = bool(np.allclose(ratios, ratios[0], rtol=1e-6, atol=0))
    linear = bool(np.allclose(steps, steps[0], rtol=1e-6, atol=0))
    return geometric and not linear


def parse_grid(grid: Mapping[str, Any] | Iterable[str | Axis]) -> list[Axis]:
    """A grid from ``{"key": [values] or "START:STOP:N[:log]"}`` or ``["KEY=..."]``."""
    axes: list[Axis] = []
    if isinstance(grid, str):
        grid = [grid]
    if isinstance(grid, Mapping):
        for key, values in grid.items():
            if isinstance(values, str):
                axes.append(parse_axis(f"{key}={values}"))
                continue
            schema_field(key)
            if isinstance(values, int | float) and not isinstance(values, bool):
                values = [values]
            vals = tuple(v.item() if isinstance(v, np.generic) else v for v in values)
            if not vals:
                raise ConfigError(key, "no values in the grid")
            axes.append(Axis(key, vals, _looks_geometric(vals), ""))
    else:
        for item in grid:
            axes.append(item if isinstance(item, Axis) else parse_axis(item))
    if not axes:
        raise ConfigError("--grid", f"give at least one grid axis ({_SPEC_HELP})")
    seen: set[str] = set()
    for axis in axes:
        if axis.key in seen:
            raise ConfigError(axis.key, "appears twice in the grid")
        seen.add(axis.key)
        cells = [_cell(v) for v in axis.values]
        if len(set(cells)) != len(cells):
            twice = next(c for c in cells if cells.count(c) > 1)
            raise ConfigError(axis.key, f"the grid repeats the value {twice} "
                              f"(values: {', '.join(cells)})")
    return axes


def validate_grid(scenario: Scenario, axes: Sequence[Axis]) -> None:
    """Every value of every axis applied to the scenario (ConfigError naming the key)."""
    for axis in axes:
        for value in axis.values:
            try:
                scenario.with_overrides({axis.key: value})
            except ConfigError as exc:
                raise ConfigError(exc.key, f"{exc.problem} (grid value {value!r})",
                                  "--grid") from None


def grid_points(axes: Sequence[Axis]) -> list[dict[str, Any]]:
    """Every point of the grid, the last axis fastest."""
    keys = [a.key for a in axes]
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(a.values for a in axes))]


# ------------------------------------------------------------------ one point


def run_point(scenario: Scenario, point: Mapping[str, Any]) -> dict[str, Any]:
    """One grid point, run to the end: its row (never raises; errors are a status)."""
    from .analysis import gain_condition, summarize
    from .simulation import Simulation

    row: dict[str, Any] = dict(point)
    try:
        sim = Simulation(scenario, dict(point))
        row.update(_condition_columns(gain_condition(sim)))
        trace = sim.run()
        summary = summarize(sim, trace)
    except Exception as exc:  # a point is a result, never a crash of the sweep
        return _error_row(point, exc, row)
    row.update(status=summary["status"], t_end=summary["t_end"], message=summary["message"])
    row.update(summary["metrics"])
    return _ordered(row, point)


def _condition_columns(conditions: list[dict[str, Any]]) -> dict[str, Any]:
    if not conditions:
        return {"cond12_satisfied": None, "cond12_margin": None, "cond12_required": None}
    margins = [c["K_p"] / c["required"] if c["required"] > 0 else math.inf for c in conditions]
    worst = int(np.argmin(margins))
    margin = margins[worst]
    return {"cond12_satisfied": all(c["satisfied"] for c in conditions),
            "cond12_margin": float(margin) if math.isfinite(margin) else None,
            "cond12_required": float(conditions[worst]["required"])
            if math.isfinite(conditions[worst]["required"]) else None}


def _error_row(point: Mapping[str, Any], exc: BaseException,
               row: dict[str, Any] | None = None) -> dict[str, Any]:
    out = dict(row or point)
    text = str(exc).strip().splitlines()
    out.update(status="error", t_end=None,
               message=f"{type(exc).__name__}: {text[0] if text else ''}".rstrip(": "))
    return _ordered(out, point)


def _ordered(row: dict[str, Any], point: Mapping[str, Any]) -> dict[str, Any]:
    keys = list(point)
    out = {k: row[k] for k in keys}
    for k in FIXED_COLUMNS:
        out[k] = row.get(k)
    # metrics: a missing or non-finite one is left out (a blank cell in results.csv)
    out.update({k: v for k, v in row.items() if k not in out and v is not None})
    return out


def _warm(scenario: Scenario, point: Mapping[str, Any] | None = None) -> dict[str, Any] | None:
    """A short run in this process: the compiled kernel is loaded (or compiled and
    cached) once, before any point; returns its summary (None if it cannot run)."""
    from .analysis import summarize
    from .simulation import Simulation

    for overrides in (dict(point or {}), {}):
        try:
            sc = scenario.with_overrides(overrides) if overrides else scenario
            dt = float(sc.get("sim.dt"))
            sim = Simulation(sc, {"sim.duration": min(float(sc.get("sim.duration")), 50 * dt)})
            return summarize(sim, sim.run())
        except Exception:  # the point itself will report the problem
            continue
    return None


def _init_worker(scenario: Scenario, point: Mapping[str, Any] | None, parent: int) -> None:
    """Process-pool worker start-up: Ctrl-C is the parent's business; the worker ends
    if the parent is killed outright; load the kernel."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                os._exit(1)
            except OSError:  # pragma: no cover - not ours to signal: still there
                pass

    threading.Thread(target=watch, name="afe-lab-parent-watch", daemon=True).start()
    _warm(scenario, point)


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (``kill``, a batch system) stops a sweep like Ctrl-C: rows kept."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _warm_quiet(scenario: Scenario, point: Mapping[str, Any] | None) -> bool:
    return _warm(scenario, point) is not None


# ------------------------------------------------------------------- executors


def _mp_context() -> Any:
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        # the server imports numpy, pinocchio and numba once; each worker forks from it
        ctx.set_forkserver_preload(["afe_lab.simulation", "afe_lab.analysis"])
        return ctx
    return mp.get_context("spawn")


def _run_local(scenario: Scenario, todo: Sequence[tuple[int, dict[str, Any]]], workers: int,
               warm_point: Mapping[str, Any] | None) -> Iterator[tuple[int, dict[str, Any]]]:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=max(1, min(workers, len(todo))),
                               mp_context=_mp_context(), initializer=_init_worker,
                               initargs=(scenario, dict(warm_point or {}), os.getpid()))
    clean = False
    try:
        futures = {pool.submit(run_point, scenario, point): (i, point) for i, point in todo}
        for fut in as_completed(futures):
            i, point = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # a worker died (BrokenProcessPool) or similar
                row = _error_row(point, exc)
                if type(exc).__name__ == "BrokenProcessPool":
                    row["message"] = (
                        "BrokenProcessPool: a worker process died (out of memory, a crash, "
                        "or a script that calls sweep() without `if __name__ == "
                        "\"__main__\":`); --resume runs this point again")
            yield i, row
        clean = True
    finally:
        if clean:
            pool.shutdown(wait=True)
        else:
            _abort_pool(pool)


def _abort_pool(pool: Any) -> None:
    """Stop at once: cancel what has not started, end the worker processes we started."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=10)


def _run_dask(scenario: Scenario, todo: Sequence[tuple[int, dict[str, Any]]], workers: int,
              scheduler: str | None,
              warm_point: Mapping[str, Any] | None) -> Iterator[tuple[int, dict[str, Any]]]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("--executor", "dask needs the dask extra: "
                          "pip install 'afe-lab[dask]'") from None
    import logging

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError("--scheduler", f"cannot reach the Dask scheduler "
                              f"{scheduler!r}: {exc}") from None
    else:
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1,
                               processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster)
    futures: list[Any] = []
    clean = False
    try:
        client.run(_warm_quiet, scenario, dict(warm_point or {}))  # every worker loads the kernel
        [shared] = client.scatter([scenario], broadcast=True)
        token = uuid.uuid4().hex[:12]
        index = {}
        for i, point in todo:
            fut = client.submit(run_point, shared, point, key=f"afe-lab-point-{token}-{i}",
                                pure=False)
            futures.append(fut)
            index[fut.key] = (i, point)
        for fut in as_completed(futures):
            i, point = index[fut.key]
            try:
                row = fut.result()
            except Exception as exc:  # a lost worker, a cancelled task
                row = _error_row(point, exc)
            fut.release()
            yield i, row
        clean = True
    finally:
        if not clean:  # Ctrl-C also reaches local workers: their farewells are noise
            for name in ("distributed", "tornado", "asyncio"):
                logging.getLogger(name).setLevel(logging.CRITICAL)
        with contextlib.suppress(Exception):
            if futures:
                client.cancel(futures)
        with contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


# ---------------------------------------------------------------- results.csv


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int | str):
        return str(value)
    return json.dumps(value)


def _parse_cell(text: str | None) -> Any:
    if text is None or text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if text[:1] in "[{":
        with contextlib.suppress(ValueError):
            return json.loads(text)
    return text


def _point_id(point: Mapping[str, Any], keys: Sequence[str]) -> tuple[str, ...]:
    return tuple(_cell(point[k]) for k in keys)


class _ResultsFile:
    """results.csv, appended row by row (flushed); rewritten when a row brings a column."""

    def __init__(self, path: Path, columns: Sequence[str], rows: Sequence[dict[str, str]]) -> None:
        self.path = path
        self.columns = list(columns)
        self.rows: list[dict[str, str]] = list(rows)
        self._file: io.TextIOBase | None = None
        self._rewrite()

    def add(self, row: Mapping[str, Any]) -> None:
        cells = {k: _cell(v) for k, v in row.items()}
        self.rows.append(cells)
        new = [k for k in cells if k not in self.columns]
        if new:
            self.columns += new
            self._rewrite()
            return
        assert self._file is not None
        csv.DictWriter(self._file, self.columns, restval="").writerow(cells)
        self._file.flush()

    def _rewrite(self, rows: Sequence[dict[str, str]] | None = None) -> None:
        if self._file is not None:
            self._file.close()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, self.columns, restval="")
            writer.writeheader()
            writer.writerows(self.rows if rows is None else rows)
        os.replace(tmp, self.path)
        self._file = self.path.open("a", newline="", encoding="utf-8")

    def finish(self, rows: Sequence[dict[str, str]]) -> None:
        """The final file: ``rows`` (grid order), then rows of points outside the grid."""
        self.rows = list(rows)
        self._rewrite()
        self.close()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a results.csv, values parsed (numbers, true/false); a blank metric
    cell is left out, as in the rows :func:`sweep` returns."""
    _, rows = _read_csv(Path(path))
    out = []
    for row in rows:
        parsed = {k: _parse_cell(v) for k, v in row.items()}
        out.append({k: v for k, v in parsed.items() if v is not None or k in FIXED_COLUMNS})
    return out


def _read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):  # a row cut short by a kill: not a result
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text, newline=""))
    rows = [r for r in reader if None not in r and None not in r.values()]
    return list(reader.fieldnames or []), rows


def _scenario_hash(scenario: Scenario) -> str:
    text = json.dumps(scenario.data, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


_Cells = dict[str, str]


def _load_previous(out: Path, scenario: Scenario, axes: Sequence[Axis]
                   ) -> tuple[list[str], dict[tuple[str, ...], _Cells], list[_Cells]]:
    """For --resume: (columns, finished rows by grid point, rows outside this grid)."""
    keys = [a.key for a in axes]
    meta_path = out / META
    if meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            meta = {}
        old_keys = [a.get("key") for a in meta.get("grid", [])]
        if old_keys and old_keys != keys:
            raise ConfigError("--resume", f"{out} holds a sweep over {old_keys}, not {keys}; "
                              "give another --out or drop --resume")
        if meta.get("scenario_hash") not in (None, _scenario_hash(scenario)):
            raise ConfigError("--resume", f"{out} holds a sweep of a different scenario or "
                              "--set overrides; give another --out or drop --resume")
    path = out / RESULTS
    if not path.is_file():
        return [], {}, []
    columns, rows = _read_csv(path)
    missing = [k for k in keys if k not in columns]
    if missing:
        raise ConfigError("--resume", f"{path} has no column {missing[0]!r}: it is not a "
                          "sweep over this grid; give another --out or drop --resume")
    grid_ids = {_point_id(p, keys) for p in grid_points(axes)}
    done: dict[tuple[str, ...], dict[str, str]] = {}
    extra: list[dict[str, str]] = []
    for row in rows:
        if row.get("status") not in FINISHED:
            continue
        pid = tuple(row[k] for k in keys)
        if pid in grid_ids:
            done[pid] = row
        else:
            extra.append(row)
    return columns, done, extra


# ---------------------------------------------------------------------- sweep


def _load(scenario: Scenario | str | Path, overrides: Mapping[str, Any] | Iterable[str]
          ) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario.with_overrides(overrides) if overrides else scenario
    return load_scenario(scenario, overrides or {})


def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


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
    base = _load(scenario, overrides)
    axes = parse_grid(grid)
    validate_grid(base, axes)
    keys = [a.key for a in axes]
    points = grid_points(axes)
    n_workers = int(workers) if workers else _default_workers()
    out_dir = Path(out) if out is not None else None

    rows: dict[int, dict[str, Any]] = {}
    columns = [*keys, *FIXED_COLUMNS]
    previous: list[dict[str, str]] = []
    extra: list[dict[str, str]] = []
    ids = [_point_id(p, keys) for p in points]
    if out_dir is not None and resume:
        old_columns, done, extra = _load_previous(out_dir, base, axes)
        columns += [c for c in old_columns if c not in columns]
        for i, pid in enumerate(ids):
            if pid in done:
                cells = done[pid]
                row = {k: _parse_cell(v) for k, v in cells.items() if k not in keys}
                rows[i] = _ordered({**points[i], **row}, points[i])
                previous.append(cells)
    todo = [(i, p) for i, p in enumerate(points) if i not in rows]

    if todo:
        warm = _warm(base, todo[0][1])  # compile (or load) the kernel before any worker
        numeric = set((warm or {}).get("metrics", {})) | {"t_end", "cond12_margin"}
        if warm is not None and metric not in numeric:
            raise ConfigError("--metric", f"unknown metric {metric!r}; this scenario "
                              f"gives: {sorted(numeric)}")

    results: _ResultsFile | None = None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        meta = {"scenario": base.name, "source": base.source,
                "overrides": _jsonable(overrides), "grid": [a.to_dict() for a in axes],
                "scenario_hash": _scenario_hash(base), "executor": executor}
        (out_dir / META).write_text(json.dumps(meta, indent=2, default=repr) + "\n",
                                    encoding="utf-8")
        results = _ResultsFile(out_dir / RESULTS, columns, previous)

    show = _TerminalProgress(len(points), len(rows)) if progress is None and sys.stderr.isatty() \
        else (progress if callable(progress) else None)
    if isinstance(show, _TerminalProgress):
        for row in rows.values():
            show.count(row)
    interrupted = False
    try:
        if todo:
            if executor == "dask":
                stream = _run_dask(base, todo, n_workers, scheduler, todo[0][1])
            else:
                stream = _run_local(base, todo, n_workers, todo[0][1])
            with _sigterm_as_interrupt(), contextlib.closing(stream):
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
            ordered = [{k: _cell(v) for k, v in rows[i].items()} for i in sorted(rows)]
            results.finish(ordered + extra)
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


# ------------------------------------------------------------------------ map


def _axis_coords(axis: Axis) -> tuple[list[float], dict[str, Any], str]:
    """Plot coordinates of an axis's values, the plotly axis settings, and its title."""
    vals = list(axis.values)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)
    if numeric and axis.log and all(v > 0 for v in vals):
        coords = [math.log10(v) for v in vals]
        ticks = {"tickmode": "array", "tickvals": coords,
                 "ticktext": [f"{v:.3g}" for v in vals]}
        if len(vals) > 12:
            step = math.ceil(len(vals) / 10)
            ticks = {"tickmode": "array", "tickvals": coords[::step],
                     "ticktext": [f"{v:.3g}" for v in vals[::step]]}
        return coords, ticks, f"{axis.key} (log scale)"
    if numeric:
        return [float(v) for v in vals], {}, axis.key
    return (list(map(float, range(len(vals)))),
            {"tickmode": "array", "tickvals": list(range(len(vals))),
             "ticktext": [_cell(v) for v in vals]}, axis.key)


def _finite(value: Any) -> float | None:
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return None


def map_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """How the simulated stability compares with condition (12) over a set of rows."""
    stat = {s: sum(1 for r in rows if r.get("status") == s) for s in STATUSES}
    with_cond = [r for r in rows if r.get("cond12_satisfied") is not None
                 and r.get("status") in FINISHED]
    ok_cond = [r for r in with_cond if r["cond12_satisfied"]]
    stable_violating = [r for r in with_cond
                        if r["status"] == "completed" and not r["cond12_satisfied"]]
    diverged_ok = [r for r in ok_cond if r["status"] == "diverged"]
    margins = [m for r in with_cond if r["status"] == "completed"
               and (m := _finite(r.get("cond12_margin"))) is not None]
    return {
        "points": len(rows), **stat,
        "cond12_satisfied": len(ok_cond),
        "stable_violating_cond12": len(stable_violating),
        "diverged_satisfying_cond12": len(diverged_ok),
        "min_stable_margin": min(margins) if margins else None,
    }


def _summary_text(s: Mapping[str, Any]) -> str:
    parts = [f"{s['points']} points: {s['completed']} completed, {s['diverged']} diverged"
             + (f", {s['error']} errors" if s["error"] else "")]
    parts.append(f"condition (12) holds at {s['cond12_satisfied']}")
    if s["completed"]:
        parts.append(f"stable although (12) fails: {s['stable_violating_cond12']}")
    if s["diverged_satisfying_cond12"]:
        parts.append(f"diverged although (12) holds: {s['diverged_satisfying_cond12']}")
    if s["min_stable_margin"] is not None:
        m = s["min_stable_margin"]
        parts.append(f"smallest K_p/required among stable points: {m:.3g}"
                     + (f" (stable {1 / m:.3g}× beyond (12))" if m < 1 else ""))
    return "; ".join(parts)


def map_figure(rows: Sequence[Mapping[str, Any]], axes: Sequence[Axis],
               metric: str = DEFAULT_METRIC, title: str = "", note: str = "") -> Any:
    """The plotly figure of map.html (see the module docstring)."""
    import plotly.graph_objects as go

    keys = [a.key for a in axes]
    by_id = {_point_id(r, keys): r for r in rows}
    summary = _summary_text(map_summary(rows))
    fig = go.Figure()
    values_all = [v for r in rows if r.get("status") == "completed"
                  and (v := _finite(r.get(metric))) is not None]
    positive = [v for v in values_all if v > 0]
    logc = bool(positive) and len(positive) == len(values_all) and \
        max(positive) / min(positive) >= 100.0

    def colour(v: float | None) -> float | None:
        if v is None:
            return None
        return math.log10(v) if logc else v

    def hover(r: Mapping[str, Any] | None, point: Mapping[str, Any]) -> str:
        lines = [f"{k} = {_cell(point[k])}" for k in keys]
        if r is None:
            return "<br>".join([*lines, "not run"])
        lines.append(f"status: {r.get('status')}")
        v = _finite(r.get(metric))
        lines.append(f"{metric} = {v:.4g}" if v is not None else f"{metric}: —")
        m = _finite(r.get("cond12_margin"))
        if m is not None:
            lines.append(f"K_p / required (12) = {m:.3g}")
        if r.get("status") != "completed":
            lines.append(str(r.get("message", ""))[:120])
        return "<br>".join(lines)

    x_axis = axes[0]
    xc, xticks, xtitle = _axis_coords(x_axis)
    if len(axes) == 1:
        _one_axis(fig, rows, x_axis, xc, metric, logc, hover, by_id)
        fig.update_xaxes(title_text=xtitle, **xticks)
        fig.update_yaxes(title_text=metric, type="log" if logc else "linear")
        visible_sets: list[list[bool]] = []
        slices: list[str] = []
    else:
        y_axis = axes[1]
        yc, yticks, ytitle = _axis_coords(y_axis)
        rest = axes[2:]
        combos = list(itertools.product(*(a.values for a in rest))) or [()]
        visible_sets = []
        slices = []
        for s, combo in enumerate(combos):
            start = len(fig.data)
            fixed = dict(zip([a.key for a in rest], combo, strict=True))
            z, text, cond, stable = [], [], [], []
            div_x, div_y, div_t, err_x, err_y, err_t, ok_x, ok_y = ([] for _ in range(8))
            for j, yv in enumerate(y_axis.values):
                zr, tr, cr, sr = [], [], [], []
                for i, xv in enumerate(x_axis.values):
                    point = {x_axis.key: xv, y_axis.key: yv, **fixed}
                    r = by_id.get(_point_id(point, keys))
                    status = r.get("status") if r else None
                    zr.append(colour(_finite(r.get(metric))) if status == "completed" else None)
                    tr.append(hover(r, point))
                    m = _finite(r.get("cond12_margin")) if r else None
                    cr.append(math.log10(m) if m is not None and m > 0 else None)
                    sr.append(1.0 if status == "completed" else 0.0 if status == "diverged"
                              else None)
                    if status == "diverged":
                        div_x.append(xc[i]), div_y.append(yc[j]), div_t.append(tr[-1])
                    elif status == "error":
                        err_x.append(xc[i]), err_y.append(yc[j]), err_t.append(tr[-1])
                    if r and r.get("cond12_satisfied") is True:
                        ok_x.append(xc[i]), ok_y.append(yc[j])
                z.append(zr), text.append(tr), cond.append(cr), stable.append(sr)
            first = s == 0
            fig.add_trace(go.Heatmap(
                x=xc, y=yc, z=z, text=text, hovertemplate="%{text}<extra></extra>",
                colorscale="Viridis", visible=first, hoverongaps=False,
                colorbar={"title": {"text": f"log10 {metric}" if logc else metric}},
                name=metric, showlegend=False))
            fig.add_trace(go.Scatter(
                x=div_x, y=div_y, mode="markers", name="diverged", visible=first,
                marker={"symbol": "x", "color": "crimson", "size": 11,
                        "line": {"width": 1, "color": "white"}},
                text=div_t, hovertemplate="%{text}<extra></extra>", showlegend=first))
            fig.add_trace(go.Scatter(
                x=err_x, y=err_y, mode="markers", name="error (run raised)", visible=first,
                marker={"symbol": "square-open", "color": "grey", "size": 11},
                text=err_t, hovertemplate="%{text}<extra></extra>", showlegend=first))
            fig.add_trace(go.Scatter(
                x=ok_x, y=ok_y, mode="markers", name="condition (12) holds", visible=first,
                marker={"symbol": "circle-open", "color": COND_COLOUR, "size": 9,
                        "line": {"width": 2}},
                hoverinfo="skip", showlegend=first))
            if _has_level(cond, 0.0) and len(xc) > 1 and len(yc) > 1:
                fig.add_trace(go.Contour(
                    x=xc, y=yc, z=cond, visible=first, showscale=False, hoverinfo="skip",
                    contours={"start": 0.0, "end": 0.0, "size": 1.0, "coloring": "lines"},
                    colorscale=[[0, COND_COLOUR], [1, COND_COLOUR]], line={"width": 3},
                    name="boundary of (12): K_p = required", showlegend=first))
            if _has_level(stable, 0.5) and len(xc) > 1 and len(yc) > 1:
                fig.add_trace(go.Contour(
                    x=xc, y=yc, z=stable, visible=first, showscale=False, hoverinfo="skip",
                    contours={"start": 0.5, "end": 0.5, "size": 1.0, "coloring": "lines"},
                    colorscale=[[0, "black"], [1, "black"]],
                    line={"width": 2, "dash": "dash"},
                    name="simulated stability boundary", showlegend=first))
            visible_sets.append([start, len(fig.data)])
            slices.append(", ".join(f"{k} = {_cell(v)}" for k, v in fixed.items()))
        fig.update_xaxes(title_text=xtitle, showgrid=False, **xticks)
        fig.update_yaxes(title_text=ytitle, showgrid=False, **yticks)
        if len(combos) > 1:
            n = len(fig.data)
            steps = []
            for (a, b), label in zip(visible_sets, slices, strict=True):
                vis = [a <= k < b for k in range(n)]
                steps.append({"method": "update", "args": [{"visible": vis}], "label": label})
            fig.update_layout(sliders=[{"active": 0, "steps": steps, "y": -0.12,
                                        "currentvalue": {"prefix": "slice: "}}])
    header = title or metric
    fig.update_layout(
        title={"text": f"{header}<br><sup>{_wrap(summary + (' — ' + note if note else ''))}"
                       "</sup>"},
        template="plotly_white", plot_bgcolor="#d9d9d9", height=760, margin={"t": 120},
        legend={"orientation": "h", "y": -0.18 if len(axes) > 2 else -0.12},
    )
    return fig


def _wrap(text: str, width: int = 120) -> str:
    """Break a '; '-separated summary into lines for a plotly title."""
    lines: list[str] = []
    for part in text.split("; "):
        if lines and len(lines[-1]) + len(part) + 2 <= width:
            lines[-1] += "; " + part
        else:
            lines.append(part)
    return "<br>".join(lines)


def _has_level(z: list[list[float | None]], level: float) -> bool:
    vals = [v for row in z for v in row if v is not None]
    return bool(vals) and min(vals) < level < max(vals)


def _one_axis(fig: Any, rows: Sequence[Mapping[str, Any]], axis: Axis, xc: list[float],
              metric: str, logc: bool, hover: Callable[..., str],
              by_id: Mapping[tuple[str, ...], Mapping[str, Any]]) -> None:
    import plotly.graph_objects as go

    xs, ys, ts = [], [], []
    div, err, ok = [], [], []
    for i, v in enumerate(axis.values):
        point = {axis.key: v}
        r = by_id.get(_point_id(point, [axis.key]))
        if r is None:
            continue
        y = _finite(r.get(metric))
        if r.get("status") == "completed" and y is not None:
            xs.append(xc[i]), ys.append(y), ts.append(hover(r, point))
        elif r.get("status") == "diverged":
            div.append((xc[i], hover(r, point)))
        elif r.get("status") == "error":
            err.append((xc[i], hover(r, point)))
        if r.get("cond12_satisfied") is True and y is not None:
            ok.append((xc[i], y))
    base = min(ys) if ys else 0.0
    fig.add_trace(go.Scatter(x=xs, y=ys, text=ts, mode="lines+markers", name=metric,
                             hovertemplate="%{text}<extra></extra>"))
    for pts, name, symbol, color in ((div, "diverged", "x", "crimson"),
                                     (err, "error (run raised)", "square-open", "grey")):
        fig.add_trace(go.Scatter(x=[p[0] for p in pts], y=[base] * len(pts),
                                 text=[p[1] for p in pts], mode="markers", name=name,
                                 marker={"symbol": symbol, "color": color, "size": 12},
                                 hovertemplate="%{text}<extra></extra>"))
    fig.add_trace(go.Scatter(x=[p[0] for p in ok], y=[p[1] for p in ok], mode="markers",
                             name="condition (12) holds", hoverinfo="skip",
                             marker={"symbol": "circle-open", "color": COND_COLOUR,
                                     "size": 14}))


def write_map_html(path: str | Path, rows: Sequence[Mapping[str, Any]], axes: Sequence[Axis],
                   metric: str = DEFAULT_METRIC, title: str = "", note: str = "") -> None:
    """map.html: standalone (plotly.js inlined, opens offline)."""
    fig = map_figure(rows, axes, metric, title, note)
    fig.write_html(str(path), include_plotlyjs=True, full_html=True)


# ------------------------------------------------------------------ benchmark


def bench(points: int = 24, workers: Sequence[int] = (1, 2), scenario: str = "paper-sim1",
          overrides: Mapping[str, Any] | Iterable[str] = (), executor: str = "local",
          file: Any = None) -> dict[str, Any]:
    """Points per minute for ``points`` full runs of ``scenario`` with each worker count.

    The points are a K_F axis around the scenario's own gain (every run is a full,
    stable run).  The parent loads the kernel first; a measurement includes starting the
    workers (each loads the kernel once).  Prints a table and returns the figures.
    """
    out = file or sys.stdout
    base = _load(scenario, overrides)
    kf = base.get("gains.K_F")
    kf = float(kf[0] if isinstance(kf, list) else kf)
    grid = {"gains.K_F": [_nice(v) for v in np.linspace(0.75 * kf, 1.25 * kf, int(points))]}
    _warm(base)
    results = []
    reference: list[dict[str, Any]] | None = None
    identical = True
    print(f"scenario {base.name}: {base.get('sim.duration'):g} s simulated per point, "
          f"{points} points, executor {executor}", file=out)
    print(f"{'workers':>7}  {'wall [s]':>8}  {'points/min':>10}  {'speed-up':>8}  "
          f"{'load avg':>8}", file=out)
    for w in workers:
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
        start = time.perf_counter()
        rows = sweep(base, grid, workers=w, executor=executor, progress=False)
        wall = time.perf_counter() - start
        ppm = 60.0 * len(rows) / wall
        if reference is None:
            reference = rows
        identical = identical and rows == reference
        speedup = ppm / results[0]["points_per_minute"] if results else 1.0
        results.append({"workers": w, "wall": wall, "points_per_minute": ppm,
                        "speedup": speedup, "load_average": load,
                        "diverged": sum(r["status"] != "completed" for r in rows)})
        print(f"{w:>7}  {wall:>8.2f}  {ppm:>10.1f}  {speedup:>8.2f}  {load:>8.2f}", file=out)
    print(f"rows identical across worker counts: {'yes' if identical else 'NO'}; load avg "
          "= 1-minute load before each run (other processes on the machine slow it down)",
          file=out)
    top = max(workers)
    ceiling = parallel_ceiling(top) if top > 1 else 1.0
    if top > 1 and results:
        print(f"this machine's ceiling: {top} copies of a fixed CPU-bound loop (no memory, "
              f"no I/O) ran {ceiling:.2f}x as fast as one; the sweep reached "
              f"{results[-1]['speedup'] / ceiling:.0%} of it", file=out)
    return {"scenario": base.name, "points": int(points), "executor": executor,
            "results": results, "speedup": results[-1]["speedup"] if results else None,
            "identical": identical, "machine_ceiling": ceiling}


def _spin(iterations: int) -> float:
    """A fixed CPU-bound loop (the unit of :func:`parallel_ceiling`); its wall time [s]."""
    start = time.perf_counter()
    acc = 0
    for i in range(iterations):
        acc += i * i
    return time.perf_counter() - start if acc >= 0 else math.nan


def parallel_ceiling(workers: int, iterations: int = 6_000_000) -> float:
    """The speed-up this machine gives ``workers`` independent CPU-bound processes.

    One process runs a fixed loop; then ``workers`` processes run it at once.  The
    ratio workers · t₁ / t_parallel is what any process pool can reach here: on a
    virtual machine whose vCPUs share physical cores or are stolen by the host it is
    well below ``workers``.
    """
    import concurrent.futures as cf

    ctx = _mp_context()
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        list(pool.map(_spin, [1000] * workers))  # start every worker first
        one = pool.submit(_spin, iterations).result()
        start = time.perf_counter()
        list(pool.map(_spin, [iterations] * workers))
        together = time.perf_counter() - start
    return workers * one / together


# ------------------------------------------------------------------------ CLI


def add_arguments(parser: Any) -> None:
    """The ``afe-lab sweep`` arguments."""
    parser.description = ("Simulate every point of a grid of settings in parallel and write "
                          "DIR/results.csv and DIR/map.html.")
    parser.add_argument("scenario", help="a scenario or lesson name, or a TOML file")
    parser.add_argument("--grid", action="append", metavar="KEY=START:STOP:N[:log]",
                        help="a grid axis (repeat for more axes); KEY=A,B,C lists values")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="override a key at every point")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: every core)")
    parser.add_argument("--executor", choices=("local", "dask"), default=None,
                        help="local process pool (default) or a Dask cluster")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (implies "
                             "--executor dask; without it a local Dask cluster starts)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the finished rows of DIR/results.csv, run the rest")
    parser.add_argument("--out", default="out", metavar="DIR",
                        help="output folder (default ./out)")
    parser.add_argument("--metric", default=DEFAULT_METRIC,
                        help=f"the metric of map.html (default {DEFAULT_METRIC})")
    parser.add_argument("--no-map", action="store_true", help="skip map.html")
    parser.add_argument("--quiet", action="store_true", help="no progress or summary")
    parser.add_argument("--bench", type=int, default=None, metavar="POINTS",
                        help="instead of a sweep: points per minute of POINTS full runs with "
                             "1 and --workers workers, and the speed-up")


def main(args: Any) -> int:
    """``afe-lab sweep``: returns the exit status."""
    executor = args.executor or ("dask" if args.scheduler else "local")
    if args.bench is not None:
        if args.bench < 1:
            raise ConfigError("--bench", f"must be >= 1 point, got {args.bench}")
        top = args.workers or _default_workers()
        bench(args.bench, tuple(sorted({1, top})), args.scenario, args.set or [], executor)
        return 0
    if not args.grid:
        raise ConfigError("--grid", f"give at least one grid axis ({_SPEC_HELP})")
    out = Path(args.out)
    try:
        rows = sweep(args.scenario, args.grid, overrides=args.set or [], workers=args.workers,
                     executor=executor, scheduler=args.scheduler, out=out, resume=args.resume,
                     metric=args.metric, progress=False if args.quiet else None,
                     write_map=not args.no_map)
    except KeyboardInterrupt:
        done = len(read_results(out / RESULTS)) if (out / RESULTS).is_file() else 0
        if done:
            print(f"interrupted: {done} finished rows kept in {out / RESULTS}; run the same "
                  "command with --resume to complete the sweep", file=sys.stderr)
        else:
            print("interrupted before any point finished", file=sys.stderr)
        return 130
    if not args.quiet:
        print(_summary_text(map_summary(rows)), file=sys.stderr)
        errors = [r for r in rows if r["status"] == "error"]
        if errors:
            print(f"{len(errors)} points raised, e.g. {errors[0]['message']}", file=sys.stderr)
        print(f"wrote {out / RESULTS}" + ("" if args.no_map else f", {out / MAP}"),
              file=sys.stderr)
    return 0


# ``afe_lab.sweep(...)`` calls :func:`sweep`: the module itself is callable.
class _CallableModule(types.ModuleType):
    def __call__(self, *args: Any, **kwargs: Any) -> list[dict[str, Any]]:
        return sweep(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
