"""The lab server without a browser: sessions, the stepping loop, exports, life cycle.

Real time is checked against the wall clock with a tolerance that a loaded CI machine
keeps (the bench measures the tight numbers).  Clients are raw websocket clients that
speak viser's protocol (``afe_lab.server.bench.student``).
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import math
import re
import socket
import threading
import time
import warnings
import weakref

import numpy as np
import pytest

from afe_lab import Simulation
from afe_lab.server import export
from afe_lab.server.condition import condition_html, gain_condition
from afe_lab.server.controls import build_controls
from afe_lab.server.plots import plot_arrays, plot_specs
from afe_lab.server.session import LabSession, recent_rows
from afe_lab.server.stepper import Stepper
from waiting import wait_until

PAPER_SYMBOLS = ("Λ", "K_V", "K_p", "Γ_φ", "Γ_F", "Γ_Ξ", "K_F", "K_e")


@pytest.fixture(scope="module", autouse=True)
def warm() -> None:
    """Compile (or load) the step once, outside any timed test."""
    for lesson in ("paper-sim1", "paper-phantom"):
        Simulation(lesson, {"sim.duration": 0.05}).run()


@pytest.fixture
def running():
    """A session on a stepping loop; yields (session, stepper)."""
    session = LabSession("paper-sim1")
    stepper = Stepper(tick=0.01, workers=1)
    stepper.add(session)
    stepper.start()
    try:
        yield session, stepper
    finally:
        stepper.stop()


# ------------------------------------------------------------------ controls


def test_controls_carry_the_papers_symbols_and_k_e_is_logarithmic() -> None:
    sim = Simulation("paper-sim1")
    cs = build_controls(sim, ["phantom", "scara"])
    labels = " | ".join(cs.labels())
    for symbol in PAPER_SYMBOLS:
        assert symbol in labels, f"no control labelled {symbol!r}: {labels}"
    k_e = cs.by_name()["environment.stiffness:log"]
    assert k_e.kind == "log_slider" and (k_e.min, k_e.max) == (2.0, 5.0)
    assert k_e.to_value(2.0) == pytest.approx(100.0) and k_e.to_value(5.0) == pytest.approx(1e5)
    assert k_e.to_value(9.0) == pytest.approx(1e5)  # clamped to the range, never 1e9
    box = cs.by_name()["environment.stiffness"]
    assert box.kind == "number" and box.pair == k_e.name
    # every gain starts at the lesson's value, in readable display units
    for c in cs.controls:
        if c.target[0] == "key" and c.target[1].startswith("gains."):
            assert c.to_value(c.initial) == pytest.approx(sim.scenario.get(c.target[1]))
            assert 0.1 <= max(c.initial, c.step) < 1000
    with pytest.raises(ValueError):
        cs.by_name()["gains.K_F"].to_value(float("nan"))


def test_controls_follow_the_robot() -> None:
    sim = Simulation("paper-phantom")
    names = build_controls(sim).by_name()
    assert "signals.force.y:offset" in names  # the PHANToM regulates force along y
    assert {f"initial.phi_hat.phi{k}" for k in (1, 2, 3, 4)} <= set(names)
    assert "φ̂4" in names["initial.phi_hat.phi4"].label


def test_plot_specs_and_arrays() -> None:
    session = LabSession("paper-sim1")
    session.sim.step(3000)
    titles = [p.title for p in plot_specs(session.sim)]
    assert len(titles) == 5
    assert any("Force" in t for t in titles) and any("wall" in t for t in titles)
    assert any("Ξ̂" in t for t in titles) and any("Parameter" in t for t in titles)
    frame = session.frame()
    for spec in plot_specs(session.sim):
        arrays = plot_arrays(spec, frame, frame.wall)
        assert len(arrays) == len(spec.series) + 1
        assert len({len(a) for a in arrays}) == 1
        assert 2 <= len(arrays[0]) <= session.points + 2
        assert np.all(np.diff(arrays[0]) > 0)  # time runs forward
    assert frame.rows[-1, frame.columns["t"]] == pytest.approx(session.sim.trace.last()["t"])


def test_recent_rows_is_aligned_and_matches_the_trace() -> None:
    sim = Simulation("paper-sim1", {"sim.duration": 1e5}, ring_capacity=500)
    sim.step(1234)  # the ring has wrapped
    rows = recent_rows(sim.trace, 300, 7)
    full = sim.trace.array()[-300:]
    assert np.array_equal(rows[-1], full[-1])
    t = rows[:, 0]
    steps = np.round(t / sim.dt).astype(int)
    assert np.all(steps[:-1] % 7 == 0)  # aligned to the global row count
    assert np.isin(np.round(t, 9), np.round(full[:, 0], 9)).all()


def test_gain_condition_indicator() -> None:
    sim = Simulation("paper-sim1")
    rows = gain_condition(sim)
    assert rows[0]["axis"] == "x" and not rows[0]["satisfied"]
    assert "not satisfied" in condition_html(rows)
    sim.apply({"gains.K_p": 1e7})
    assert gain_condition(sim)[0]["satisfied"]
    assert "✓ satisfied" in condition_html(gain_condition(sim))


# ------------------------------------------------------------------ sessions


def test_a_session_keeps_real_time(running) -> None:
    session, _ = running
    assert wait_until(lambda: session.sim.t > 0.05, 10.0)
    wall0, t0 = time.monotonic(), session.sim.t
    time.sleep(1.5)
    wall1, t1 = time.monotonic(), session.sim.t
    rate = (t1 - t0) / (wall1 - wall0)
    assert 0.9 <= rate <= 1.05, f"simulated {t1 - t0:.3f} s in {wall1 - wall0:.3f} s"
    assert session.slips == 0
    session.set_speed(2.0)
    time.sleep(0.2)
    wall0, t0 = time.monotonic(), session.sim.t
    time.sleep(1.0)
    rate = (session.sim.t - t0) / (time.monotonic() - wall0)
    assert 1.8 <= rate <= 2.1
    session.set_speed(100.0)
    assert session.speed == 4.0  # clamped to 0.1×–4×
    session.set_playing(False)
    time.sleep(0.05)
    t_paused = session.sim.t
    time.sleep(0.3)
    assert session.sim.t == t_paused


def test_every_tick_moves_the_pose_and_every_other_tick_the_plot_window() -> None:
    """The scene is drawn at 30 Hz from the stepper's frames: a 20 ms tick must give a
    frame with the new pose every time (50 Hz), while the plot window, the costlier
    part, is read every other tick (25 Hz, above the plots' 22 Hz)."""
    now = [0.0]
    session = LabSession("paper-sim1", clock=lambda: now[0])
    session.advance()
    times, windows = [], []
    for k in range(1, 11):
        now[0] = 0.02 * k
        assert session.advance() == 20
        frame = session.latest_frame()
        times.append(frame.t)
        windows.append(id(frame.rows))
        newest = recent_rows(session.sim.trace, 1, 1)[-1]
        assert np.array_equal(frame.last, newest)
        assert np.array_equal(frame.q, session.sim.x[: session.sim.n])
    assert np.allclose(np.diff(times), 0.02)
    assert len(set(windows)) == 5


def test_a_gain_change_applies_mid_run_without_a_reset(running) -> None:
    session, _ = running
    assert wait_until(lambda: session.sim.t > 0.3)
    resets = session.resets
    t_before = session.sim.t
    session.request({"gains.K_F": 8e-3})
    assert wait_until(lambda: session.sim.scenario.get("gains.K_F") == 8e-3)
    assert float(session.sim.gains["K_F"][0]) == 8e-3
    assert session.sim.t >= t_before  # the state was kept
    assert session.resets == resets
    assert wait_until(lambda: session.sim.t > t_before + 0.2)
    assert session.sim.state.status == "running"


def test_a_bad_value_is_refused_with_its_key_and_range(running) -> None:
    session, _ = running
    session.request({"gains.K_F": -1.0})
    events: list = []
    assert wait_until(lambda: events.extend(session.take_events()) or events)
    assert events[0].kind == "error"
    assert "gains.K_F" in events[0].body and ">= 0" in events[0].body
    assert session.sim.scenario.get("gains.K_F") == 4e-3
    assert session.sim.state.status == "running"


def test_a_slider_storm_is_coalesced(running) -> None:
    session, _ = running
    assert wait_until(lambda: session.sim.t > 0.05)
    applied = session.applied
    for k in range(2000):
        session.request({"gains.K_p": 100.0 + k * 0.01})
    assert wait_until(lambda: session.sim.scenario.get("gains.K_p") == pytest.approx(119.99))
    assert session.applied - applied <= 5, "every message reached sim.apply"
    assert session.sim.state.status == "running"


def test_two_changes_to_one_signal_both_survive(running) -> None:
    session, _ = running
    session.request_signal("signals.force.x", "amplitude", 8.0)
    session.request_signal("signals.force.x", "omega", 4.0)
    assert wait_until(lambda: session.sim.scenario.get("signals.force.x")["omega"] == 4.0)
    spec = session.sim.scenario.get("signals.force.x")
    assert spec["amplitude"] == 8.0 and spec["offset"] == 10.0 and spec["type"] == "sine"
    session.request_signal("signals.force.x", "type", "step")
    assert wait_until(lambda: session.sim.scenario.get("signals.force.x")["type"] == "step")


def test_divergence_stops_keeps_the_last_good_state_and_offers_reset(running) -> None:
    session, _ = running
    assert wait_until(lambda: session.sim.t > 0.2)
    session.request({"gains.K_V": 2000.0})
    assert wait_until(lambda: session.sim.state.status == "diverged", 15.0)
    events = [e for e in session.take_events() if e.kind == "diverged"]
    assert len(events) == 1
    body = events[0].body
    assert "diverged" in body and "t =" in body and "Reset" in body
    assert session.sim.state.cause in body
    assert not session.playing
    frame = session.frame()
    assert frame.status == "diverged" and np.isfinite(frame.rows).all()
    assert np.isfinite(frame.q).all()
    t_stop = session.sim.t
    time.sleep(0.1)
    assert session.sim.t == t_stop  # stopped
    session.request({"gains.K_V": 150.0})
    session.request_reset()
    session.set_playing(True)
    assert wait_until(lambda: session.sim.state.status == "running" and session.sim.t > 0.05)
    assert session.sim.t < t_stop


def test_an_internal_error_stops_only_that_session() -> None:
    good, bad = LabSession("paper-sim1"), LabSession("paper-sim1")
    stepper = Stepper(tick=0.01)
    stepper.add(good)
    stepper.add(bad)

    def boom(*_a, **_k):
        raise RuntimeError("boom")

    bad.sim.step = boom  # type: ignore[method-assign]
    stepper.start()
    try:
        assert wait_until(lambda: good.sim.t > 0.3)
        assert not bad.playing and stepper.running
        assert any(e.kind == "error" for e in bad.take_events())
    finally:
        stepper.stop()


def test_export_and_upload_round_trip() -> None:
    session = LabSession("paper-sim1")
    session.sim.apply({"gains.K_F": 6e-3})
    session.sim.step(500)
    name, data = export.csv_file(session)
    assert name.endswith(".csv")
    header = data.decode().splitlines()[0].split(",")
    assert header == export.csv_columns(session.sim)
    assert header[:5] == ["t", "x", "x_des", "f_x", "f_x_hat"]
    assert len(data.decode().splitlines()) == 501
    name, toml = export.toml_file(session)
    assert name.endswith(".toml")
    text = toml.decode()
    assert "K_F = 0.006" in text and "duration = 20.0" in text  # the lesson's end time
    scenario = export.scenario_from_upload("mine.toml", toml)
    other = LabSession("paper-sim1")
    other.replace_scenario(scenario)
    other.advance()
    assert other.sim.scenario.get("gains.K_F") == 6e-3
    assert other.values == 1
    with pytest.raises(Exception, match="malformed"):
        export.scenario_from_upload("bad.toml", b"gains = [")
    with pytest.raises(Exception, match=r"gains\.K_F"):
        export.scenario_from_upload("bad.toml", b"[gains]\nK_F = -2\n")


def test_html_report_is_standalone() -> None:
    session = LabSession("paper-sim1")
    session.sim.step(300)
    name, data = export.html_file(session)
    html = data.decode()
    assert name.endswith(".html") and "<html" in html
    assert not re.search(r"<script[^>]*\ssrc=", html), "the report loads a script"
    assert "Plotly.newPlot" in html
    assert len(data) > 1_000_000  # plotly.js is inlined


# ------------------------------------------------------------------- server


def _client(url: str, seconds: float, out: dict, share: bool = False) -> threading.Thread:
    from afe_lab.server.bench import student

    th = threading.Thread(target=lambda: asyncio.run(student(url, seconds, out, share)),
                          daemon=True)
    th.start()
    return th


@pytest.fixture(scope="module")
def lab():
    from afe_lab.server.app import start_server

    server = start_server(port=0, verbose=False)
    yield server
    server.stop()


def test_server_serves_frees_on_disconnect_and_refuses_share_tunnels(lab, caplog) -> None:
    url = f"ws://127.0.0.1:{lab.port}"
    assert lab.url == f"http://127.0.0.1:{lab.port}"
    out: dict = {}
    logger = logging.getLogger("afe_lab.server")
    logger.addHandler(caplog.handler)
    th = _client(url, 3.0, out, share=True)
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
    from afe_lab.server.app import install_warning_filter
    from afe_lab.server.bench import student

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
    th = _client(f"ws://127.0.0.1:{lab.port}", 6.0, out)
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
    th = _client(f"ws://127.0.0.1:{lab.port}", 4.0, out)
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
        async with websockets.connect(url, subprotocols=sub) as ws:
            await ws.send(_camera_message())
            assert await asyncio.to_thread(wait_until, lambda: lab.views and all(
                v.frames for v in lab.views), 20.0)
            view = lab.views[0]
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

    from afe_lab.server.app import install_warning_filter

    with warnings.catch_warnings():
        install_warning_filter()  # as the server does (pytest resets the filters)
        asyncio.run(attack())
    assert wait_until(lambda: not lab.sessions, 10.0)
    assert lab.stepper.running and lab.publisher.thread.is_alive()
    out: dict = {}
    _client(f"ws://127.0.0.1:{lab.port}", 3.0, out).join(20.0)
    assert out["plot_updates"] > 0  # still serving
    err = capfd.readouterr()
    assert "Traceback" not in err.err + err.out


def _wire(message, serialize, buffers):
    out = serialize(message, buffers)
    return out, [bytes(b) for b in buffers or []]


def test_the_fast_wire_serializer_builds_what_viser_builds() -> None:
    """The lab's serializer for its per-frame messages must give viser's dict and binary
    buffers exactly, on its own path and on the fallback to viser's."""
    from viser import _messages as msgs

    from afe_lab.server import _fastwire

    assert _fastwire.install() == ["GuiUpdateMessage", "SceneNodeUpdateMessage",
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
        original = _fastwire.original_serializer(type(m).__name__)
        for prefilled in (None, [], [memoryview(b"xy")]):
            a = _wire(m, type(m).as_serializable_dict, None if prefilled is None
                      else list(prefilled))
            b = _wire(m, original, None if prefilled is None else list(prefilled))
            assert a == b, (m, a, b)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.mark.parametrize("robot", ["scara", "phantom"])
def test_the_fast_poser_matches_viser_urdf_update_cfg(robot: str) -> None:
    """UrdfPoser turns the joint frames itself (a quaternion product per joint); the
    frames must end where ViserUrdf.update_cfg (yourdfpy's forward kinematics) puts
    them, including the PHANToM's coupled URDF joints."""
    import viser
    from viser.extras import ViserUrdf

    from afe_lab.model.robot import RobotModel, load_robot
    from afe_lab.server.scene import UrdfPoser

    definition = load_robot(robot)
    model = RobotModel(definition)
    server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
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


def test_port_taken_uses_the_next_free_one() -> None:
    from afe_lab.server.app import start_server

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
    from afe_lab.server.app import start_server

    before = {t.name for t in threading.enumerate()}
    server = start_server(port=0)
    port = server.port
    out = capsys.readouterr().out
    assert f"http://127.0.0.1:{port}" in out and "WARNING" not in out
    server.stop()
    server.stop()  # idempotent
    assert wait_until(lambda: not {t.name for t in threading.enumerate()
                                   if t.name.startswith("afe-lab")} - before, 5.0)
    with socket.socket() as probe:
        assert probe.connect_ex(("127.0.0.1", port)) != 0, "the port is still open"


def test_network_banner_warns(capsys) -> None:
    from afe_lab.server.app import LabServer

    lab = LabServer(host="0.0.0.0", port=0)
    lab.viser = type("V", (), {"get_port": lambda self: 8080})()  # banner only
    lab.scenario = lab._initial_scenario()
    lab._banner(1)
    out = capsys.readouterr().out
    assert "reachable from the network" in out and "http://localhost:8080" in out


def test_a_bad_lesson_is_refused_before_serving() -> None:
    from afe_lab import ConfigError
    from afe_lab.server.app import start_server

    with pytest.raises(ConfigError, match="unknown scenario"):
        start_server("no-such-lesson", port=0, verbose=False)


def test_shared_mode_has_one_session_for_everyone() -> None:
    from afe_lab.server.app import start_server

    server = start_server(port=0, shared=True, verbose=False)
    try:
        outs = [{}, {}]
        threads = [_client(f"ws://127.0.0.1:{server.port}", 2.0, o) for o in outs]
        assert wait_until(lambda: len(server.sessions) == 2, 20.0)
        a, b = server.sessions.values()
        assert a is b is server.shared_session
        for th in threads:
            th.join(10.0)
        assert all(o["plot_updates"] > 0 for o in outs)
        assert not math.isnan(server.shared_session.sim.t)
    finally:
        server.stop()


# ------------------------------------------------------- several processes


def test_several_lab_processes_share_one_url_and_stop_cleanly() -> None:
    """afe-lab serve on a multi-core machine: a front on the lab's port redirects every
    page load to the lab process with the fewest students; each student's websocket
    then reaches that process; stopping ends every process."""
    import urllib.request

    from afe_lab.server.multi import MultiLab

    multi = MultiLab(port=0, processes=2).start()
    procs = [w.process for w in multi.workers]
    try:
        assert len(set(multi.ports)) == 2 and multi.port not in multi.ports

        class NoRedirect(urllib.request.HTTPRedirectHandler):
            def redirect_request(self, *args, **kwargs):
                return None

        opener = urllib.request.build_opener(NoRedirect)
        with pytest.raises(urllib.error.HTTPError) as info:
            opener.open(f"{multi.url}/?lesson=x")
        assert info.value.code == 302
        location = info.value.headers["Location"]
        assert re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?lesson=x", location)
        assert int(location.split(":")[2].split("/")[0]) in multi.ports
        # a page load follows the redirect to a lab that serves viser's client
        with urllib.request.urlopen(multi.url) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        outs: list[dict] = [{}, {}]
        threads = [_client(multi.url, 8.0, o) for o in outs]
        assert wait_until(lambda: sorted(multi.client_counts()) == [1, 1], 30.0), \
            multi.client_counts()  # one student in each process
        for th in threads:
            th.join(15.0)
        assert all(o.get("plot_updates", 0) > 0 for o in outs), outs
        assert wait_until(lambda: multi.client_counts() == [0, 0], 15.0)
        # a lab process that dies gets no more students; the other one takes them
        multi.workers[0].process.kill()
        multi.workers[0].process.join(10.0)
        for _ in range(2):
            with pytest.raises(urllib.error.HTTPError) as info:
                opener.open(multi.url)
            assert info.value.headers["Location"] == f"http://127.0.0.1:{multi.ports[1]}/"
    finally:
        multi.stop()
    assert not any(p.is_alive() for p in procs)
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", multi.port), 1.0):
        pass


def test_serve_refuses_processes_that_make_no_sense() -> None:
    from afe_lab.errors import ConfigError
    from afe_lab.server.app import serve

    with pytest.raises(ConfigError, match="processes"):
        serve(processes=0)
    with pytest.raises(ConfigError, match="--shared"):
        serve(shared=True, processes=2)
