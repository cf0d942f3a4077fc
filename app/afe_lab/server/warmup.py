"""Before a lab accepts clients: the simulator compiled (or loaded from numba's cache) for
every lesson's kind, and the imports and files a first client would otherwise wait for."""

from __future__ import annotations

import threading
import time
from typing import Any

from ..config.scenario import Scenario
from ..errors import ConfigError
from ..model.robot import load_robot
from ..simulation import Simulation
from .console import install_warning_filter
from .scene import parsed_urdf


def warm_up(scenarios: list[Scenario], verbose: bool) -> None:
    """Build and step a throwaway simulation of every lesson's kind before accepting
    clients: the first step of a fresh install compiles the simulator."""
    done = threading.Event()

    def note() -> None:
        if not done.is_set() and verbose:
            print("afe-lab: compiling the simulator (first run only)…", flush=True)

    timer = threading.Timer(4.0, note)  # loading the compiled code takes ~1-2 s
    timer.daemon = True
    timer.start()
    t0 = time.perf_counter()
    try:
        seen = set()
        for sc in scenarios:
            kind = (sc.get("robot"), sc.get("environment.type"))
            if kind in seen:
                continue
            seen.add(kind)
            try:
                sim = Simulation(sc, {"sim.duration": 1.0}, ring_capacity=100)
                sim.step(20)
                sim.run()  # also the end-of-run path
            except ConfigError:
                continue
    finally:
        done.set()
        timer.cancel()
    elapsed = time.perf_counter() - t0
    if elapsed > 4.0 and verbose:
        print(f"afe-lab: simulator ready ({elapsed:.0f} s)", flush=True)


def preload(scenario: Scenario) -> Any:
    """Imports and files a first client would otherwise wait for (trimesh takes seconds
    to import; parsing a URDF 0.1–0.2 s); returns the lesson's parsed URDF."""
    import viser.extras  # noqa: F401 - the import is the point

    install_warning_filter()
    return parsed_urdf(load_robot(str(scenario.get("robot"))).urdf_path)
