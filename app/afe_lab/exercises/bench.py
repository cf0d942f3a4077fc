"""``afe-lab bench --controller FILE``: how fast a Python controller runs a scenario —
the real-time factor the live lab needs (≥ 5× on paper-sim1 keeps it real time with
room), and where the time goes: the student's ``step`` against the runner's share (the
compiled plant step, the measurement, reading the estimates); for a controller, also what
``afe-lab serve --controller`` steps: the pair of it and the built-in law
(:class:`~.pair.LockstepPair`), 20 steps per call as the lab's 20 ms ticks."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from .base import Observer
from .loader import load_class
from .pair import LockstepPair
from .runner import ExternalSimulation

#: The real-time factor a Python controller should reach on paper-sim1.
TARGET_REAL_TIME = 5.0


def _timed(cls: type, spent: list[float]) -> type:
    """A subclass of ``cls`` whose ``step`` adds its own wall time to ``spent[0]``."""
    inner = cls.step

    def step(self: Any, *args: Any) -> Any:
        start = time.perf_counter()
        try:
            return inner(self, *args)
        finally:
            spent[0] += time.perf_counter() - start

    return type(cls.__name__, (cls,), {"step": step, "__module__": cls.__module__})


def bench_controller(scenario: str, spec: str, overrides: Mapping[str, Any] | None = None
                     ) -> dict[str, float]:
    """Time one run of ``scenario`` with the class of ``spec`` (start-up not timed); print
    the figures and return them."""
    cls = load_class(spec)
    spent = [0.0]
    timed = _timed(cls, spent)
    role = "observer" if issubclass(cls, Observer) else "controller"
    sim = ExternalSimulation(scenario, overrides or {}, **{role: timed})
    sim.step(10)  # compilation, caches and first calls are not timed
    sim.reset()
    spent[0] = 0.0
    start, cpu0 = time.perf_counter(), time.process_time()
    sim.run()
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    steps = max(sim.steps, 1)
    figures = {"steps": float(sim.steps), "simulated_s": sim.t, "wall_s": wall, "cpu_s": cpu,
               "us_per_step": wall / steps * 1e6, "student_us_per_step": spent[0] / steps * 1e6,
               "runner_us_per_step": (wall - spent[0]) / steps * 1e6,
               "real_time_factor": sim.t / wall if wall > 0 else float("inf"),
               "cpu_real_time_factor": sim.t / cpu if cpu > 0 else float("inf")}
    print(f"scenario          {sim.scenario.name} ({sim.definition.name}), sampled at "
          f"{1 / sim.dt:g} Hz")
    print(f"{role:<18}{cls.__name__} ({spec})")
    print(f"simulated         {sim.t:.3f} s in {sim.steps} steps ({sim.state.status})")
    print(f"wall time         {wall:.3f} s  (CPU {cpu:.3f} s)")
    print(f"time per step     {figures['us_per_step']:.1f} µs: your step "
          f"{figures['student_us_per_step']:.1f} µs, the runner "
          f"{figures['runner_us_per_step']:.1f} µs")
    print(f"real-time factor  {figures['real_time_factor']:.1f}x   (target >= "
          f"{TARGET_REAL_TIME:g}x for the live lab)")
    if cpu > 0 and cpu < 0.8 * wall:  # other processes took the core: say so
        print(f"on CPU time       {sim.t / cpu:.1f}x   (this process had {100 * cpu / wall:.0f} % "
              "of a core: the machine is busy)")
    if sim.state.status == "error":
        print(f"error             {sim.state.message}")
    elif role == "controller":
        figures.update(bench_pair(scenario, cls, overrides, sim.steps))
    return figures


def bench_pair(scenario: str, cls: type, overrides: Mapping[str, Any] | None,
               steps: int, chunk: int = 20) -> dict[str, float]:
    """Time ``steps`` steps of the lab's pair (the built-in law and ``cls`` in lockstep,
    ``chunk`` steps per call); print the CPU per step and its real-time factor."""
    pair = LockstepPair(scenario, cls, overrides)
    pair.step(10)
    pair.reset()
    cpu0 = time.thread_time()
    done = 0
    while done < steps and not (pair.student.finished or pair.reference.finished):
        pair.step(min(chunk, steps - done))
        done += chunk
    cpu = time.thread_time() - cpu0
    n = max(pair.student.steps, 1)
    us = cpu / n * 1e6
    factor = pair.student.t / cpu if cpu > 0 else float("inf")
    print(f"in the lab        {us:.1f} µs of CPU per step beside the built-in law (two "
          f"simulations in lockstep): {factor:.1f}x real time on one core")
    return {"pair_cpu_us_per_step": us, "pair_cpu_real_time_factor": factor}
