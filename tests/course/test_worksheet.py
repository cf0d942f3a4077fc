"""The worksheet a student hands in: one standalone HTML file with the student's name,
the lesson, each prediction / observed value / result, the revealed answers, the checks
and the lesson's plots, plotly inlined; its grades embedded as JSON.  Made from runs
(``afe-lab run --worksheet``) or from a live simulation (the lab)."""

from __future__ import annotations

import html
import re

import afe_lab
from afe_lab.course.worksheet import (
    WorksheetRun,
    changes_from_lesson,
    read_worksheet_data,
    worksheet_filename,
    worksheet_from_session,
    worksheet_html,
)
from lesson_runs import lesson, main_run

LESSON = "virtual-spring"


def _main_run() -> WorksheetRun:
    sim, trace, summary = main_run(LESSON)
    return WorksheetRun("", sim.scenario, trace, summary)


def test_the_worksheet_holds_everything_and_opens_offline() -> None:
    les = lesson(LESSON)
    student = 'Ada <script>alert("x")</script> Lovelace'
    text = worksheet_html(les, [_main_run()], {"force-loop-bandwidth": 10,
                                               "force-rise-time": 50}, student)
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    assert "Ada &lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt; Lovelace" in text
    assert "<script>alert" not in text  # the name is escaped everywhere
    assert html.escape(les.title) in text and html.escape(les.summary) in text
    # plotly.js is inlined, nothing is fetched: no external script or stylesheet
    assert not re.search(r"<script[^>]+src=", text) and not re.search(r"<link[^>]+href=", text)
    assert "* plotly.js v" in text  # the library itself, inlined
    assert text.count("Plotly.newPlot") == 1  # the lesson's plots (one figure of panels)
    data = read_worksheet_data(text)
    assert data["student"] == student and data["lesson"] == LESSON
    tasks = {t["name"]: t for t in data["tasks"]}
    assert tasks["force-loop-bandwidth"]["status"] == "right"
    assert tasks["force-rise-time"]["status"] == "wrong"
    assert tasks["push-the-tool"]["status"] == "not run"
    assert data["score"]["right"] == 1 and data["score"]["wrong"] == 1
    assert [c["name"] for c in data["runs"][0]["checks"]] == [c["name"] for c in les.checks]
    assert all(c["passed"] for c in data["runs"][0]["checks"])
    assert "the lesson’s, unchanged" in text or "the lesson's, unchanged" in text


def test_hidden_answers_stay_hidden() -> None:
    les = lesson(LESSON)
    secret = les.task("force-rise-time").answer
    assert secret
    text = worksheet_html(les, [_main_run()], {}, "x")
    assert les.task("force-rise-time").answer_html not in text  # not predicted: hidden
    assert "shown after your attempt" in text
    data = read_worksheet_data(text)
    assert {t["name"]: t for t in data["tasks"]}["force-rise-time"]["answer"] == ""
    shown = worksheet_html(les, [_main_run()], {}, "x", revealed=("force-rise-time",))
    assert les.task("force-rise-time").answer_html in shown


def test_changed_settings_are_listed() -> None:
    les = lesson(LESSON)
    sim = afe_lab.Simulation(les.scenario.with_overrides({"gains.K_F": 0.01}))
    sim.run()
    changes = changes_from_lesson(les, sim.scenario)
    assert changes == [("gains.K_F", 0.01, 0.005)]


def test_a_worksheet_from_a_live_session() -> None:
    """What the lab calls: a Simulation stepped part of the way, its trace, a preset."""
    les = lesson(LESSON)
    sim = afe_lab.Simulation(les.preset_scenario("push-the-tool"))
    sim.step(1000)  # 1 s of the 1.5 s: a live session mid-run
    trace = sim.trace
    name, blob = worksheet_from_session(les, sim, trace, {"push-the-tool": "200"},
                                        "Grace Hopper", preset="push-the-tool")
    assert name == "worksheet-Grace-Hopper.html"
    data = read_worksheet_data(blob.decode("utf-8"))
    tasks = {t["name"]: t for t in data["tasks"]}
    assert tasks["push-the-tool"]["status"] == "right"
    assert tasks["force-loop-bandwidth"]["status"] == "not run"  # the lesson's run: none
    assert data["runs"][0]["preset"] == "push-the-tool"


def test_file_names() -> None:
    assert worksheet_filename(None) == "worksheet.html"
    assert worksheet_filename("  ") == "worksheet.html"
    assert worksheet_filename("Ada Lovelace") == "worksheet-Ada-Lovelace.html"
    assert worksheet_filename("../../etc/passwd") == "worksheet-etc-passwd.html"
    assert "/" not in worksheet_filename("a/b\\c") and len(worksheet_filename("x" * 500)) < 80
