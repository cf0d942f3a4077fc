"""``afe-lab sweep --bench``: a sweep's throughput (points per minute) with 1 and more
workers, against this machine's own parallel ceiling."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .executors import mp_context
from .grid import nice
from .point import warm
from .run import load_base
from .run import sweep as run_sweep


def bench(points: int = 24, workers: Sequence[int] = (1, 2), scenario: str = "paper-sim1",
          overrides: Mapping[str, Any] | Iterable[str] = (), executor: str = "local",
          file: Any = None) -> dict[str, Any]:
    """Points per minute for ``points`` full runs of ``scenario`` with each worker count.

    The points are a K_F axis around the scenario's own gain (every run is a full,
    stable run).  The parent loads the kernel and starts the pools' forkserver first
    (once for every measurement); a measurement includes starting the workers (forked
    with the kernel in memory).  Prints a table and returns the figures.
    """
    out = file or sys.stdout
    base = load_base(scenario, overrides)
    kf = base.get("gains.K_F")
    kf = float(kf[0] if isinstance(kf, list) else kf)
    grid = {"gains.K_F": [nice(v) for v in np.linspace(0.75 * kf, 1.25 * kf, int(points))]}
    warm(base)
    start_forkserver()  # its start-up (imports, the kernel) is paid once, before any timing
    top = max(workers)
    # the ceiling before and after the sweeps: the host's load changes minute to minute
    ceiling_before = parallel_ceiling(top) if top > 1 else 1.0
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
        rows = run_sweep(base, grid, workers=w, executor=executor, progress=False)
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
    ceiling_after = parallel_ceiling(top) if top > 1 else 1.0
    ceiling = 0.5 * (ceiling_before + ceiling_after)
    if top > 1 and results:
        print(f"this machine's ceiling: {top} copies of a fixed CPU-bound loop (no memory, "
              f"no I/O) ran {ceiling_before:.2f}x as fast as one before the sweeps, "
              f"{ceiling_after:.2f}x after; the sweep reached "
              f"{results[-1]['speedup'] / ceiling:.0%} of their mean", file=out)
    return {"scenario": base.name, "points": int(points), "executor": executor,
            "results": results, "speedup": results[-1]["speedup"] if results else None,
            "identical": identical, "machine_ceiling": ceiling,
            "machine_ceiling_range": (ceiling_before, ceiling_after)}


def start_forkserver() -> None:
    """Start the pools' forkserver now (it imports the simulator and loads the kernel
    once, :data:`~afe_lab.sweep.executors.FORKSERVER_PRELOAD`), so that neither worker
    count's measurement includes it."""
    import concurrent.futures as cf

    with cf.ProcessPoolExecutor(max_workers=1, mp_context=mp_context()) as pool:
        pool.submit(_spin, 1).result()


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

    ctx = mp_context()
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        list(pool.map(_spin, [1000] * workers))  # start every worker first
        one = pool.submit(_spin, iterations).result()
        start = time.perf_counter()
        list(pool.map(_spin, [iterations] * workers))
        together = time.perf_counter() - start
    return workers * one / together

