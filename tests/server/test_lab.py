"""One lab server (:mod:`afe_lab.server.lab`) with headless clients: it serves, frees a
session when its client leaves, refuses share tunnels and malformed messages, switches
robot and lesson, and starts and stops cleanly."""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import math
import socket
import threading
import time
import warnings
import weakref

import pytest

from lab_clients import client_thread
from waiting import wait_until


@pytest.fixture(scope="module")
def lab():
    from afe_lab.server.lab import start_server

    server = start_server(port=0, verbose=False)
    yield server
    server.stop()


def test_server_serves_frees_on_disconnect_and_refuses_share_tunnels(lab, caplog) -> None:
    url = f"ws://127.0.0.1:{lab.port}"
    assert lab.url == f"http://127.0.0.1:{lab.port}"
    out: dict = {}
    logger = logging.getLogger("afe_lab.server")
    logger.addHandler(caplog.handler)
    th = client_thread(url, 3.0, out, share=True)
    sessions = lab.wait_for_sessions(1, timeout=20.0)
    session = next(iter(sessions.values()))
    ref = weakref.ref(session)
    assert wait_until(lambda s=session: s.sim.t > 0.2)
    assert wait_until(lambda: lab.share_requests_refused == 1)
    assert lab.viser._share_tunnel is None
    logger.removeHandler(caplog.handler)
    assert "refused a request to open a public share tunnel" in caplog.text
    th.join(10.0)
    assert out["plot_updates"] > 0
    assert wait_until(lambda: not lab.sessions, 5.0), "the session outlived its client"
    assert session.closed
    assert session not in lab.stepper.sessions
    del session, sessions
    assert wait_until(lambda: (gc.collect() or True) and ref() is None, 5.0), \
        "the session was freed from the lab but something still holds it"


def test_connect_and_leave_at_once_leaves_nothing(lab, capfd) -> None:
    from afe_lab.server.bench import student
    from afe_lab.server.console import install_warning_filter

    async def flash(n: int) -> None:
        outs = [{} for _ in range(n)]
        await asyncio.gather(*(student(f"ws://127.0.0.1:{lab.port}", 0.001, o, False)
                               for o in outs), return_exceptions=True)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        install_warning_filter()  # what the server installs at start (pytest resets it)
        asyncio.run(flash(5))
        time.sleep(1.5)
        assert wait_until(lambda: not lab.sessions, 5.0)
        assert wait_until(lambda: not lab._clients, 5.0)
    assert not lab.views
    assert not [str(w.message) for w in caught]
    err = capfd.readouterr()
    assert "Traceback" not in err.err + err.out
    assert "Warning" not in err.err


def test_switching_robot_rebuilds_the_view(lab) -> None:
    out: dict = {}
    th = client_thread(f"ws://127.0.0.1:{lab.port}", 6.0, out)
    session = next(iter(lab.wait_for_sessions(1, timeout=20.0).values()))
    view = next(v for v in lab.views if v.session is session)
    errors = lab.publisher.errors
    lab.switch_robot(session, "phantom")
    assert wait_until(lambda: session.sim.definition.name == "phantom", 10.0)
    def rebuilt() -> bool:
        with view.lock:  # not in the middle of a rebuild
            return view.layout == session.layout and view.scene is not None and \
                len(view.scene.poser.items) == 6  # the PHANToM's 5 URDF joints + tool

    assert wait_until(rebuilt, 15.0), (view.closed, lab.publisher.errors)
    assert wait_until(lambda: session.sim.t > 0.2, 10.0)
    with view.lock:
        assert any("Force along y" in p.title for p in view.plots.specs)
    assert lab.lesson_of(session) == "paper-phantom"
    lab.switch_lesson(session, "paper-sim1")
    assert wait_until(lambda: session.sim.definition.name == "scara", 10.0)

    def back() -> bool:
        with view.lock:
            return view.layout == session.layout and view.scene is not None

    assert wait_until(back, 15.0)
    assert lab.publisher.errors == errors
    th.join(10.0)


