"""Compilation of the inner loop with numba.

The closed loop (plant, environment, controller, observers, RK4) runs in compiled
loops over small float arrays: in CPython every call on a 2×2 array costs 1–6 µs of
overhead, more than its arithmetic, and the paper's Simulation 1 takes 20 000 steps of
four stages each.  Compiled, a step costs a few microseconds.

``njit`` compiles with numba's on-disk cache (``NUMBA_CACHE_DIR`` may point it
elsewhere).  ``AFE_LAB_NO_JIT=1`` (or numba missing) runs the very same functions as
plain Python: slow, but the same code and the same numbers, which is how the tests
check that compilation changes nothing.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED = os.environ.get("AFE_LAB_NO_JIT", "") in ("", "0")

try:  # pragma: no cover - exercised by the environment, not by a test
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None
    JIT_ENABLED = False


def njit(func: F) -> F:
    """numba.njit(cache=True, fastmath=False) when enabled, else the function itself."""
    if not JIT_ENABLED or _numba is None:
        return func
    return _numba.njit(cache=True, fastmath=False, error_model="numpy")(func)  # type: ignore[return-value]
