"""The start-up costs afe-lab defers (afe_lab.import_costs): numpy.f2py is not run by a
simulation, yet works when asked for; the collector is paused inside the block only."""

from __future__ import annotations

import gc
import subprocess
import sys
import textwrap

from afe_lab.import_costs import collector_paused


def _python(code: str) -> str:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_a_run_does_not_execute_f2py_and_f2py_still_works() -> None:
    out = _python("""
        import sys
        from afe_lab.config.scenario import load_scenario
        from afe_lab.simulation import Simulation
        sim = Simulation(load_scenario("paper-sim1", ["sim.duration=0.005"]))
        trace = sim.run()
        print("ran", len(trace["t"]) > 0)
        print("f2py executed", "numpy.f2py.crackfortran" in sys.modules)
        import numpy
        import numpy.f2py
        from numpy import f2py
        print("same", f2py is numpy.f2py is sys.modules["numpy.f2py"])
        print("usable", callable(numpy.f2py.run_main), "numpy.f2py.crackfortran" in sys.modules)
    """)
    assert "ran True" in out
    assert "f2py executed False" in out  # deferred: 0.11 s of every start
    assert "same True" in out
    assert "usable True True" in out  # the first attribute read loads it


def test_collector_paused_restores_the_state_it_found() -> None:
    assert gc.isenabled()
    with collector_paused():
        assert not gc.isenabled()
    assert gc.isenabled()
    gc.disable()
    try:
        with collector_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()  # a caller's own choice is kept
    finally:
        gc.enable()
    try:
        with collector_paused():
            raise ValueError("inside")
    except ValueError:
        pass
    assert gc.isenabled()
