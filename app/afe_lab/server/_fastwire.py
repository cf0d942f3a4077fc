"""A faster serialization of the few viser messages the lab sends every frame.

Every message viser sends is turned into a dict by ``Message.as_serializable_dict``,
which walks each value against the message's type hints (``get_origin``,
``is_dataclass``, numpy checks) in Python: 10–25 µs per message, measured here.  A
student's view sends about 190 such messages per second (five uPlot data updates at
20 Hz, the joint orientations and the force arrows at 30 Hz), which made viser's
event loop the largest consumer of the server's one GIL with 30 students.

:func:`install` gives the per-frame message classes (``GuiUpdateMessage``,
``SceneNodeUpdateMessage``, ``SetOrientationMessage``, ``SetPositionMessage``) a
serializer that builds the very same dict directly: strings, Python numbers, tuples,
lists, dicts and numpy arrays (the arrays go into viser's binary buffers exactly as
viser puts them).  Any other value (a numpy scalar, a dataclass, ...) falls back to
viser's own method for that message, so the wire format never changes; a test checks
both paths against viser's output.  A class whose fields or hints are not the
expected ones (another viser) keeps viser's method.
"""

from __future__ import annotations

import threading
import typing
from collections.abc import Callable
from typing import Any

import numpy as np

_lock = threading.Lock()
_installed: dict[str, Any] = {}  # class name -> viser's original method


class _Unsupported(Exception):
    """A value the fast path does not handle: use viser's serializer."""


def _value(v: Any, buffers: list[memoryview] | None) -> Any:
    """A value of a ``Dict[str, Any]`` field, as viser's ``_prepare_for_serialization``
    with annotation ``Any`` makes it."""
    t = type(v)
    if t is str or t is float or t is int or t is bool or v is None:
        return v
    if t is np.ndarray:
        data = v.data if v.flags.c_contiguous else v.copy().data
        if buffers is None:
            return data
        buffers.append(data)
        return {"__binary_index": len(buffers) - 1, "dtype": v.dtype.str}
    if t is tuple:
        return tuple([_value(x, buffers) for x in v])
    if t is list:
        return [_value(x, buffers) for x in v]
    if t is dict:
        return {k: _value(x, buffers) for k, x in v.items()}
    raise _Unsupported


def _string(v: Any, buffers: list[memoryview] | None) -> Any:
    if type(v) is not str:
        raise _Unsupported
    return v


def _float_tuple(length: int) -> Callable[[Any, list[memoryview] | None], Any]:
    def convert(v: Any, buffers: list[memoryview] | None) -> Any:
        if type(v) is not tuple or len(v) != length:
            raise _Unsupported
        out = []
        for x in v:
            tx = type(x)
            if tx is not float and tx is not int:
                raise _Unsupported
            out.append(float(x))
        return tuple(out)

    return convert


def _converter(hint: Any) -> Callable[[Any, list[memoryview] | None], Any] | None:
    if hint is str:
        return _string
    if hint == typing.Dict[str, Any]:  # noqa: UP006 - the hint as viser writes it
        return _value
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if args and all(a is float for a in args):
            return _float_tuple(len(args))
    return None


def _fast_method(cls: type, original: Callable[..., dict[str, Any]],
                 fields: list[tuple[str, Callable[[Any, list[memoryview] | None], Any]]],
                 ) -> Callable[..., dict[str, Any]]:
    name = cls.__name__

    def as_serializable_dict(self: Any, binary_buffers: list[memoryview] | None = None
                             ) -> dict[str, Any]:
        start = None if binary_buffers is None else len(binary_buffers)
        try:
            out = {f: convert(getattr(self, f), binary_buffers) for f, convert in fields}
        except _Unsupported:
            if binary_buffers is not None:
                del binary_buffers[start:]
            return original(self, binary_buffers)
        out["type"] = name
        return out

    as_serializable_dict.__doc__ = original.__doc__
    return as_serializable_dict


def install() -> list[str]:
    """Give the per-frame message classes the fast serializer (idempotent); returns the
    names of the classes that have it."""
    with _lock:
        if _installed:
            return sorted(_installed)
        try:
            from viser import _messages as messages
            from viser.infra import _messages as infra
        except ImportError:  # pragma: no cover - another viser
            return []
        for cls_name in ("GuiUpdateMessage", "SceneNodeUpdateMessage",
                         "SetOrientationMessage", "SetPositionMessage"):
            cls = getattr(messages, cls_name, None)
            try:
                hints = infra.get_type_hints_cached(cls)
                names = list(infra.wire_field_names(cls))
                original = cls.as_serializable_dict  # type: ignore[union-attr]
            except Exception:  # pragma: no cover - another viser
                continue
            fields = [(f, _converter(hints.get(f))) for f in names]
            if not names or any(c is None for _, c in fields):
                continue  # pragma: no cover - another viser
            cls.as_serializable_dict = _fast_method(  # type: ignore[union-attr]
                cls, original, fields)  # type: ignore[arg-type]
            _installed[cls_name] = original
        return sorted(_installed)


def original_serializer(cls_name: str) -> Callable[..., dict[str, Any]] | None:
    """viser's own method for a class :func:`install` changed (for tests)."""
    return _installed.get(cls_name)
