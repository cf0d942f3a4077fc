"""The instructor's page in a real headless Chromium (issue 13, item 8): opened with the
instructor's link through the front of two lab processes, it heads "N students" with a
row per student of both processes, and its push button reaches a student's tab.

``AFE_LAB_SCREENSHOT=1`` also writes ``assets/instructor-view.png`` (the README's).
"""

from __future__ import annotations

import functools
import os
import time
from pathlib import Path
from urllib.parse import urlparse

import pytest

from afe_lab.server.access import LabKeys
from chromium import CHROMIUM, FLAGS, playwright_api
from lab_clients import client_thread
from waiting import wait_until

pytestmark = [pytest.mark.browser,
              pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")]


ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
KEYS = LabKeys("student-key-0123456789", "instructor-key-0123456789")


def test_the_instructor_page_in_a_browser(tmp_path) -> None:
    from afe_lab.server.instructor import install_instructor_view, page_link
    from afe_lab.server.multi import MultiLab
    from lab_probes import pause_newest

    old = os.environ.get("PYTHONPATH", "")
    os.environ["PYTHONPATH"] = os.pathsep.join([old, str(HERE)])  # lab_probes
    try:
        multi = MultiLab(port=0, processes=2, keys=KEYS, on_start=functools.partial(
            install_instructor_view, str(tmp_path))).start()
    finally:
        os.environ["PYTHONPATH"] = old
    p0, p1 = multi.ports
    outs: list[dict] = [{} for _ in range(3)]
    students = [client_thread(f"ws://127.0.0.1:{p}", 240.0, o)
                for p, o in zip((p0, p1, p1), outs, strict=True)]
    try:
        with playwright_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
            # a student's tab, through the front
            student = browser.new_page(viewport={"width": 1400, "height": 900})
            student.set_default_timeout(90_000)
            student.goto(multi.url)
            student.get_by_text("K_p [", exact=False).first.wait_for(timeout=90_000)
            assert wait_until(lambda: sum(multi.client_counts()) == 4, 30.0)
            assert wait_until(lambda: any(multi.call(pause_newest, p0)), 10.0)
            # the instructor's page, through the front, with the instructor's link
            teacher = browser.new_page(viewport={"width": 1600, "height": 1000})
            teacher.set_default_timeout(90_000)
            teacher.goto(page_link(multi.instructor_url))
            assert urlparse(teacher.url).port in multi.ports
            teacher.get_by_text("4 students").first.wait_for(timeout=90_000)
            body = teacher.inner_text("body")
            assert "lab 1" in body and "lab 2" in body
            assert body.count("paper-sim1") >= 4
            assert "running" in body and "paused" in body
            assert "Push to every student" in body
            assert "Download the class's results (CSV)" in body
            # its push reaches the student's tab
            teacher.get_by_role("button", name="Push to every student").click()
            teacher.get_by_text("Pushed to the class").first.wait_for(timeout=30_000)
            student.get_by_text("From the instructor").first.wait_for(timeout=30_000)
            # the same page with the students' key (or none) shows nothing of the class
            nosy = browser.new_page()
            nosy.goto(f"http://127.0.0.1:{multi.port}/instructor?token={KEYS.student}")
            nosy.get_by_text("The instructor's page").first.wait_for(timeout=90_000)
            time.sleep(2.0)
            assert "students" not in nosy.inner_text("body").replace("students' lab", "")
            if os.environ.get("AFE_LAB_SCREENSHOT"):
                for b in teacher.locator(".mantine-Notification-closeButton").all():
                    b.dispatch_event("click", timeout=5000)
                # the runs reach the lesson's end (20 s): their checks show
                teacher.get_by_text("/6").first.wait_for(timeout=120_000)
                time.sleep(2.0)
                # the panel, not the empty 3D canvas beside it
                box = teacher.get_by_role(
                    "button", name="Download the class's results (CSV)").bounding_box()
                assert box is not None
                left = max(0.0, box["x"] - 24)
                teacher.screenshot(path=str(ROOT / "assets" / "instructor-view.png"),
                                   clip={"x": left, "y": 0, "width": 1600 - left,
                                         "height": box["y"] + box["height"] + 24})
            browser.close()
    finally:
        multi.stop()
        for th in students:
            th.join(1.0)
