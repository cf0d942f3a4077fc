"""The stepping loop: one session's failure stays that session's."""

from __future__ import annotations

from afe_lab.server.session import LabSession
from afe_lab.server.stepper import Stepper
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
