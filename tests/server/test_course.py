"""The course layer in the lab without a browser: the lesson's checks evaluated live on
the run so far (and, at the lesson's end, equal to ``afe-lab run``'s), and predictions
over a real websocket — the browser's values checked against the lab's own menus and
ranges, the run restarted for the prediction and graded against its own metric."""

from __future__ import annotations

import asyncio

import pytest

from afe_lab import Simulation
from afe_lab.analysis.summary import summarize
from afe_lab.course.catalog import load_lesson
from afe_lab.course.grading import grade_task
from afe_lab.course.worksheet import read_worksheet_data
from afe_lab.server.course_progress import LessonProgress, progress_for
from afe_lab.server.session import LabSession
from lab_clients import Viewer
from waiting import wait_until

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


@pytest.fixture(scope="module")
def lab():
    from afe_lab.server.lab import start_server

    server = start_server(LESSON, port=0, verbose=False)
    yield server
    server.stop()


def _cli_worksheet(task: str, value: float) -> dict:
    """The worksheet ``afe-lab run --worksheet`` writes for one prediction."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        pred = Path(tmp) / "p.toml"
        pred.write_text(f'"{task}" = {value}\n')
        out = Path(tmp) / "out"
        subprocess.run([sys.executable, "-m", "afe_lab", "run", LESSON, "--worksheet",
                        "--student", "Ada Lovelace", "--predictions", str(pred), "--out",
                        str(out), "--quiet"], check=True, capture_output=True, timeout=600)
        (sheet,) = out.rglob("worksheet-*.html")
        assert sheet.name == "worksheet-Ada-Lovelace.html"
        return read_worksheet_data(sheet.read_text())


def test_student_names_are_checked() -> None:
    from afe_lab.errors import ConfigError
    from afe_lab.server.worksheet_button import student_name

    assert student_name("  Ada   Lovelace-2 ") == "Ada Lovelace-2"
    assert student_name("Zoë Müller") == "Zoë Müller"
    for bad in ("../x", "a/b", "<b>", "x" * 61, "  ", None, "tab\there", "a_b"):
        with pytest.raises(ConfigError):
            student_name(bad)


def _uuids(v: Viewer, label: str) -> list[str]:
    return [u for u, m in v.messages.items() if m["props"].get("label") == label]


def test_predictions_over_a_websocket(lab) -> None:
    lesson = load_lesson(LESSON)
    tasks = lesson.predict_tasks
    number = next(i for i, t in enumerate(tasks) if t.predict.kind == "number"
                  and not t.preset)
    choice = next(i for i, t in enumerate(tasks) if t.predict.kind == "choice")

    async def main() -> None:
        url = lab.url.replace("http", "ws", 1)
        async with Viewer(url) as v:
            assert await v.until(lambda v: len(_uuids(v, "Predict and run")) == len(tasks),
                                 60.0)
            inputs = [u for u, m in v.messages.items()
                      if str(m["props"].get("label", "")).startswith("Your prediction")]
            assert len(inputs) == len(tasks)
            (session,) = lab.sessions.values()
            progress = session.course[LESSON]

            async def predict(i: int, value) -> None:
                # the newest widgets: a restart for a prediction rebuilds the panel
                inputs = [u for u, m in v.messages.items() if str(m["props"].get(
                    "label", "")).startswith("Your prediction")][-len(tasks):]
                buttons = _uuids(v, "Predict and run")[-len(tasks):]
                await v.send({"type": "GuiUpdateMessage", "uuid": inputs[i],
                              "updates": {"value": value}})
                await v.pump(0.2)
                await v.send({"type": "GuiUpdateMessage", "uuid": buttons[i],
                              "updates": {"value": True}})

            # not the lab's own menu / range: refused with a one-line reason, no run
            for i, value in ((choice, "(z) a label the menu does not have"),
                             (choice, "— choose —"), (number, 1e12), (number, "NaN")):
                v.notifications.clear()
                await predict(i, value)
                assert await v.until(lambda v: v.told("Prediction refused")), value
                assert progress.attempt is None and not progress.grades
            await predict(number, 10.0)
            assert await v.until(lambda v: progress.attempt is not None, 10.0)
            ok = await asyncio.to_thread(wait_until, lambda: tasks[number].name in
                                         progress.grades, 60.0)
            assert ok, progress.notice
            grade = progress.grades[tasks[number].name]
            # graded against the run's own metric, exactly as afe-lab run --worksheet does
            sim = Simulation(lesson.scenario)
            cli = grade_task(tasks[number], summarize(sim, sim.run()), 10.0)
            assert grade["observed"] == pytest.approx(cli["observed"], rel=0.03)
            assert grade["status"] == cli["status"] and grade["revealed"]
            assert session.sim.finished and session.sim.t == pytest.approx(
                progress.duration)
            # a graded prediction is final (its widgets are hidden; a forged click too)
            assert await v.until(lambda v: len(_uuids(v, "Predict and run")) >= 2 * len(tasks))
            await predict(number, 20.0)
            await v.pump(1.0)
            assert progress.attempt is None and progress.grades[tasks[number].name] == grade
            with pytest.raises(Exception, match="already graded"):
                progress.start_attempt(session, tasks[number].name, 20.0)
            # the worksheet's name field: only letters, digits, spaces, dashes
            name = _uuids(v, "Your name (worksheet)")[-1]
            download = _uuids(v, "Download worksheet (HTML)")[-1]
            for bad in ("../../etc/passwd", "<script>alert(1)</script>", "x" * 61, "", "a\tb"):
                v.notifications.clear()
                await v.send({"type": "GuiUpdateMessage", "uuid": name,
                              "updates": {"value": bad}})
                await v.pump(0.2)
                await v.send({"type": "GuiUpdateMessage", "uuid": download,
                              "updates": {"value": True}})
                assert await v.until(lambda v: v.told("Name refused")), bad
            _, html_bytes = progress.worksheet(session, "Ada Lovelace")
            lab_sheet = read_worksheet_data(html_bytes.decode())
            assert lab_sheet["student"] == "Ada Lovelace"
            lab_task = next(t for t in lab_sheet["tasks"] if t["name"] == tasks[number].name)
            assert lab_task["prediction"] == 10.0 and lab_task["status"] == grade["status"]
            cli_task = next(t for t in _cli_worksheet(tasks[number].name, 10.0)["tasks"]
                            if t["name"] == tasks[number].name)
            assert lab_task["status"] == cli_task["status"]
            assert lab_task["observed"] == pytest.approx(cli_task["observed"], rel=0.03)
            assert lab_task["answer"] == cli_task["answer"] != ""

    asyncio.run(main())


def test_the_excitation_indicator_sees_condition_6_fail_without_motion() -> None:
    """The live (6) indicator: the lesson's motion excites m2 and F (normalised λ_min of
    the 2 s window well above 0, though 0 at each instant: 2 torques, 3 unknowns); its
    "no-excitation" preset (y held still) does not.  And it is the metric's function."""
    from afe_lab.analysis.excitation import excitation_over
    from afe_lab.server.condition import sci
    from afe_lab.server.excitation_live import WINDOW_S, indicator_html, measure

    lesson = load_lesson("excitation")
    moving = LabSession(lesson.scenario)
    _step_to(moving, 6.0)
    res = measure(moving)
    assert res is not None and res["names"] == ["m2", "F_x"]
    assert res["window_s"] == pytest.approx(WINDOW_S, abs=0.05)  # to the strided rows
    data = moving.sim.trace.as_dict()
    ref = excitation_over(data, moving.sim.scenario, 6.0 - WINDOW_S, 6.0, res["stride"])
    assert res["min_eig_normalized"] == pytest.approx(ref["min_eig_normalized"], rel=1e-6)
    still = LabSession(lesson.preset_scenario("no-excitation"))
    _step_to(still, 6.0)
    held = measure(still)
    assert res["min_eig_normalized"] > 0.1
    assert held["min_eig"] < 1e-2 * res["min_eig"]  # Y ≈ 0 without motion (700× here)
    text = indicator_html(res)
    assert f"λ_min(∫AᵀA dτ)/T = {sci(res['min_eig'])}" in text and "m2" in text
    assert f"{res['min_eig_normalized']:.3f} over the window" in text
