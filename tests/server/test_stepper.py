"""The stepping loop: one session's failure stays that session's."""

from __future__ import annotations

from afe_lab.server.session import LabSession
from afe_lab.server.stepper import Stepper
from session_lock import lock_held
from waiting import wait_until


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


def test_a_reader_holding_one_session_does_not_hold_up_the_others() -> None:
    """A thread that holds a session's lock (the checks copying its trace) makes the
    stepping loop pass that session by, not wait: the others keep real time, and the
    held one catches up on its owed time once it is free."""
    import time

    held, free = LabSession("paper-sim1"), LabSession("paper-sim1")
    stepper = Stepper(tick=0.01)
    stepper.add(held)  # first in the pass: a wait here would delay the other
    stepper.add(free)
    stepper.start()
    try:
        assert wait_until(lambda: held.sim.t > 0.05 and free.sim.t > 0.05)
        with lock_held(held):
            t_held, t_free, start = held.sim.t, free.sim.t, time.monotonic()
            time.sleep(0.5)
            assert held.sim.t == t_held  # not stepped while its reader holds it
            assert free.sim.t - t_free > 0.3  # the other one kept (roughly) real time
            assert held.lock_skips > 10
        # the owed time is stepped (at most 50 ms of it per pass): it catches up
        assert wait_until(lambda: held.sim.t >= t_held + (time.monotonic() - start) - 0.1)
    finally:
        stepper.stop()
