"""The one seam to viser's private internals: every fast path of the lab that reaches
past viser's public API lives here, each with viser's public path as its fallback.

viser is pinned to :data:`TESTED_VISER` (``pyproject.toml``); on another version a fast
path whose internals are not the expected ones turns itself off, the lab still works
(slower), and :func:`log_fast_paths` says so at start-up, one line per path.  The
compatibility tests (``tests/server/test_viser_compat.py``) check that every path is on
for the installed viser and gives what viser's public path gives, and skip, naming the
version, on a viser outside the tested range.

The fast paths, measured on this stack:

* **serializer** — viser turns every message into a dict by walking its values against
  the message's type hints in Python (10–25 µs a message); a student's view sends about
  190 per second (five uPlot data updates at 20 Hz, joint orientations and force arrows
  at 30 Hz).  :func:`install_fast_serializer` gives the per-frame message classes a
  serializer that builds the very same dict (numpy arrays into viser's binary buffers
  exactly as viser puts them); any other value (a numpy scalar, a dataclass, ...)
  falls back to viser's method for that message, so the wire format never changes.
* **direct property assignment** — viser casts every assigned value against the prop's
  type hint, and the cast builds a ``numpy.typing`` generic per comparison (165 µs of
  the 217 µs of a uPlot data update).  The lab assigns fresh values of the declared
  type, so :func:`assign` stores and queues them as viser does after its cast.
* **direct orientation** — :func:`set_orientation` skips the cast and the numpy
  ``allclose`` against the current value (~25 µs of a 30 µs assignment).
* **URDF frames** — :func:`urdf_joint_frames` hands :class:`~.scene.UrdfPoser` the
  URDF helper's joint frames, which it turns itself (one quaternion product a joint)
  instead of ``ViserUrdf.update_cfg`` (1.4–3 ms a call).
* **icon preload** — :func:`preload_icons` reads the panel's icons from viser's zip
  file before the first client, who would otherwise wait for it.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import logging
import re
import threading
import typing
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

try:  # private modules: checked, not assumed
    from viser import _messages as viser_messages
    from viser.infra import _messages as viser_infra
except ImportError:  # another viser: the serializer and the direct orientation are off
    viser_messages = viser_infra = None  # type: ignore[assignment]
_SetOrientation = getattr(viser_messages, "SetOrientationMessage", None)

log = logging.getLogger("afe_lab.server")

#: the viser versions the fast paths are tested with (pyproject.toml pins the same)
TESTED_VISER = ">=1.1.1,<1.2"
#: the installed viser, from the package's metadata
VISER_VERSION = importlib.metadata.version("viser")
#: the message classes the lab sends every frame, which get the fast serializer
SERIALIZED_MESSAGES = ("GuiUpdateMessage", "SceneNodeUpdateMessage",
                       "SetOrientationMessage", "SetPositionMessage")


def version_tuple(version: str) -> tuple[int, ...]:
    """The leading numeric components of a version string (``"1.2.0rc1"`` → (1, 2, 0))."""
    parts = []
    for piece in version.split("."):
        digits = re.match(r"\d+", piece)
        if digits is None:
            break
        parts.append(int(digits.group()))
        if digits.end() != len(piece):
            break
    return tuple(parts)


def in_tested_range(version: str = VISER_VERSION) -> bool:
    """Whether ``version`` lies in :data:`TESTED_VISER` (``>=low,<high``)."""
    low, high = (version_tuple(p.lstrip("<>=")) for p in TESTED_VISER.split(","))
    return low <= version_tuple(version) < high


def websocket_subprotocol() -> str:
    """The websocket subprotocol a client of this viser announces (``viser-v<version>``)."""
    return f"viser-v{VISER_VERSION}"


_warned: set[str] = set()
_warned_lock = threading.Lock()


def _fall_back(path: str) -> None:
    """A fast path met a handle it does not know at run time: say so once."""
    with _warned_lock:
        if path in _warned:
            return
        _warned.add(path)
    log.warning("fast path off: %s (viser %s, tested %s): viser's public path is used",
                path, VISER_VERSION, TESTED_VISER)


# ---------------------------------------------------------------- serializer

_install_lock = threading.Lock()
_installed: dict[str, Any] = {}  # class name -> viser's original method


class _Unsupported(Exception):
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
    raise _Unsupported


def _string(v: Any, buffers: list[memoryview] | None) -> Any:
    if type(v) is not str:
        raise _Unsupported
    return v


def _float_tuple(length: int) -> Converter:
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


def _converter(hint: Any) -> Converter | None:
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
                 fields: list[tuple[str, Converter]]) -> Callable[..., dict[str, Any]]:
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


def install_fast_serializer() -> list[str]:
    """Give the per-frame message classes (:data:`SERIALIZED_MESSAGES`) the fast
    serializer (idempotent); returns the names of the classes that have it.  A class
    whose fields or hints are not the expected ones keeps viser's method."""
    with _install_lock:
        if _installed or viser_messages is None or viser_infra is None:
            return sorted(_installed)
        for cls_name in SERIALIZED_MESSAGES:
            cls = getattr(viser_messages, cls_name, None)
            if cls is None:
                continue
            try:
                hints = viser_infra.get_type_hints_cached(cls)
                names = list(viser_infra.wire_field_names(cls))
                original = cls.as_serializable_dict
            except (AttributeError, NameError, TypeError):  # another viser
                continue
            converters = [(f, _converter(hints.get(f))) for f in names]
            fields = [(f, c) for f, c in converters if c is not None]
            if not names or len(fields) != len(names):
                continue  # a field the fast serializer does not know
            cls.as_serializable_dict = _fast_method(cls, original, fields)
            _installed[cls_name] = original
        return sorted(_installed)


