"""Let the stepping loops run in parallel: a GIL-free build of the compiled step.

A step of the closed loop costs about 50 µs; 30 students at 1 kHz need 30 000 steps
per second, 1.5 s of CPU per second: more than one core.  The compiled loop
(``afe_lab.closed_loop.advance``) holds the GIL, so a second stepping thread would
only wait.  This module compiles the *same* Python function once more with
``nogil=True`` (its own numba cache entry, next to the core's) and points
``afe_lab.simulation`` at it, so two stepping loops use both cores.

Stop-gap until the core compiles ``advance`` with ``nogil=True`` itself: then
:func:`enable_parallel_stepping` sees that and changes nothing.  The numbers are
identical (same code, same flags but the GIL; a test checks it bit for bit).
"""

from __future__ import annotations

import logging
import threading
import types
from typing import Any

log = logging.getLogger("afe_lab.server")
_lock = threading.Lock()
_enabled: bool | None = None


def _releases_gil(dispatcher: Any) -> bool:
    return bool(getattr(dispatcher, "targetoptions", {}).get("nogil"))


def enable_parallel_stepping() -> bool:
    """Make ``Simulation.step`` release the GIL while it integrates.  Returns True when
    it does (numba available and the build worked); idempotent."""
    global _enabled
    with _lock:
        if _enabled is not None:
            return _enabled
        _enabled = False
        from .. import closed_loop, jit, simulation

        core = closed_loop.advance
        if _releases_gil(core):
            _enabled = True
            return True
        if not jit.JIT_ENABLED or not hasattr(core, "py_func"):
            return False
        try:
            import numba

            py = core.py_func
            clone = types.FunctionType(py.__code__, py.__globals__, "advance_nogil",
                                       py.__defaults__, py.__closure__)
            clone.__qualname__ = "advance_nogil"
            clone.__module__ = py.__module__
            clone.__doc__ = py.__doc__
            fast = numba.njit(cache=True, nogil=True, fastmath=False,
                              error_model="numpy")(clone)
        except Exception as exc:  # pragma: no cover - numba problems: stay single-threaded
            log.warning("parallel stepping unavailable (%r); using one stepping thread", exc)
            return False
        simulation.advance = fast
        _enabled = True
        return True


def parallel_stepping_enabled() -> bool:
    return bool(_enabled)
