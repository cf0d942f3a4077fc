"""Speed as a user meets it, measured: the figures of ``afe-lab bench``.

Each figure is what a user waits for, measured the way they would meet it, beside its
target and the machine's load when it was taken (this 2-core host's speed varies from
hour to hour with what else runs on it).  The commands run as in a user's shell: Python's
bytecode cache on (:func:`user_environment`).

* **step** — µs per 1 ms step of the compiled loop (4 RK4 stages), the median of
  several runs in this process (compiling and loading not timed);
* **end to end** — ``afe-lab run`` with trace.csv, joints.csv and summary.json written,
  as real-time factor: (100 s − 10 s simulated) / (the difference of the two runs' wall
  times), so that start-up cancels; each run a fresh process;
* **warm start** — the wall time of a fresh ``afe-lab run SCENARIO --set
  sim.duration=0.01 --no-report`` (imports, numba's cache, the run, the outputs), the
  median of several;
* **cold compile** — the same with an empty kernel cache (``AFE_LAB_CACHE_DIR`` a new
  folder): what the first run after an install waits;
* **sweep** — a 36-point grid of 20 s runs on 1 and on every worker, against this
  machine's own parallel ceiling measured in the same run (:mod:`afe_lab.sweep.throughput`).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

#: The rows of the table, in order.
FIGURES = ("step", "end-to-end", "warm", "cold", "sweep")


@dataclass
class Figure:
    """One measured figure: its value, the target and whether it was met."""

    name: str
    value: float
    unit: str
    target: str
    met: bool
    load: float
    detail: str = ""


def load_average() -> float:
    """The 1-minute load average (NaN where there is none)."""
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):  # pragma: no cover - not Unix
        return float("nan")


def cpu_model() -> str:
    """The processor's name as the OS reports it ("" where it does not)."""
    import platform

    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def python_loop_ns(iterations: int = 2_000_000) -> float:
    """ns per iteration of a plain CPython loop of additions (the best of three): a
    yardstick of the host, so that figures taken on two machines can be compared (the
    same code gave 6.7 and 12.3 µs per step on two hosts of this VM kind)."""
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        total = 0
        for i in range(iterations):
            total += i
        best = min(best, time.perf_counter() - start)
    return best / iterations * 1e9


def user_environment(extra: dict[str, str] | None = None) -> dict[str, str]:
    """This process's environment as a user's shell has it: Python's bytecode cache on
    (``PYTHONDONTWRITEBYTECODE`` unset, as Python's default is; some containers set it,
    and then every start compiles afe-lab's 150 modules from source, about 0.1 s here)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra or {})
    return env


def _cli(args: Sequence[str], env: dict[str, str] | None = None,
         timeout: float = 900.0) -> float:
    """Wall time [s] of ``python -m afe_lab.cli ARGS`` in a fresh process (the
    environment :func:`user_environment` unless ``env`` is given)."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "afe_lab.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env=env or user_environment())
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):  # 1: a check failed (a shortened run), still a run
        raise RuntimeError(f"afe-lab {' '.join(args)} failed: {proc.stderr.strip()[-400:]}")
    return wall


def _run_args(scenario: str, duration: float, out: Path, overrides: Sequence[str]) -> list[str]:
    sets = [a for o in overrides for a in ("--set", o)]
    return ["run", scenario, *sets, "--set", f"sim.duration={duration:g}", "--no-report",
            "--quiet", "--out", str(out)]


def step_figure(scenario: str, overrides: Sequence[str], repeats: int = 5) -> Figure:
    """µs per step: the median of ``repeats`` full runs of the scenario in this process."""
    from .config.values import parse_override
    from .simulation import Simulation

    sim = Simulation(scenario, dict(parse_override(text) for text in overrides))
    sim.step(10)  # compiling and loading are not timed
    per_step = []
    for _ in range(repeats):
        sim.reset()
        steps = int(round(sim.duration / sim.dt))
        start = time.perf_counter()
        sim.run()
        per_step.append((time.perf_counter() - start) / max(steps, 1) * 1e6)
    us = statistics.median(per_step)
    return Figure("µs per step", us, "µs", "<= 8", us <= 8.0, load_average(),
                  f"{sim.dt * 1e3:g} ms steps, real time x{sim.dt * 1e6 / us:.0f}; "
                  f"min {min(per_step):.2f}")


