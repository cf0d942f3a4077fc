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
* **scripts** — :func:`run_javascript` sends a tab code in viser's
  ``RunJavascriptMessage`` (as viser sends plotly.js) for the live charts
  (:mod:`.live_charts`), with a redundancy key that is the same each time it is asked
  (viser's, a fresh uuid per call, left every sent message in the buffer's index).

And the gate, which is not optional (no fallback: a lab that cannot check who connects
does not start, :class:`GateUnavailable`):

* **handshake** — viser serves its page and its websocket from one
  ``websockets.asyncio.server.serve(..., process_request=…)`` call, which it resolves at
  call time; :func:`gated_viser` wraps it while a ViserServer starts, so that every HTTP
  request and every websocket upgrade meets :meth:`~.access.AccessPolicy.decide` (through
  the lab's ``check``) before viser's own ``process_request``, and caps the size of an
  incoming message (``max_size``) and the frames queued (``max_queue``).  The decision of
  an accepted websocket stays with its connection (:func:`connection_decision`).  Nothing
  runs per message.
* **wake-ups** — viser's message buffer raises its ``asyncio.Event`` straight from the
  thread that queues a message (a stepping, publishing or connecting thread), besides
  asking the event loop to do it (``call_soon_threadsafe``); ``asyncio.Event.set`` walks
  the event's waiters, which the loop's thread changes meanwhile, so under load a
  queued message raised ``RuntimeError: deque mutated during iteration`` in our thread
  (seen once opening a student's lab with 60 students).  :func:`install_loop_safe_wakeup`
  makes that event raise only its flag off the loop's thread; the loop's own call wakes
  the waiters, as before.  :class:`WakeBatch` lets the publisher end its tabs' atomic
  blocks without waking the loop and wake it once per pass for all of them (one socket
  write and GIL hand-over instead of one per tab).
* **messages** — :func:`install_message_guards` wraps viser's handlers of a GUI update
  (a client may set a widget's ``value`` only, and only where the lab's guard lets it)
  and of an upload's start and parts (refused on the declared size before any byte is
  buffered; a part beyond the declared size drops the transfer).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import threading
import weakref
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import viser
import websockets.asyncio.server as ws_server
from websockets.http11 import Request as WsRequest

from .access import Decision, MessageGuard, Request
from .fast_paths import (
    SERIALIZED_MESSAGES,
    TESTED_VISER,
    VISER_VERSION,
    FastPaths,
    in_tested_range,
    log_fast_paths,
    version_tuple,
    websocket_subprotocol,
)
from .handshake import answer, request_of
from .wire_values import Converter, Unsupported, converter

__all__ = [  # the report's names are re-exported: callers and tests use one module
    "SERIALIZED_MESSAGES", "TESTED_VISER", "VISER_VERSION", "FastPaths", "GateUnavailable",
    "LoopSafeEvent", "WakeBatch", "assign", "connection_decision", "gated_viser", "in_tested_range",
    "install_fast_serializer", "install_loop_safe_wakeup", "install_message_guards",
    "log_fast_paths", "probe_fast_paths", "run_javascript", "scripts_available",
    "set_orientation", "urdf_joint_frames", "version_tuple",
    "websocket_subprotocol",
]

try:  # private modules: checked, not assumed
    from viser import _messages as viser_messages
    from viser.infra import _async_message_buffer as _async_buffer
    from viser.infra import _messages as viser_infra
except ImportError:  # another viser: the serializer and the direct orientation are off
    viser_messages = viser_infra = _async_buffer = None  # type: ignore[assignment]
_SetOrientation = getattr(viser_messages, "SetOrientationMessage", None)

log = logging.getLogger("afe_lab.server")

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


def _fast_method(cls: type, original: Callable[..., dict[str, Any]],
                 fields: list[tuple[str, Converter]]) -> Callable[..., dict[str, Any]]:
    name = cls.__name__

    def as_serializable_dict(self: Any, binary_buffers: list[memoryview] | None = None
                             ) -> dict[str, Any]:
        start = None if binary_buffers is None else len(binary_buffers)
        try:
            out = {f: convert(getattr(self, f), binary_buffers) for f, convert in fields}
        except Unsupported:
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
            converters = [(f, converter(hints.get(f))) for f in names]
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


# ---------------------------------------------------------------------- gate


class GateUnavailable(RuntimeError):
    """This viser does not start its server the way the gate expects."""


#: the decision of every accepted websocket, by its connection (gone with it)
_decisions: weakref.WeakKeyDictionary[Any, Decision] = weakref.WeakKeyDictionary()
_serve_lock = threading.Lock()
def _gated(viser_handler: Callable[..., Any] | None,
           check: Callable[[Request], Decision]) -> Callable[..., Any]:
    def process_request(connection: Any, request: Any) -> Any:
        req = request_of(connection, request)
        decision = check(req)
        if not decision.allowed:
            return answer(decision)
        if req.websocket:
            _decisions[connection] = decision
            return None
        if viser_handler is None:
            return connection.respond(404, "Not Found\n")
        response = viser_handler(connection, WsRequest(decision.path, request.headers))
        if response is not None:
            for name, value in decision.headers.items():
                response.headers[name] = value
        return response

    return process_request


class LoopSafeEvent(asyncio.Event):
    """An ``asyncio.Event`` that may be set from any thread: off its event loop's thread
    ``set`` raises the flag only (``wait`` then returns at once), and the waiters are
    woken by the ``call_soon_threadsafe(event.set)`` the caller also makes (viser's
    message buffer does, after every message or atomic block)."""

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        self._value = True  # type: ignore[attr-defined]
        if running is not None and running is self._loop:  # type: ignore[attr-defined]
            # wake the waiters even if another thread raised the flag already (which
            # asyncio.Event.set would take for "nothing to do")
            for waiter in self._waiters:  # type: ignore[attr-defined]
                if not waiter.done():
                    waiter.set_result(True)


def _set_all(events: list[asyncio.Event]) -> None:
    for event in events:
        event.set()


class WakeBatch:
    """Atomic blocks of several tabs whose wake-ups of viser's loop go as one
    (:meth:`wake`): one ``call_soon_threadsafe`` (a socket write, a GIL hand-over) per
    publishing pass instead of one per tab; a buffer not as expected: viser's atomic."""

    def __init__(self) -> None:
        self._buffers: list[Any] = []

    @contextlib.contextmanager
    def atomic(self, target: Any) -> Iterator[None]:
        interface = getattr(getattr(target, "gui", None), "_websock_interface", None)
        buffer = getattr(interface, "get_message_buffer", lambda: None)()
        if not all(hasattr(buffer, a) for a in ("atomic_start", "atomic_counter",
                                                "buffer_lock", "event_loop", "message_event")):
            with target.atomic():
                yield
            return
        buffer.atomic_start()
        try:
            yield
        finally:
            with buffer.buffer_lock:
                buffer.atomic_counter -= 1
                if buffer.atomic_counter == 0:
                    self._buffers.append(buffer)

    def wake(self) -> None:
        """Wake viser's loop for every tab whose block ended since the last wake."""
        by_loop: dict[Any, list[asyncio.Event]] = {}
        for buffer in self._buffers:
            by_loop.setdefault(buffer.event_loop, []).append(buffer.message_event)
        self._buffers = []
        for loop, events in by_loop.items():
            with contextlib.suppress(RuntimeError):  # the loop closed (teardown)
                loop.call_soon_threadsafe(_set_all, events)


def install_loop_safe_wakeup() -> bool:
    """Give every viser message buffer made from now on a :class:`LoopSafeEvent` for its
    ``message_event``; True when viser's buffer is the expected one (else nothing)."""
    buffer_cls = getattr(_async_buffer, "AsyncMessageBuffer", None)
    if buffer_cls is None:
        _fall_back("loop-safe wake-up")
        return False
    if getattr(buffer_cls.__init__, "_afe_loop_safe", False):
        return True
    original = buffer_cls.__init__

    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        event = getattr(self, "message_event", None)
        if type(event) is asyncio.Event and not event.is_set():
            self.message_event = LoopSafeEvent()

    __init__._afe_loop_safe = True  # type: ignore[attr-defined]
    buffer_cls.__init__ = __init__
    return True


@contextlib.contextmanager
def gated_viser(check: Callable[[Request], Decision], message_bytes: int,
                max_queue: int = 8) -> Iterator[None]:
    """Construct a ViserServer inside this block: its HTTP and websocket handshakes meet
    ``check`` first, and a client's message is at most ``message_bytes``.  Raises
    :class:`GateUnavailable` if viser did not start its server through the wrapped call."""
    install_message_guards()
    install_loop_safe_wakeup()
    with _serve_lock:
        original = ws_server.serve
        used = []

        def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
            used.append(True)
            kwargs.update(max_size=message_bytes, max_queue=max_queue)
            return original(handler, *args, process_request=_gated(process_request, check),
                            **kwargs)

        ws_server.serve = serve  # type: ignore[misc, assignment]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[misc]
        if not used:
            raise GateUnavailable(f"viser {VISER_VERSION} did not start its server through "
                                  "websockets.asyncio.server.serve: the lab cannot check "
                                  f"who connects (tested: viser {TESTED_VISER})")


def connection_decision(server: Any, client_id: int) -> Decision | None:
    """The handshake's decision (role, page, peer) of a connected client, or None."""
    live = getattr(getattr(server, "_websock_server", None), "_live_connections", {})
    connection = live.get(client_id)
    return None if connection is None else _decisions.get(connection)


_guards_installed: list[bool] = []


def _guard_of(api: Any) -> tuple[MessageGuard | None, bool]:
    owner = getattr(api, "_owner", None)
    server = owner if isinstance(owner, viser.ViserServer) else \
        getattr(owner, "_viser_server", None)
    return getattr(server, "afe_guard", None), owner is server


def install_message_guards() -> None:
    """Wrap viser's GuiApi handlers of GUI updates and uploads (idempotent).  Only servers
    with an ``afe_guard`` are guarded; the wrappers are installed before any GuiApi
    exists (they are bound when a GuiApi registers its handlers)."""
    with _install_lock:
        if _guards_installed:
            return
        from viser._gui_api import GuiApi
        from viser._messages import FileTransferPartAck

        on_updates = GuiApi._handle_gui_updates
        on_start = GuiApi._handle_file_transfer_start
        on_part = GuiApi._handle_file_transfer_part

        async def handle_gui_updates(self: Any, client_id: Any, message: Any) -> None:
            guard, server_scope = _guard_of(self)
            if guard is not None and (any(k != "value" for k in message.updates)
                                      or not guard.may_update(client_id, server_scope)):
                return  # a widget's other props are the server's; a watcher drives nothing
            await on_updates(self, client_id, message)

        def handle_transfer_start(self: Any, client_id: Any, message: Any) -> None:
            if message.source_component_uuid not in self._gui_input_handle_from_uuid:
                return  # another scope's widget (viser ignores it too)
            guard, _ = _guard_of(self)
            if guard is not None:
                mine = [t for t in self._current_file_upload_states.values()
                        if t["client_id"] == client_id]
                reason = guard.upload_refusal(client_id, int(message.size_bytes),
                                              int(message.part_count), len(mine))
                if reason is not None:
                    # ends the browser's progress bar: none of the parts is kept
                    self._websock_interface.queue_message(FileTransferPartAck(
                        source_component_uuid=message.source_component_uuid,
                        transfer_uuid=message.transfer_uuid,
                        transferred_bytes=int(message.size_bytes),
                        total_bytes=int(message.size_bytes)))
                    guard.upload_refused(client_id, str(message.filename), reason)
                    return
            on_start(self, client_id, message)

        def handle_transfer_part(self: Any, client_id: Any, message: Any) -> None:
            guard, _ = _guard_of(self)
            state = self._current_file_upload_states.get(message.transfer_uuid)
            if guard is not None and state is not None:
                if state["client_id"] != client_id:
                    return
                if state["transferred_bytes"] + len(message.content) > state["total_bytes"]:
                    self._current_file_upload_states.pop(message.transfer_uuid, None)
                    guard.upload_refused(client_id, state["filename"],
                                         "the browser sent more than the file's size")
                    return
            on_part(self, client_id, message)

        GuiApi._handle_gui_updates = handle_gui_updates  # type: ignore[method-assign]
        GuiApi._handle_file_transfer_start = handle_transfer_start  # type: ignore[method-assign]
        GuiApi._handle_file_transfer_part = handle_transfer_part  # type: ignore[method-assign]
        _guards_installed.append(True)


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


# -------------------------------------------------------------------- scripts


def _script_class() -> type | None:
    """viser's ``RunJavascriptMessage`` with a stable redundancy key and its wire dict
    built directly (None when that message is not the expected one)."""
    base = getattr(viser_messages, "RunJavascriptMessage", None)
    if base is None or not in_tested_range() or not dataclasses.is_dataclass(base) or \
            [f.name for f in dataclasses.fields(base)] != ["source"]:
        return None

    @dataclasses.dataclass
    class _LabScript(base):  # type: ignore[misc, valid-type]  # "_": not one a client sends
        def redundancy_key(self) -> str:  # unique while queued, the same when asked again
            return f"afe-lab-script-{id(self)}"

        def as_serializable_dict(self, binary_buffers: Any = None) -> dict[str, Any]:
            return {"source": str(self.source), "type": "RunJavascriptMessage"}

    return _LabScript


_LabScript = _script_class()


def scripts_available() -> bool:
    """Whether :func:`run_javascript` can send a tab a script (the live charts)."""
    return _LabScript is not None


def run_javascript(target: Any, source: str) -> None:
    """Run ``source`` (the lab's own code and numbers) in the tab of ``target`` (a
    ``ClientHandle``), after what was queued before it."""
    if _LabScript is None:
        raise RuntimeError(f"viser {VISER_VERSION}: no RunJavascriptMessage as expected")
    target.gui._websock_interface.queue_message(_LabScript(source=source))


# -------------------------------------------------------------------- report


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
        scripts=scripts_available(),
    )
