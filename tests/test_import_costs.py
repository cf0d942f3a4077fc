"""The start-up costs afe-lab defers (afe_lab.import_costs): numpy.f2py and scipy.linalg
are not run by a simulation, yet work when asked for; the collector is paused inside the
block only."""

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


def test_a_run_does_not_import_scipy_linalg_and_numba_linear_algebra_still_works() -> None:
    """numba's BLAS check at the import of numba.np.arraymath would import all of
    scipy.linalg (0.18 s of a warm start); it waits until numba compiles linear algebra."""
    out = _python("""
        import importlib.util, sys
        import numpy as np
        from afe_lab.config.scenario import load_scenario
        from afe_lab.simulation import Simulation
        sim = Simulation(load_scenario("paper-sim1", ["sim.duration=0.005"]))
        print("ran", len(sim.run()["t"]) > 0)
        import numba
        import numba.np.arraymath as arraymath
        print("scipy.linalg imported", "scipy.linalg" in sys.modules)
        print("flag as the check finds it",
              arraymath._HAVE_BLAS == (importlib.util.find_spec("scipy") is not None))
        print("hook gone", not any("BlasCheck" in type(f).__name__ for f in sys.meta_path))

        @numba.njit
        def dot_and_solve(a, b):
            return np.dot(a, b) + np.linalg.solve(a, b)

        a = np.array([[2.0, 1.0], [1.0, 3.0]])
        b = np.array([1.0, 2.0])
        print("linear algebra", np.allclose(dot_and_solve(a, b), a @ b + np.linalg.solve(a, b)))
    """)
    assert "ran True" in out
    assert "scipy.linalg imported False" in out
    assert "flag as the check finds it True" in out
    assert "hook gone True" in out
    assert "linear algebra True" in out


def test_a_cached_kernel_loads_without_numbas_registries_and_numba_still_compiles() -> None:
    """numba's cache loader would first load every typing and lowering registry (0.2 s of
    a warm start); the lighter loader initialises numba's runtime only, and whatever
    compiles afterwards (a student's numba code, a cache miss) loads them itself."""
    out = _python("""
        import sys
        import numpy as np
        from afe_lab.config.scenario import load_scenario
        from afe_lab.simulation import Simulation
        first = Simulation(load_scenario("paper-sim1", ["sim.duration=0.005"])).run()
        import numba
        from numba.core import caching
        from numba.core.runtime import rtsys
        print("light loader", getattr(caching.Cache.load_overload, "_afe_lab_light", False))
        registries = ("numba.np.random.generator_core", "numba.typed.typeddict",
                      "numba.np.polynomial.polynomial_core", "numba.np.linalg")
        print("registries loaded", [name for name in registries if name in sys.modules])
        print("runtime initialised", rtsys._init)

        @numba.njit
        def uses_the_registries(n):
            items = numba.typed.List()
            for i in range(n):
                items.append(np.sqrt(float(i)))
            return np.linalg.norm(np.array([items[n - 1], 0.0])), len(items)

        print("compiles", uses_the_registries(10) == (3.0, 10))
        again = Simulation(load_scenario("paper-sim1", ["sim.duration=0.005"])).run()
        print("same trace", all(np.array_equal(first[k], again[k]) for k in first))
    """)
    assert "light loader True" in out
    assert "registries loaded []" in out  # a run loaded none of them
    assert "runtime initialised True" in out
    assert "compiles True" in out
    assert "same trace True" in out