def original_serializer(cls_name: str) -> Callable[..., dict[str, Any]] | None:
    """viser's own method for a class :func:`install_fast_serializer` changed (tests)."""
    return _installed.get(cls_name)


# ---------------------------------------------------------- direct assignment

#: handle classes and props the lab assigns every frame (uPlot data, arrows, trails)
ASSIGNED_PROPS = (("GuiUplotHandle", "data"), ("ArrowsHandle", "points"),
                  ("LineSegmentsHandle", "points"))


def assign(handle: Any, name: str, value: Any) -> None:
    """``handle.<name> = value`` without viser's type casting; ``value`` must be fresh
    (not aliased with a buffer the caller mutates later) and of the declared type."""
    impl = handle.__dict__.get("_impl")
    queue = getattr(handle, "_queue_update", None)
    props = getattr(impl, "props", None)
    if impl is None or queue is None or props is None or not hasattr(props, name):
        _fall_back("direct property assignment")
        setattr(handle, name, value)
        return
    if impl.removed:
        raise RuntimeError(f"Cannot assign to {name!r} on a removed {type(handle).__name__}.")
    setattr(props, name, value)
    queue(name, value)


def set_orientation(handle: Any, wxyz: tuple[float, float, float, float]) -> None:
    """``handle.wxyz = wxyz`` for a scene node, without viser's cast and its numpy
    ``allclose`` against the current value: the caller sends only orientations that
    changed.  Falls back to the public setter."""
    impl = handle.__dict__.get("_impl")
    current = getattr(impl, "wxyz", None)
    queue = getattr(getattr(impl, "api", None), "_queue_scene_message", None)
    if _SetOrientation is None or queue is None or current is None:
        _fall_back("direct orientation")
        handle.wxyz = wxyz
        return
    if len(wxyz) != 4:  # let viser's setter refuse it
        handle.wxyz = wxyz
        return
    current[:] = wxyz
    queue(_SetOrientation(impl.name, wxyz))


def _state_fields(module: str, state: str) -> set[str]:
    cls = getattr(getattr(viser, module, None), state, None)
    return {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) \
        else set()


def direct_assignment_available() -> bool:
    """Whether :func:`assign` will take its fast path for the lab's handle classes (the
    handles' ``_impl`` state carries ``props`` and ``removed``, ``_queue_update`` exists)."""
    gui = _state_fields("_gui_handles", "_GuiHandleState")
    scene = _state_fields("_scene_handles", "_SceneNodeHandleState")
    if not {"props", "removed"} <= gui or not {"props", "removed"} <= scene:
        return False
    for cls_name, prop in ASSIGNED_PROPS:
        cls = getattr(viser, cls_name, None)
        if cls is None or not callable(getattr(cls, "_queue_update", None)) \
                or prop not in getattr(cls, "__dataclass_fields__", {}):
            return False
    return True


def direct_orientation_available() -> bool:
    """Whether :func:`set_orientation` will take its fast path."""
    scene = _state_fields("_scene_handles", "_SceneNodeHandleState")
    return (_SetOrientation is not None
            and {"name", "api", "wxyz"} <= scene
            and callable(getattr(getattr(viser, "SceneApi", None), "_queue_scene_message",
                                 None)))


# --------------------------------------------------------------- URDF frames