def test_the_lesson_text_and_its_presets_are_in_the_lab(lab) -> None:
    from afe_lab.course.catalog import load_lesson

    # the module's lab may still hold the last test's client: wait for it to leave
    assert wait_until(lambda: not lab.sessions, 15.0)
    out: dict = {}
    th = client_thread(f"ws://127.0.0.1:{lab.port}", 4.0, out)
    session = next(iter(lab.wait_for_sessions(1, timeout=20.0).values()))
    view = next(v for v in lab.views if v.session is session)
    lesson = load_lesson(lab.lesson_of(session))

    def built() -> bool:
        with view.lock:
            return view.panel is not None

    assert wait_until(built, 15.0)
    with view.lock:
        panel = view.panel
        assert panel is not None
        texts = [h.content for h in panel.handles if hasattr(h, "content")
                 and isinstance(h.content, str)]
        labels = [getattr(h, "label", "") for h in panel.handles]
    assert any(lesson.html in t for t in texts), "the lesson text is not shown"
    assert sum("afe-task" in t for t in texts) == len(lesson.tasks)
    assert not any("$" in t for t in texts if "afe-task" in t), "raw LaTeX in a task title"
    presets = lesson.presets
    assert sum(str(lb).startswith("Load task") for lb in labels) == len(presets)
    task = presets[0]
    key, value = next(iter(task.preset.items()))
    panel._load_preset(lesson, task)
    assert wait_until(lambda: session.sim.scenario.get(key) == value, 10.0)
    th.join(10.0)


def test_malformed_client_messages_cannot_hurt_the_server(lab, capfd) -> None:
    import msgspec
    import viser
    import websockets

    from afe_lab.server.bench import _camera_message

    url = f"ws://127.0.0.1:{lab.port}"
    sub = [f"viser-v{viser.__version__}"]

    async def attack() -> None:
        earlier = list(lab.views)  # a previous test's tab may still be closing

        def mine() -> list:
            return [v for v in lab.views if all(v is not e for e in earlier) and v.frames]

        async with websockets.connect(url, subprotocols=sub) as ws:
            await ws.send(_camera_message())
            assert await asyncio.to_thread(wait_until, lambda: bool(mine()), 20.0)
            view = mine()[0]
            uuids = [h._impl.uuid for h in view.panel.handles if hasattr(h, "_impl")]
            for u in uuids:
                for value in ("abc", 1e308, float("nan"), None, [1, 2], {"a": 1}, True):
                    await ws.send(msgspec.msgpack.encode(
                        {"type": "GuiUpdateMessage", "uuid": u, "updates": {"value": value}}))
            await ws.send(msgspec.msgpack.encode({"type": "NoSuchMessage"}))
            await asyncio.sleep(1.0)
        for junk in (b"\x00junk", msgspec.msgpack.encode({"type": "GuiUpdateMessage"})):
            with contextlib.suppress(Exception):
                async with websockets.connect(url, subprotocols=sub) as ws:
                    await ws.send(_camera_message())
                    await ws.send(junk)
                    await asyncio.sleep(0.5)

    from afe_lab.server.console import install_warning_filter

    with warnings.catch_warnings():
        install_warning_filter()  # as the server does (pytest resets the filters)
        asyncio.run(attack())
    assert wait_until(lambda: not lab.sessions, 10.0)
    assert lab.stepper.running and lab.publisher.thread.is_alive()
    out: dict = {}
    client_thread(f"ws://127.0.0.1:{lab.port}", 3.0, out).join(20.0)
    assert out["plot_updates"] > 0  # still serving
    err = capfd.readouterr()
    assert "Traceback" not in err.err + err.out


