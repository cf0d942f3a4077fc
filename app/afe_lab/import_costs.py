"""Start-up costs of third-party imports that this package defers (the one place that
touches another package's import machinery).

A warm ``afe-lab run`` of 10 ms spends most of its second importing and loading, not
simulating (docs/architecture.md, "Where the time goes now").  One cost is nobody's
choice: when numba loads its first compiled function it imports
``numba.np.arraymath``, which checks for BLAS by importing ``scipy.linalg.cython_blas``;
scipy ≥ 1.17 imports its vendored ``array_api_compat``, which copies every public name
of numpy, and numpy 2 imports its lazily-loaded submodules when they are read; so every
start paid ``numpy.f2py`` (the Fortran wrapper generator, whose ``crackfortran``
compiles some hundred regular expressions at import): about 0.11 s of a 1.2 s start on
this machine, for a tool that nothing here uses.

:func:`defer_unused_imports` registers such modules (:data:`DEFERRED_MODULES`) with the
standard library's :class:`importlib.util.LazyLoader`: the module object exists, and its
code runs the first time one of its attributes is read (``numpy.f2py.run_main``,
``python -m numpy.f2py`` and ``from numpy import f2py`` all work as before).  A module
already imported, or not installed, is left alone.

:func:`collector_paused` holds off Python's cyclic garbage collector while a program
starts: importing numba, pinocchio and this package and loading the compiled kernel
allocate some hundred thousand objects and free almost none, so the collector's passes
(each a walk over everything alive) find nothing; they cost about 0.07 s of a warm
start here.  Reference counting frees everything as usual meanwhile.
"""

from __future__ import annotations

import gc
import importlib.util
import sys
from collections.abc import Iterator
from contextlib import contextmanager

#: Modules imported at every start by a dependency and used by nothing here: their code
#: runs on first use instead.  Only a module that is reached as an attribute can wait:
#: an ``import`` statement reads the module's ``__spec__``, which loads it (so ``yaml``,
#: which numba imports in case a ``.numba_config.yaml`` exists, about 15 ms, cannot).
DEFERRED_MODULES = ("numpy.f2py",)


def defer_unused_imports() -> list[str]:
    """Make each of :data:`DEFERRED_MODULES` load on first use; the names it deferred."""
    return [name for name in DEFERRED_MODULES if defer_import(name)]


def defer_import(name: str) -> bool:
    """Make the module ``name`` load on first use (an attribute read) instead of at
    import; True when it did, False when it was imported already or is not installed."""
    if name in sys.modules:
        return False
    parent_name, _, child = name.rpartition(".")
    parent = importlib.import_module(parent_name) if parent_name else None
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):  # pragma: no cover - a numpy without f2py
        return False
    if spec is None or spec.loader is None:
        return False
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)  # lazy: this only arms the first attribute access
    if parent is not None:  # numpy's own __getattr__ would import it for real
        setattr(parent, child, module)
    return True


@contextmanager
def collector_paused() -> Iterator[None]:
    """The cyclic garbage collector off inside the block, and as it was after it."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