def urdf_joint_frames(urdf: Any) -> list[tuple[Any, Any]] | None:
    """The (yourdfpy joint, viser frame handle) pairs of a :class:`viser.extras.ViserUrdf`,
    in the order ``update_cfg`` poses them; None when the helper is not laid out as
    expected (the caller then uses ``update_cfg``)."""
    joints = urdf.__dict__.get("_joint_map_values")
    frames = urdf.__dict__.get("_joint_frames")
    if not isinstance(joints, list) or not isinstance(frames, list) \
            or not joints or len(joints) != len(frames):
        _fall_back("URDF frame updates")
        return None
    return list(zip(joints, frames, strict=True))


def urdf_frames_available(server: Any, urdf: Any) -> bool:
    """Whether :func:`urdf_joint_frames` works for a parsed yourdfpy ``urdf``: a
    throwaway helper is built on ``server`` (no client sees it) and removed."""
    from viser.extras import ViserUrdf

    root = server.scene.add_frame("/afe-lab-probe", show_axes=False)
    try:
        helper = ViserUrdf(server, urdf, root_node_name="/afe-lab-probe/robot")
        joints = helper.__dict__.get("_joint_map_values")
        frames = helper.__dict__.get("_joint_frames")
        return isinstance(joints, list) and isinstance(frames, list) and \
            bool(joints) and len(joints) == len(frames)
    finally:
        root.remove()


# --------------------------------------------------------------------- icons


def icon_svg(icon: str) -> str | None:
    """The SVG viser sends for ``icon`` (read once from its zip file, then cached by
    viser); None when viser's icon reader is not the expected one."""
    try:
        from viser._icons import svg_from_icon
    except ImportError:
        return None
    return svg_from_icon(icon)


def preload_icons(icons: Iterable[str]) -> bool:
    """Read ``icons`` into viser's cache now, so that the first client does not wait
    for the zip file; False (nothing preloaded) on another viser."""
    try:
        return all(icon_svg(icon) is not None for icon in icons)
    except (OSError, KeyError, ValueError, AssertionError):  # another viser's layout
        return False


# -------------------------------------------------------------------- report


@dataclass(frozen=True)
class FastPaths:
    """Which fast paths this process uses (each one off means viser's public path).

    Attributes:
        viser_version: The installed viser.
        serializer: Message classes with the fast serializer.
        direct_assignment: uPlot data, arrows and trails stored and queued directly.
        direct_orientation: Joint orientations queued directly.
        urdf_frames: The URDF poser turns the helper's joint frames itself.
        icon_preload: The panel's icons were read before the first client.
    """

    viser_version: str
    serializer: tuple[str, ...]
    direct_assignment: bool
    direct_orientation: bool
    urdf_frames: bool
    icon_preload: bool

    def active(self) -> list[str]:
        on = [f"serializer ({', '.join(self.serializer)})"] if self.serializer else []
        for flag, label in self._flags():
            if flag:
                on.append(label)
        return on

    def off(self) -> list[str]:
        """One line per fast path that is off (and one if viser is not the tested one)."""
        lines = []
        if not in_tested_range(self.viser_version):
            lines.append(f"viser {self.viser_version} is outside the tested range "
                         f"{TESTED_VISER}: fast paths whose internals differ are off")
        missing = [c for c in SERIALIZED_MESSAGES if c not in self.serializer]
        if missing:
            lines.append(f"fast path off: serializer for {', '.join(missing)} (viser "
                         f"{self.viser_version}): viser's own serializer is used")
        for flag, label in self._flags():
            if not flag:
                lines.append(f"fast path off: {label} (viser {self.viser_version}): "
                             "viser's public path is used")
        return lines

    def _flags(self) -> list[tuple[bool, str]]:
        return [(self.direct_assignment, "direct property assignment"),
                (self.direct_orientation, "direct orientation"),
                (self.urdf_frames, "URDF frame updates"),
                (self.icon_preload, "icon preload")]


def probe_fast_paths(server: Any, urdf: Any, icons: Iterable[str]) -> FastPaths:
    """Install the serializer, preload ``icons``, and check every other fast path (the
    URDF one on a parsed yourdfpy ``urdf``, built on ``server`` and removed)."""
    return FastPaths(
        viser_version=VISER_VERSION,
        serializer=tuple(install_fast_serializer()),
        direct_assignment=direct_assignment_available(),
        direct_orientation=direct_orientation_available(),
        urdf_frames=urdf_frames_available(server, urdf),
        icon_preload=preload_icons(icons),
    )


def log_fast_paths(paths: FastPaths) -> None:
    """One info line with the active fast paths; one warning per path that is off."""
    active = paths.active()
    log.info("viser %s, fast paths: %s", paths.viser_version,
             ", ".join(active) if active else "none")
    for line in paths.off():
        log.warning("%s", line)