def test_port_taken_uses_the_next_free_one() -> None:
    from afe_lab.server.lab import start_server

    blocker = socket.socket()
    blocker.bind(("127.0.0.1", 0))
    blocker.listen(1)
    taken = blocker.getsockname()[1]
    try:
        server = start_server(port=taken, verbose=False)
        try:
            assert server.port != taken and server.port > taken
        finally:
            server.stop()
    finally:
        blocker.close()


def test_server_starts_and_stops_cleanly(capsys) -> None:
    from afe_lab.server.lab import start_server

    before = {t.name for t in threading.enumerate()}
    server = start_server(port=0)
    port = server.port
    out = capsys.readouterr().out
    assert f"http://127.0.0.1:{port}" in out and "WARNING" not in out
    # the fast paths were checked at start-up (tests/server/test_viser_compat.py: all on)
    assert server.fast_paths is not None and server.fast_paths.viser_version
    server.stop()
    server.stop()  # idempotent
    assert wait_until(lambda: not {t.name for t in threading.enumerate()
                                   if t.name.startswith("afe-lab")} - before, 5.0)
    with socket.socket() as probe:
        assert probe.connect_ex(("127.0.0.1", port)) != 0, "the port is still open"


def test_network_banner_warns(capsys) -> None:
    from afe_lab.server.lab import LabServer

    lab = LabServer(host="0.0.0.0", port=0)
    lab.viser = type("V", (), {"get_port": lambda self: 8080})()  # banner only
    lab.scenario = lab._initial_scenario()
    lab._banner(1)
    out = capsys.readouterr().out
    assert "reachable from the network" in out and "http://localhost:8080" in out


def test_a_bad_lesson_is_refused_before_serving() -> None:
    from afe_lab import ConfigError
    from afe_lab.server.lab import start_server

    with pytest.raises(ConfigError, match="unknown scenario"):
        start_server("no-such-lesson", port=0, verbose=False)


def test_shared_mode_has_one_session_for_everyone() -> None:
    from afe_lab.server.lab import start_server

    server = start_server(port=0, shared=True, verbose=False)
    try:
        outs = [{}, {}]
        threads = [client_thread(f"ws://127.0.0.1:{server.port}", 2.0, o) for o in outs]
        assert wait_until(lambda: len(server.sessions) == 2, 20.0)
        a, b = server.sessions.values()
        assert a is b is server.shared_session
        for th in threads:
            th.join(10.0)
        assert all(o["plot_updates"] > 0 for o in outs)
        assert not math.isnan(server.shared_session.sim.t)
    finally:
        server.stop()


def test_a_closed_tab_is_freed_without_the_collector(lab) -> None:
    """With gc.freeze (as the lab runs) and the cyclic collector off, a closed tab's
    session and its simulation are freed by reference counting alone within seconds —
    also after its view was rebuilt (another robot, an upload), which used to leave the
    old panel in a reference cycle with the session."""
    from afe_lab.server import export

    assert wait_until(lambda: not lab.sessions, 15.0)
    out: dict = {}
    th = client_thread(f"ws://127.0.0.1:{lab.port}", 5.0, out)
    session = next(iter(lab.wait_for_sessions(1, timeout=20.0).values()))
    view = next(v for v in lab.views if v.session is session)
    lab.switch_robot(session, "phantom")
    assert wait_until(lambda v=view, s=session: v.layout == s.layout and v.panel is not None,
                      15.0)
    session.replace_scenario(export.scenario_from_upload(
        "mine.toml", session.scenario_toml().encode()))
    assert wait_until(lambda v=view, s=session: v.values == s.values and v.panel is not None
                      and s.values >= 1, 15.0)
    refs = [weakref.ref(session), weakref.ref(session.sim), weakref.ref(view)]
    del session, view
    gc.disable()
    try:
        th.join(15.0)
        assert wait_until(lambda: all(r() is None for r in refs), 5.0), \
            [type(r()).__name__ for r in refs if r() is not None]
    finally:
        gc.enable()