def end_to_end_figure(scenario: str, overrides: Sequence[str], repeats: int = 3,
                      long: float = 100.0, short: float = 10.0) -> Figure:
    """Real-time factor of ``afe-lab run`` with its tables written: (long − short)
    simulated seconds over the difference of the two runs' wall times (medians)."""
    with tempfile.TemporaryDirectory(prefix="afe-lab-bench-") as tmp:
        out = Path(tmp) / "out"
        _cli(_run_args(scenario, 0.01, out, overrides))  # the kernel loaded once, not timed
        walls_long, walls_short = [], []
        for _ in range(repeats):
            walls_short.append(_cli(_run_args(scenario, short, out, overrides)))
            walls_long.append(_cli(_run_args(scenario, long, out, overrides)))
    diff = statistics.median(walls_long) - statistics.median(walls_short)
    rtf = (long - short) / diff if diff > 0 else float("inf")
    return Figure("end to end", rtf, "x real time", ">= 100", rtf >= 100.0, load_average(),
                  f"afe-lab run {scenario} with trace.csv: {long:g} s in "
                  f"{statistics.median(walls_long):.2f} s, {short:g} s in "
                  f"{statistics.median(walls_short):.2f} s")


def warm_figure(scenario: str, overrides: Sequence[str], repeats: int = 5) -> Figure:
    """Median wall time of a fresh 10 ms run (numba's cache warm)."""
    with tempfile.TemporaryDirectory(prefix="afe-lab-bench-") as tmp:
        out = Path(tmp) / "out"
        _cli(_run_args(scenario, 0.01, out, overrides))  # the cache filled, not timed
        walls = [_cli(_run_args(scenario, 0.01, out, overrides)) for _ in range(repeats)]
    wall = statistics.median(walls)
    return Figure("warm start", wall, "s", "<= 0.8", wall <= 0.8, load_average(),
                  f"afe-lab run {scenario} --set sim.duration=0.01 --no-report; "
                  f"min {min(walls):.2f} s")


def cold_figure(scenario: str, overrides: Sequence[str]) -> Figure:
    """Wall time of a 10 ms run on an empty kernel cache (the first run after an
    install compiles the kernel)."""
    with tempfile.TemporaryDirectory(prefix="afe-lab-bench-") as tmp:
        env = user_environment({"AFE_LAB_CACHE_DIR": str(Path(tmp) / "cache")})
        wall = _cli(_run_args(scenario, 0.01, Path(tmp) / "out", overrides), env=env,
                    timeout=1800)
    return Figure("cold compile", wall, "s", "<= 45", wall <= 45.0, load_average(),
                  "the same 10 ms run, AFE_LAB_CACHE_DIR an empty folder")


def sweep_figure(scenario: str, overrides: Sequence[str], points: int = 36,
                 duration: float = 20.0) -> Figure:
    """A sweep's speed-up on every worker over one, as a share of the machine's own
    parallel ceiling measured in the same run."""
    import io

    from .sweep.executors import default_workers
    from .sweep.throughput import bench

    workers = default_workers()
    text = io.StringIO()
    result = bench(points, tuple(sorted({1, workers})), scenario,
                   [*overrides, f"sim.duration={duration:g}"], file=text)
    ceiling = result["machine_ceiling"]
    share = result["speedup"] / ceiling if workers > 1 else 1.0
    return Figure("sweep / ceiling", 100.0 * share, "%", ">= 90", share >= 0.9, load_average(),
                  f"{points} points of {duration:g} s on {workers} workers: "
                  f"x{result['speedup']:.2f} against the machine's x{ceiling:.2f}; rows "
                  f"identical: {'yes' if result['identical'] else 'NO'}")


MEASURES: dict[str, Callable[[str, Sequence[str]], Figure]] = {
    "step": step_figure, "end-to-end": end_to_end_figure, "warm": warm_figure,
    "cold": cold_figure, "sweep": sweep_figure,
}


def speed_table(scenario: str = "paper-sim1", overrides: Sequence[str] = (),
                only: Sequence[str] | None = None, file: TextIO | None = None) -> list[Figure]:
    """Measure the figures (all, or ``only`` those of :data:`FIGURES`) and print the
    table as each comes in; returns them."""
    out = file or sys.stdout
    names = [f for f in FIGURES if not only or f in only]
    print(f"afe-lab bench: {scenario}, {os.cpu_count()} cores; load = 1-minute load "
          "average when the figure was taken", file=out)
    print(f"host: {cpu_model() or 'unknown CPU'}; a CPython loop of additions "
          f"{python_loop_ns():.0f} ns per iteration (compare hosts by it)", file=out)
    print(f"{'figure':<16} {'value':>10}  {'unit':<12} {'target':<8} {'met':<4} "
          f"{'load':>5}  detail", file=out)
    figures = []
    for name in names:
        fig = MEASURES[name](scenario, overrides)
        figures.append(fig)
        print(f"{fig.name:<16} {fig.value:>10.{_digits(fig.value)}f}  {fig.unit:<12} "
              f"{fig.target:<8} {'yes' if fig.met else 'NO':<4} {fig.load:>5.2f}  "
              f"{fig.detail}", file=out, flush=True)
    return figures


def _digits(value: float) -> int:
    return 2 if abs(value) < 10 else 1 if abs(value) < 1000 else 0


def as_dict(figures: Sequence[Figure]) -> list[dict[str, Any]]:
    """The figures as plain dicts (for a JSON record)."""
    return [dict(vars(f)) for f in figures]
