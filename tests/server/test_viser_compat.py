"""The one seam to viser's private internals (:mod:`afe_lab.server._viser_compat`): for
the installed viser, every fast path is on and gives what viser's public path gives.

On a viser outside the tested range (``TESTED_VISER``, the pin in pyproject.toml) the
fast-path tests skip, naming that version: its internals may differ, and the lab then
falls back to viser's public paths, which these tests do not cover.
"""

from __future__ import annotations

import logging
import tomllib
from pathlib import Path

import numpy as np
import pytest
import viser

from afe_lab.server import _viser_compat as compat
from afe_lab.server.gui import PANEL_ICONS
from lab_clients import free_port

ROOT = Path(__file__).resolve().parents[2]  # the repository

needs_tested_viser = pytest.mark.skipif(
    not compat.in_tested_range(),
    reason=f"viser {compat.VISER_VERSION} is outside the tested range "
           f"{compat.TESTED_VISER}: the fast paths are not checked on it")


@pytest.fixture(scope="module")
def server():
    """A bare viser server (no lab) to build handles on."""
    s = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield s
    s.stop()


@pytest.fixture
def seam_log(caplog):
    """The seam's log lines (the lab's logger does not propagate once set up)."""
    logger = logging.getLogger("afe_lab.server")
    level, propagate = logger.level, logger.propagate
    logger.addHandler(caplog.handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False  # each record once, through caplog's own handler
    try:
        yield caplog
    finally:
        logger.removeHandler(caplog.handler)
        logger.setLevel(level)
        logger.propagate = propagate


# ------------------------------------------------------------ the pinned range


def test_the_tested_range_is_the_pinned_one() -> None:
    pins = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    viser_pin = next(p for p in pins if p.startswith("viser"))
    assert viser_pin.replace(" ", "") == "viser" + compat.TESTED_VISER


def test_the_range_check_reads_versions_as_numbers() -> None:
    assert compat.in_tested_range("1.1.1") and compat.in_tested_range("1.1.10")
    assert compat.in_tested_range("1.1.2.post1")
    assert not compat.in_tested_range("1.1.0") and not compat.in_tested_range("1.2.0")
    assert not compat.in_tested_range("1.2.0rc1") and not compat.in_tested_range("0.2.23")
    assert compat.version_tuple("1.10.0rc2") == (1, 10, 0)
    assert viser.__version__ == compat.VISER_VERSION


def test_the_websocket_subprotocol_is_viser_s() -> None:
    assert compat.websocket_subprotocol() == f"viser-v{viser.__version__}"


def test_a_path_that_is_off_says_so_in_one_line_each(seam_log) -> None:
    paths = compat.FastPaths(viser_version="1.3.0", serializer=("GuiUpdateMessage",),
                             direct_assignment=False, direct_orientation=True,
                             urdf_frames=False, icon_preload=True, scripts=False)
    compat.log_fast_paths(paths)
    infos = [r.getMessage() for r in seam_log.records if r.levelno == logging.INFO]
    warns = [r.getMessage() for r in seam_log.records if r.levelno == logging.WARNING]
    assert len(infos) == 1 and "viser 1.3.0" in infos[0]
    assert "serializer (GuiUpdateMessage)" in infos[0] and "icon preload" in infos[0]
    assert len(warns) == 5, warns
    assert "outside the tested range" in warns[0] and compat.TESTED_VISER in warns[0]
    assert "SceneNodeUpdateMessage, SetOrientationMessage, SetPositionMessage" in warns[1]
    assert any("direct property assignment" in w for w in warns)
    assert any("URDF frame updates" in w for w in warns)
    assert any("live charts" in w for w in warns)
    assert all("\n" not in w for w in warns)


def test_the_public_fallbacks_work_and_warn_once(seam_log) -> None:
    class Plain:  # not a viser handle: no internals to reach
        pass

    compat._warned.discard("direct property assignment")
    h = Plain()
    compat.assign(h, "data", 3)
    compat.assign(h, "data", 4)
    assert h.data == 4
    assert compat.urdf_joint_frames(Plain()) is None
    warns = [r.getMessage() for r in seam_log.records if r.levelno == logging.WARNING]
    assert sum("direct property assignment" in w for w in warns) == 1, warns
    assert any("URDF frame updates" in w for w in warns)


# ---------------------------------------------------------------- fast paths


@needs_tested_viser
def test_every_fast_path_is_on_for_the_installed_viser(server, seam_log) -> None:
    from afe_lab.model.robot import load_robot
    from afe_lab.server.scene import parsed_urdf

    urdf = parsed_urdf(load_robot("phantom").urdf_path)
    paths = compat.probe_fast_paths(server, urdf, PANEL_ICONS)
    assert paths.serializer == compat.SERIALIZED_MESSAGES
    assert paths.direct_assignment and paths.direct_orientation
    assert paths.urdf_frames and paths.icon_preload and paths.scripts
    assert paths.off() == []
    compat.log_fast_paths(paths)
    assert not [r for r in seam_log.records if r.levelno >= logging.WARNING]
    assert f"viser {compat.VISER_VERSION}, fast paths: serializer (" in seam_log.text


def _wire(message, serialize, buffers):
    out = serialize(message, buffers)
    return out, [bytes(b) for b in buffers or []]


@needs_tested_viser
def test_the_fast_wire_serializer_builds_what_viser_builds() -> None:
    """The lab's serializer for its per-frame messages must give viser's dict and binary
    buffers exactly, on its own path and on the fallback to viser's."""
    from viser import _messages as msgs

    assert compat.install_fast_serializer() == ["GuiUpdateMessage", "SceneNodeUpdateMessage",
                                                "SetOrientationMessage", "SetPositionMessage"]
    grid = np.arange(24.0).reshape(4, 6)
    cases = [
        msgs.SetOrientationMessage("/lab/robot/j1", (0.5, 0.5, -0.5, 0.5)),
        msgs.SetOrientationMessage("/lab/robot/j1", (1, 0, 0, 0)),  # ints become floats
        msgs.SetOrientationMessage("/lab/robot/j1", tuple(np.array([1.0, 0, 0, 0]))),  # np
        msgs.SetPositionMessage("/lab/wall", (0.8, 0.0, 0.05)),
        msgs.GuiUpdateMessage("u-1", {"data": (np.linspace(0, 1, 5), np.ones(5))}),
        msgs.GuiUpdateMessage("u-2", {"data": (grid[:, ::2], grid[1])}),  # non-contiguous
        msgs.GuiUpdateMessage("u-3", {"content": "<b>t</b>", "visible": True, "n": 3,
                                      "x": None, "nested": {"a": [1.5, (2, "s")]}}),
        msgs.GuiUpdateMessage("u-4", {"value": np.float64(2.5)}),  # viser's own path
        msgs.SceneNodeUpdateMessage("/lab/arrows", {
            "points": np.zeros((3, 2, 3), np.float32),
            "colors": np.full((3, 2, 3), 7, np.uint8)}),
    ]
    for m in cases:
        original = compat.original_serializer(type(m).__name__)
        for prefilled in (None, [], [memoryview(b"xy")]):
            a = _wire(m, type(m).as_serializable_dict, None if prefilled is None
                      else list(prefilled))
            b = _wire(m, original, None if prefilled is None else list(prefilled))
            assert a == b, (m, a, b)


@needs_tested_viser
@pytest.mark.parametrize("robot", ["scara", "phantom"])
def test_the_fast_poser_matches_viser_urdf_update_cfg(robot: str) -> None:
    """UrdfPoser turns the joint frames itself (a quaternion product per joint); the
    frames must end where ViserUrdf.update_cfg (yourdfpy's forward kinematics) puts
    them, including the PHANToM's coupled URDF joints."""
    from viser.extras import ViserUrdf

    from afe_lab.model.robot import RobotModel, load_robot
    from afe_lab.server.scene import UrdfPoser

    definition = load_robot(robot)
    model = RobotModel(definition)
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        fast = ViserUrdf(server, definition.urdf_path, root_node_name="/fast")
        slow = ViserUrdf(server, definition.urdf_path, root_node_name="/slow")
        poser = UrdfPoser(fast, model.urdf_joint_names, model.coupling)
        assert poser.fast
        rng = np.random.default_rng(3)
        for _ in range(5):
            q = model.home + rng.uniform(-0.5, 0.5, model.n)
            poser.pose(q)
            slow.update_cfg(model.coupling @ q)
            for a, b in zip(fast._joint_frames, slow._joint_frames, strict=True):
                wa, wb = np.asarray(a.wxyz), np.asarray(b.wxyz)
                assert min(np.abs(wa - wb).max(), np.abs(wa + wb).max()) < 1e-9
                assert np.allclose(a.position, b.position, atol=1e-12)
    finally:
        server.stop()


def _recorded(handle):
    """Record what ``handle`` queues instead of sending it."""
    queued = []
    handle._queue_update = lambda name, value: queued.append((name, value))
    return queued


def _same(a, b) -> bool:
    if isinstance(a, tuple | list):
        return type(a) is type(b) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    return a == b


@needs_tested_viser
def test_direct_assignment_stores_and_queues_what_viser_s_setter_does(server) -> None:
    """``assign`` (no cast) against ``handle.<prop> = value`` (viser's cast), for each
    handle kind the lab assigns every frame: same stored prop, same queued update."""
    t = np.linspace(0.0, 1.0, 5)
    names = iter(range(1000))  # one scene node each (a same name replaces the node)

    def uplot():
        return server.gui.add_uplot(data=(t, t), series=({"label": "t"}, {"label": "y"}))

    def arrows():
        return server.scene.add_arrows(f"/compat/arrows{next(names)}", points=np.zeros((3, 2, 3)),
                                       colors=(255, 0, 0))

    def trail():
        return server.scene.add_line_segments(f"/compat/trail{next(names)}",
                                              points=np.zeros((2, 2, 3)), colors=(0, 0, 255))

    rng = np.random.default_rng(5)
    cases = [(uplot, "data", lambda: (t.copy(), rng.normal(size=5))),
             (arrows, "points", lambda: rng.normal(size=(3, 2, 3)).astype(np.float32)),
             (trail, "points", lambda: rng.normal(size=(7, 2, 3)).astype(np.float32))]
    for make, prop, fresh in cases:
        fast, public = make(), make()
        assert any(isinstance(fast, getattr(viser, c)) for c, _ in compat.ASSIGNED_PROPS)
        fast_queue, public_queue = _recorded(fast), _recorded(public)
        for _ in range(3):
            value = fresh()
            compat.assign(fast, prop, value)
            setattr(public, prop, value.copy() if isinstance(value, np.ndarray) else value)
            assert _same(getattr(fast, prop), getattr(public, prop)), prop
        assert len(fast_queue) == len(public_queue) == 3
        for a, b in zip(fast_queue, public_queue, strict=True):
            assert a[0] == b[0] == prop and _same(a[1], b[1]), (a, b)
        fast.remove()
        public.remove()
        with pytest.raises(RuntimeError, match="removed"):
            compat.assign(fast, prop, fresh())
        with pytest.raises(RuntimeError, match="removed"):
            setattr(public, prop, fresh())


@needs_tested_viser
def test_direct_orientation_sends_what_viser_s_setter_sends(server) -> None:
    """``set_orientation`` against ``handle.wxyz = …``: same stored orientation, same
    message, same wire dict."""
    from viser import _messages as msgs

    fast = server.scene.add_frame("/compat/fast", show_axes=False)
    public = server.scene.add_frame("/compat/public", show_axes=False)
    sent = []
    api = server.scene
    original = api._queue_scene_message
    api._queue_scene_message = sent.append
    try:
        for wxyz in ((0.5, 0.5, -0.5, 0.5), (0.0, 1.0, 0.0, 0.0), (0.6, 0.0, 0.8, 0.0)):
            compat.set_orientation(fast, wxyz)
            public.wxyz = wxyz
            assert np.array_equal(fast.wxyz, public.wxyz)
    finally:
        api._queue_scene_message = original
    assert len(sent) == 6
    for a, b in zip(sent[0::2], sent[1::2], strict=True):
        assert type(a) is type(b) is msgs.SetOrientationMessage
        assert a.name == "/compat/fast" and b.name == "/compat/public"
        assert a.wxyz == b.wxyz
        da, db = a.as_serializable_dict(), b.as_serializable_dict()
        assert {**da, "name": ""} == {**db, "name": ""}
    fast.remove()
    public.remove()


@needs_tested_viser
def test_icon_preload_fills_the_cache_viser_reads(server) -> None:
    from viser._icons import svg_from_icon

    assert compat.preload_icons(PANEL_ICONS)
    hits = svg_from_icon.cache_info().hits
    for icon in PANEL_ICONS:
        button = server.gui.add_button(f"compat {icon}", icon=icon)
        svg = compat.icon_svg(icon)
        assert svg is not None and svg.lstrip().startswith("<svg")
        assert button._impl.props._icon_html == svg  # what viser sends for the button
        button.remove()
    assert svg_from_icon.cache_info().hits >= hits + 2 * len(PANEL_ICONS)  # no zip read


# ------------------------------------------------------------ loop-safe wake-ups

def _set_from_a_thread_while_the_loop_waits(event_cls: type, seconds: float = 1.5) -> list[str]:
    """What viser's buffer does: a thread sets the event (and asks the loop to) while
    the loop's tasks wait on it and clear it.  The RuntimeErrors the thread met."""
    import asyncio
    import sys
    import threading

    errors: list[str] = []
    stop = threading.Event()

    async def main() -> None:
        event = event_cls()
        loop = asyncio.get_running_loop()

        def setter() -> None:
            while not stop.is_set():
                try:
                    event.set()
                    loop.call_soon_threadsafe(event.set)
                except RuntimeError as exc:  # "deque mutated during iteration"
                    errors.append(repr(exc))

        async def waiter() -> None:
            while not stop.is_set():
                await event.wait()
                event.clear()

        tasks = [asyncio.create_task(waiter()) for _ in range(50)]
        thread = threading.Thread(target=setter)
        thread.start()
        await asyncio.sleep(seconds)
        stop.set()
        thread.join()
        for task in tasks:
            task.cancel()

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as possible: find the race
    try:
        asyncio.run(main())
    finally:
        sys.setswitchinterval(interval)
    return errors


def test_a_loop_safe_event_can_be_set_from_any_thread() -> None:
    assert _set_from_a_thread_while_the_loop_waits(compat.LoopSafeEvent) == []


def test_a_loop_safe_event_set_off_the_loop_is_seen_by_the_next_wait() -> None:
    import asyncio
    import threading

    async def main() -> bool:
        event = compat.LoopSafeEvent()
        threading.Thread(target=event.set).start()
        await asyncio.sleep(0.05)
        assert event.is_set()
        await asyncio.wait_for(event.wait(), 1.0)  # returns at once
        event.clear()
        assert not event.is_set()
        asyncio.get_running_loop().call_soon(event.set)  # on the loop: wakes waiters
        await asyncio.wait_for(event.wait(), 1.0)
        return True

    assert asyncio.run(main())


@needs_tested_viser
def test_viser_s_message_buffers_get_the_loop_safe_event() -> None:
    assert compat.install_loop_safe_wakeup()
    assert compat.install_loop_safe_wakeup()  # once only
    import asyncio

    from viser.infra._async_message_buffer import AsyncMessageBuffer
    loop = asyncio.new_event_loop()
    try:
        buffer = AsyncMessageBuffer(loop, persistent_messages=True)
    finally:
        loop.close()
    assert type(buffer.message_event) is compat.LoopSafeEvent


def test_a_loop_safe_event_raised_off_the_loop_still_wakes_a_waiter() -> None:
    """The flag raised by another thread first, then the loop's own set: the task that
    was already waiting wakes (asyncio.Event.set would see the flag and do nothing)."""
    import asyncio
    import threading

    async def main() -> bool:
        event = compat.LoopSafeEvent()
        loop = asyncio.get_running_loop()
        waiting = asyncio.create_task(event.wait())
        await asyncio.sleep(0.01)  # the task waits

        def from_a_thread() -> None:
            event.set()
            loop.call_soon_threadsafe(event.set)

        threading.Thread(target=from_a_thread).start()
        await asyncio.wait_for(waiting, 1.0)
        return True

    assert asyncio.run(main())


def test_a_publishing_pass_wakes_viser_s_loop_once() -> None:
    """The publisher's views end their atomic blocks without waking viser's loop; the
    pass wakes it once for all of them, and every buffer's waiter is woken."""
    import asyncio
    from types import SimpleNamespace

    from viser.infra._async_message_buffer import AsyncMessageBuffer

    loop = asyncio.new_event_loop()
    try:
        calls: list[tuple] = []
        real = loop.call_soon_threadsafe
        loop.call_soon_threadsafe = lambda *a: calls.append(a) or real(*a)  # type: ignore
        buffers = [AsyncMessageBuffer(loop, persistent_messages=False) for _ in range(5)]
        tabs = [SimpleNamespace(gui=SimpleNamespace(_websock_interface=SimpleNamespace(
            get_message_buffer=lambda b=b: b))) for b in buffers]
        waiters = [loop.create_task(b.message_event.wait()) for b in buffers]
        loop.run_until_complete(asyncio.sleep(0))
        wakes = compat.WakeBatch()
        for tab, b in zip(tabs, buffers, strict=True):
            with wakes.atomic(tab):
                b.push(compat._LabScript(source="afeLabCharts.drop('x');"))
                assert b.atomic_counter == 1  # the window loop does not poll meanwhile
        with pytest.raises(ValueError), wakes.atomic(tabs[0]):
            raise ValueError("a view failed mid-frame")
        assert calls == [] and all(b.atomic_counter == 0 for b in buffers)
        wakes.wake()
        assert len(calls) == 1
        loop.run_until_complete(asyncio.wait(waiters, timeout=2.0))
        assert all(w.done() for w in waiters)
        wakes.wake()  # nothing ended since: no wake-up
        assert len(calls) == 1
    finally:
        loop.close()
