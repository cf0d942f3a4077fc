"""The fast serializer's converters (:func:`~._viser_compat.install_fast_serializer`):
a message field's value as viser's ``_prepare_for_serialization`` makes it for the
field's type hint (numpy arrays into viser's binary buffers, tagged with their dtype),
or :class:`Unsupported` for any other value, which then takes viser's own path.  Plain
Python: what it knows of viser is the wire format, tested against viser's output in
tests/server/test_viser_compat.py."""

from __future__ import annotations

import typing
from collections.abc import Callable
from typing import Any

import numpy as np


class Unsupported(Exception):
    """A value the fast serializer does not handle: use viser's serializer."""


Converter = Callable[[Any, list[memoryview] | None], Any]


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
    raise Unsupported


def _string(v: Any, buffers: list[memoryview] | None) -> Any:
    if type(v) is not str:
        raise Unsupported
    return v


def _float_tuple(length: int) -> Converter:
    def convert(v: Any, buffers: list[memoryview] | None) -> Any:
        if type(v) is not tuple or len(v) != length:
            raise Unsupported
        out = []
        for x in v:
            tx = type(x)
            if tx is not float and tx is not int:
                raise Unsupported
            out.append(float(x))
        return tuple(out)

    return convert


def converter(hint: Any) -> Converter | None:
    if hint is str:
        return _string
    if hint == typing.Dict[str, Any]:  # noqa: UP006 - the hint as viser writes it
        return _value
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if args and all(a is float for a in args):
            return _float_tuple(len(args))
    return None
