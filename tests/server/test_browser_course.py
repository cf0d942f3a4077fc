"""The course layer in a real headless Chromium: a student types a prediction, presses
"Predict and run", sees the run restart, and only when it has ended the observed value,
the grade and the answer; and downloads a worksheet named for them."""

from __future__ import annotations

import contextlib
import re
import time

import pytest

from waiting import wait_until as _wait_until

pytestmark = [
    pytest.mark.browser,
    pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection"),
]


LESSON = "virtual-spring"


def wait_until(predicate, timeout: float = 30.0, period: float = 0.05) -> bool:
    return _wait_until(predicate, timeout, period)


@pytest.fixture(scope="module")
def lab():
    from afe_lab.server.lab import start_server

    server = start_server(LESSON, port=0, verbose=False)
    yield server
    server.stop()


@pytest.fixture
def page(browser, lab):
    before = set(lab.sessions)
    page = browser.new_page(viewport={"width": 1600, "height": 1000}, accept_downloads=True)
    page.set_default_timeout(90_000)
    page.goto(lab.url)
    page.locator("canvas").first.wait_for(timeout=60_000)
    page.get_by_role("button", name="Predict and run").first.wait_for(timeout=60_000)
    assert wait_until(lambda: set(lab.sessions) - before), "no session for the tab"
    (cid,) = set(lab.sessions) - before
    page.afe_session = lab.sessions[cid]  # type: ignore[attr-defined]
    assert wait_until(lambda: page.get_by_text("Connecting").count() == 0)
    for button in page.locator(".mantine-Notification-closeButton").all():
        with contextlib.suppress(Exception):
            button.dispatch_event("click", timeout=5000)
    yield page
    page.close()


def _row(page, label: str):
    el = page.locator("label").filter(has_text=re.compile(rf"^\s*{re.escape(label)}\s*$"))
    return el.first.locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]")


def test_predict_run_then_the_answer(page) -> None:
    from afe_lab.course.catalog import load_lesson

    session = page.afe_session
    lesson = load_lesson(LESSON)
    task = lesson.task("force-loop-bandwidth")
    answer_words = "first-order low-pass"
    assert answer_words in task.answer
    body = page.inner_text("body")
    assert "Your prediction [rad/s]" in body and "Predict and run" in body
    assert answer_words not in body and "observed:" not in body  # nothing given away
    # the live excitation (6) indicator, under condition (12)
    assert wait_until(lambda: "Excitation (6), last" in page.inner_text("body"), 30.0)
    box = _row(page, "Your prediction [rad/s]").locator("input").first
    box.fill("10")
    box.press("Enter")
    time.sleep(0.5)
    before = session.values
    page.get_by_role("button", name="Predict and run").first.click()
    # the run restarts for the prediction; its result stays hidden while it goes
    assert wait_until(lambda: session.values > before, 20.0)
    progress = session.course[LESSON]
    seen_hidden = wait_until(lambda: "being tested" in page.inner_text("body") or
                             task.name in progress.grades, 20.0)
    assert seen_hidden
    if task.name not in progress.grades:
        assert answer_words not in page.inner_text("body")
    assert wait_until(lambda: task.name in progress.grades, 60.0), progress.notice
    grade = progress.grades[task.name]
    assert grade["prediction"] == 10.0 and grade["status"] in ("right", "wrong")
    assert wait_until(lambda: answer_words in page.inner_text("body"), 20.0)
    text = page.inner_text("body")
    assert f"observed: {grade['observed_text']}" in text.replace("\n", " ")
    assert grade["status"] in text and "Your prediction: 10 rad/s" in text.replace("\n", " ")
    page.screenshot(path="test-artifacts/course-predicted.png", full_page=True)
    # the run it was graded on is the lesson's, stopped at its end
    assert session.sim.finished and session.sim.t == pytest.approx(progress.duration)


def test_the_worksheet_downloads_named_for_the_student(page, tmp_path) -> None:
    from afe_lab.course.worksheet import read_worksheet_data

    session = page.afe_session
    box = _row(page, "Your prediction [ms]").locator("input").first
    box.fill("220")
    box.press("Enter")
    time.sleep(0.5)
    buttons = page.get_by_role("button", name="Predict and run")
    buttons.nth(1).click()  # task "force-rise-time", the second prediction
    assert wait_until(lambda: "force-rise-time" in session.course[LESSON].grades, 60.0)
    grade = session.course[LESSON].grades["force-rise-time"]
    assert wait_until(lambda: "Your prediction: 220 ms" in
                      page.inner_text("body").replace("\n", " "), 20.0)
    name = _row(page, "Your name (worksheet)").locator("input").first
    # a name the lab refuses: told in one line, nothing downloaded
    name.fill("Ada/../etc")
    name.press("Enter")
    time.sleep(0.5)
    page.get_by_role("button", name="Download worksheet (HTML)").click()
    page.get_by_text("Name refused", exact=False).first.wait_for(timeout=20_000)
    name.fill("Ada Lovelace")
    name.press("Enter")
    time.sleep(0.5)
    with page.expect_download(timeout=120_000) as info:
        page.get_by_role("button", name="Download worksheet (HTML)").click()
    download = info.value
    assert download.suggested_filename == "worksheet-Ada-Lovelace.html"
    path = tmp_path / download.suggested_filename
    download.save_as(path)
    text = path.read_text(encoding="utf-8")
    data = read_worksheet_data(text)
    assert data["student"] == "Ada Lovelace" and data["lesson"] == LESSON
    task = next(t for t in data["tasks"] if t["name"] == "force-rise-time")
    assert task["prediction"] == 220.0 and task["status"] == grade["status"]
    assert task["observed"] == pytest.approx(grade["observed"])
    assert task["answer"]  # attempted: the answer is in the worksheet
    untried = next(t for t in data["tasks"] if t["name"] == "push-the-tool")
    assert untried["prediction"] is None and not untried["answer"]
    assert "plotly" in text.lower() and "Checks of the lesson" in text
