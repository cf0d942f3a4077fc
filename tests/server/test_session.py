"""A student's live session (:class:`~afe_lab.server.session.LabSession`) without a
browser: its trace window, its timing on a stepping loop, and how it takes changes.

Real time is checked against the wall clock with a tolerance that a loaded CI machine
keeps (the bench measures the tight numbers).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from afe_lab import Simulation
from afe_lab.server.session import LabSession, recent_rows
from afe_lab.server.stepper import Stepper
from session_lock import lock_held
from waiting import wait_until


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
    """A frame asked for after every 20 ms tick has the new pose every time, while the
    plot window, the costlier part, is read at most every other tick (25 Hz, above the
    plots' 22 Hz)."""
    now = [0.0]
    session = LabSession("paper-sim1", clock=lambda: now[0])
    session.advance()
    times, windows = [], []
    for k in range(1, 11):
        now[0] = 0.02 * k
        assert session.advance() == 20
        frame = session.latest_frame()
        times.append(frame.t)
        windows.append(frame.rows)  # kept: an id() of a freed array may be reused
        newest = recent_rows(session.sim.trace, 1, 1)[-1]
        assert np.array_equal(frame.last, newest)
        assert np.array_equal(frame.q, session.sim.x[: session.sim.n])
    assert np.allclose(np.diff(times), 0.02)
    assert len({id(w) for w in windows}) == 5  # a window every other tick


def test_frames_are_made_when_asked_for_and_a_read_never_waits() -> None:
    """The stepper makes no frame that nobody reads (it ticks 50 times a second, the
    publisher asks 22), and a read while a step holds the session returns the frame it
    had instead of waiting."""
    now = [0.0]
    session = LabSession("paper-sim1", clock=lambda: now[0])
    session.advance()
    now[0] = 0.02
    session.advance()  # "ready" becomes "running": a new status is a frame at once
    first = session.latest_frame()
    made = []
    make = session._make_frame
    session._make_frame = lambda *a: made.append(1) or make(*a)  # type: ignore[method-assign]
    for k in range(2, 11):
        now[0] = 0.02 * k
        assert session.advance() == 20
    assert made == []  # nine ticks, no reader: no frame
    assert session.latest_frame().t == pytest.approx(0.2)
    assert len(made) == 1
    now[0] = 0.22
    session.advance()
    with lock_held(session):
        t0 = time.monotonic()
        frame = session.latest_frame()
        assert time.monotonic() - t0 < 0.1
        assert frame.t == pytest.approx(0.2)  # the last one made: the step is not seen yet
    assert session.latest_frame().t == pytest.approx(0.22)
    assert first.t == pytest.approx(0.02)


def test_a_reader_that_may_wait_gets_the_frame_of_the_step_in_progress() -> None:
    """``latest_frame(wait_s)``: a step holding the session a moment (here 20 ms) is
    waited for and the frame of now made; without a wait the last frame comes back and
    ``frame_behind`` says the session is ahead of it (the publisher draws such a view
    again at the end of its pass, waiting)."""
    now = [0.0]
    session = LabSession("paper-sim1", clock=lambda: now[0])
    session.advance()
    now[0] = 0.02
    session.advance()
    assert session.latest_frame().t == pytest.approx(0.02)
    assert not session.frame_behind
    now[0] = 0.04
    assert session.advance() == 20
    assert session.frame_behind
    held, go = threading.Event(), threading.Event()

    def step_a_while() -> None:
        with session.lock:
            held.set()
            go.wait(5.0)
            time.sleep(0.02)

    stepping = threading.Thread(target=step_a_while, daemon=True)
    stepping.start()
    assert held.wait(5.0)
    assert session.latest_frame().t == pytest.approx(0.02)  # no wait: the last frame
    assert session.frame_behind
    go.set()
    t0 = time.monotonic()
    frame = session.latest_frame(wait_s=5.0)
    assert frame.t == pytest.approx(0.04) and not session.frame_behind
    assert time.monotonic() - t0 < 4.0
    stepping.join(5.0)


def test_a_pass_draws_the_views_whose_session_was_stepping_after_the_others() -> None:
    from afe_lab.server.view import LATE_FRAME_WAIT_S, Publisher

    calls: list[tuple[str, float]] = []

    class View:
        closed = False

        def __init__(self, name: str, stepping: bool) -> None:
            self.name, self.stepping = name, stepping

        def publish(self, wakes: object, wait_s: float = 0.0) -> bool:
            calls.append((self.name, wait_s))
            return self.stepping and wait_s == 0.0  # "ask me again later in the pass"

    publisher = Publisher(22.0)
    for name, stepping in (("a", True), ("b", False), ("c", True)):
        publisher.add(View(name, stepping))  # type: ignore[arg-type]
    publisher._publish_all()
    assert calls == [("a", 0.0), ("b", 0.0), ("c", 0.0),
                     ("a", LATE_FRAME_WAIT_S), ("c", LATE_FRAME_WAIT_S)]
    assert publisher.errors == 0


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
