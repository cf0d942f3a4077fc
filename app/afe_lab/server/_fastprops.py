"""Cheaper assignments for the per-frame updates (uPlot data, arrow and trail points,
the robot's joint orientations).

viser casts every assigned value against the prop's type hint, and its cast builds a
``numpy.typing`` generic for each comparison: measured here, 165 µs of the 217 µs of a
uPlot data update.  The lab assigns values that already have the declared type (fresh
float64 arrays for uPlot, fresh float32 arrays for points), so it can store and queue
them directly, as viser's own assignment does after its cast.  If the handle is not
what this expects (another viser version), the public assignment is used.
"""

from __future__ import annotations

from typing import Any

try:  # viser's message for a node's orientation (a private module: checked, not assumed)
    from viser._messages import SetOrientationMessage as _SetOrientation
except ImportError:  # pragma: no cover - another viser
    _SetOrientation = None


def assign(handle: Any, name: str, value: Any) -> None:
    """``handle.<name> = value`` without viser's type casting; ``value`` must be fresh
    (not aliased with a buffer the caller mutates later) and of the declared type."""
    impl = handle.__dict__.get("_impl")
    queue = getattr(handle, "_queue_update", None)
    props = getattr(impl, "props", None)
    if impl is None or queue is None or props is None or not hasattr(props, name):
        setattr(handle, name, value)
        return
    if getattr(impl, "removed", False):
        raise RuntimeError(f"Cannot assign to {name!r} on a removed {type(handle).__name__}.")
    setattr(props, name, value)
    queue(name, value)


def set_orientation(handle: Any, wxyz: tuple[float, float, float, float]) -> None:
    """``handle.wxyz = wxyz`` for a scene node, without viser's cast and its numpy
    ``allclose`` against the current value (~25 µs of a 30 µs assignment here): the
    caller sends only orientations that changed.  Falls back to the public setter."""
    impl = getattr(handle, "_impl", None)
    current = getattr(impl, "wxyz", None)
    queue = getattr(getattr(impl, "api", None), "_queue_scene_message", None)
    if _SetOrientation is None or queue is None or current is None or len(wxyz) != 4:
        handle.wxyz = wxyz
        return
    current[:] = wxyz
    queue(_SetOrientation(impl.name, wxyz))
