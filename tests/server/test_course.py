"""The course layer in the lab without a browser: the lesson's checks evaluated live on
the run so far (and, at the lesson's end, equal to ``afe-lab run``'s)."""

from __future__ import annotations

import pytest

from afe_lab import Simulation
from afe_lab.analysis.summary import summarize
from afe_lab.course.catalog import load_lesson
from afe_lab.server.course_progress import LessonProgress, progress_for
from afe_lab.server.session import LabSession

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")

LESSON = "virtual-spring"


def _step_to(session: LabSession, t: float) -> None:
    sim = session.sim
    sim.step(max(int(round((t - sim.t) / sim.dt)), 0))


def test_live_checks_follow_the_run_and_end_as_the_cli_run() -> None:
    lesson = load_lesson(LESSON)
    session = LabSession(lesson.scenario)
    progress = progress_for(session, lesson)
    assert progress_for(session, lesson) is progress  # one per lesson per session
    _step_to(session, 0.5)
    progress.evaluate(session)
    live = progress.live
    assert live is not None and not live.final and live.t == pytest.approx(0.5, abs=0.01)
    names = [c["name"] for c in lesson.checks]
    assert len(live.results) == len(names)
    # a check on a metrics.extra metric (a bandwidth fit) waits for the end of the run
    extra = {c["name"] for c in lesson.checks if c.get("metric", "").startswith(
        "force_loop_")}
    assert extra and all(r is None for c, r in zip(lesson.checks, live.results,
                                                   strict=True) if c["name"] in extra)
    _step_to(session, progress.duration + 0.3)  # the live run goes on past the lesson's end
    progress.evaluate(session)
    final = progress.live
    assert final is not None and final.final and all(r is not None for r in final.results)
    sim = Simulation(lesson.scenario)
    cli = summarize(sim, sim.run())["checks"]
    assert [r["passed"] for r in final.results] == [c["passed"] for c in cli]
    for r, c in zip(final.results, cli, strict=True):
        if c["value"] is not None:
            assert r["value"] == pytest.approx(c["value"], rel=0.05), c["name"]


def test_a_changed_setting_changes_the_live_checks() -> None:
    """Checks that can fail: a run with the printed sign of (10) fails the lesson's."""
    lesson = load_lesson(LESSON)
    session = LabSession(lesson.scenario)
    progress = LessonProgress(lesson)
    _step_to(session, progress.duration + 0.01)
    progress.evaluate(session)
    good = [r["passed"] for r in progress.live.results]
    session.apply_now({"controller.force_update": "printed"})
    _step_to(session, progress.duration + 0.01)
    progress.evaluate(session)
    bad = [r["passed"] if r else None for r in progress.live.results]
    assert good != bad and not all(bad)
