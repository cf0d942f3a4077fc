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
already imported, or not installed, is left alone.  The BLAS check itself then waits
(:func:`defer_blas_check`): without it, the first compiled function a program loads
imports all of ``scipy.linalg``, 0.18 s, for a flag the kernel never reads.

The same goes for numba's cache loader (:func:`load_cached_without_refresh`): before
it reads a cached function it loads every typing and lowering registry numba has, about
0.2 s, for machine code; the lighter loader initialises numba's runtime only and leaves
the registries to the first compile, which loads them itself.

:func:`collector_paused` holds off Python's cyclic garbage collector while a program
starts: importing numba, pinocchio and this package and loading the compiled kernel
allocate some hundred thousand objects and free almost none, so the collector's passes
(each a walk over everything alive) find nothing; they cost about 0.07 s of a warm
start here.  Reference counting frees everything as usual meanwhile.
"""

from __future__ import annotations

import gc
import importlib.abc
import importlib.util
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: Modules imported at every start by a dependency and used by nothing here: their code
#: runs on first use instead.  Only a module that is reached as an attribute can wait:
#: an ``import`` statement reads the module's ``__spec__``, which loads it (so ``yaml``,
#: which numba imports in case a ``.numba_config.yaml`` exists, about 15 ms, cannot).
DEFERRED_MODULES = ("numpy.f2py",)


def defer_unused_imports() -> list[str]:
    """Make each of :data:`DEFERRED_MODULES` load on first use, and numba's BLAS check
    wait for numba's first use of BLAS (:func:`defer_blas_check`); the names deferred."""
    names = [name for name in DEFERRED_MODULES if defer_import(name)]
    if defer_blas_check():
        names.append(BLAS_MODULE)
    return names


#: What numba imports to check for BLAS, and the numba module that checks at its import.
BLAS_MODULE, BLAS_CHECKER = "scipy.linalg.cython_blas", "numba.np.arraymath"


def defer_blas_check() -> bool:
    """Let ``numba.np.arraymath`` import without importing ``scipy.linalg``; True when
    the hook is set (False when arraymath or scipy.linalg is imported already).

    numba imports arraymath when it loads its first compiled function, and arraymath
    checks for BLAS at its import by importing :data:`BLAS_MODULE`, that is all of
    ``scipy.linalg`` (0.18 s of a 1.1 s warm start here) for a flag that only
    ``np.convolve`` and ``np.correlate`` read.  While arraymath executes, the hook makes
    that one import fail fast, then sets the flag to whether scipy is installed, what the
    check would have found.  numba's own linear algebra (``np.dot`` and ``np.linalg`` in
    compiled code) imports BLAS itself when it compiles, so it works as before.
    """
    if BLAS_CHECKER in sys.modules or "scipy.linalg" in sys.modules:
        return False
    if any(isinstance(f, _BlasCheckFinder) for f in sys.meta_path):
        return True
    sys.meta_path.insert(0, _BlasCheckFinder())
    return True


class _BlasCheckFinder(importlib.abc.MetaPathFinder):
    """Finds ``numba.np.arraymath`` as the next finders do, with a loader that runs it
    under :func:`defer_blas_check`'s hook; leaves ``sys.meta_path`` once used."""

    def find_spec(self, name: str, path: object = None, target: object = None) -> Any:
        if name != BLAS_CHECKER:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:  # pragma: no cover - numba without it
            return spec
        spec.loader = _BlasCheckLoader(spec.loader)
        return spec


class _BlasCheckLoader(importlib.abc.Loader):
    def __init__(self, loader: Any) -> None:
        self.loader = loader

    def __getattr__(self, name: str) -> Any:  # get_source, get_filename, …
        return getattr(self.loader, name)

    def create_module(self, spec: Any) -> Any:
        return self.loader.create_module(spec)

    def exec_module(self, module: Any) -> None:
        block = BLAS_MODULE not in sys.modules and "scipy.linalg" not in sys.modules
        if block:
            sys.modules[BLAS_MODULE] = None  # type: ignore[assignment]  # import: fails fast
        try:
            self.loader.exec_module(module)
        finally:
            if block and BLAS_MODULE in sys.modules and sys.modules[BLAS_MODULE] is None:
                del sys.modules[BLAS_MODULE]
        if block and hasattr(module, "_HAVE_BLAS"):
            try:
                have_scipy = importlib.util.find_spec("scipy") is not None
            except (ImportError, ValueError):  # pragma: no cover
                have_scipy = False
            module._HAVE_BLAS = have_scipy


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


def load_cached_without_refresh() -> bool:
    """Let numba's disk cache load a compiled function without first loading all of
    numba's typing and lowering registries; True when numba's loader is (now) the
    lighter one, False when numba is not there or its loader is not the one this
    replaces.

    Before it reads a cached function, numba's ``Cache.load_overload`` calls
    ``target_context.refresh()`` "to ensure it is initialized": that imports some thirty
    modules of implementations (numba's random generators, typed containers,
    polynomials, jitclass, …) and builds the typing templates of every registered
    overload, about 0.2 s of a 1 s warm start here, for code that is machine code
    already.  What a cached function needs to run is numba's runtime (NRT), whose
    ``rtsys.initialize`` the refresh calls first: the lighter loader calls only that.
    Whatever compiles afterwards loads the registries itself (numba's compiler
    refreshes both contexts before it types anything), so a student's own ``numba.njit``
    code, and a cache miss, work as before.  numba is pinned (pyproject.toml): the
    original loader is checked to be the two calls this assumes before it is replaced.
    """
    try:
        from numba.core import caching
        from numba.core.runtime import rtsys
    except ImportError:  # pragma: no cover - numba missing
        return False
    original = caching.Cache.load_overload
    if getattr(original, "_afe_lab_light", False):
        return True
    code = getattr(original, "__code__", None)
    names = set(code.co_names) if code is not None else set()
    if not {"refresh", "_load_overload", "_guard_against_spurious_io_errors"} <= names:
        return False  # pragma: no cover - a numba whose loader differs: leave it

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        """numba's ``Cache.load_overload`` with the runtime initialised, not the
        registries (:func:`load_cached_without_refresh`)."""
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    load_overload._afe_lab_light = True  # type: ignore[attr-defined]
    caching.Cache.load_overload = load_overload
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
