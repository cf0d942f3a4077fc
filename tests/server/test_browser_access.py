"""Who may open the lab, in a real headless Chromium (Debian's ``chromium`` driven by
playwright): the page opens with the link's key and, after that, with its cookie alone;
a page of another origin cannot open the lab's websocket; in ``--shared`` mode the
presenter's tab has the controls and a student's none.  Screenshots go to
``test-artifacts/``."""

from __future__ import annotations

import http.server
import threading
from pathlib import Path
from urllib.parse import urlparse

import pytest

from afe_lab.server.access import LabKeys
from waiting import wait_until as _wait_until

pytestmark = [pytest.mark.browser,
              pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")]


ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
KEYS = LabKeys("student-key-0123456789", "instructor-key-0123456789")


def wait_until(predicate, timeout: float = 30.0) -> bool:
    return _wait_until(predicate, timeout, 0.05)


def open_lab(context, url: str):
    page = context.new_page()
    page.set_viewport_size({"width": 1600, "height": 1000})
    page.set_default_timeout(90_000)
    page.goto(url)
    return page


def wait_for_panel(page) -> None:
    page.locator("canvas").first.wait_for(timeout=60_000)
    page.get_by_text("Condition (12)", exact=False).first.wait_for(timeout=60_000)


def test_the_link_opens_the_lab_and_its_cookie_the_reload(browser) -> None:
    """Through the front of two lab processes, as afe-lab serve runs on the network: the
    link's key reaches the lab process, whose cookie carries the websocket and a reload
    of the bare address; a browser without the link gets a page that says so."""
    from afe_lab.server.multi import MultiLab

    multi = MultiLab(port=0, processes=2, keys=KEYS, require_key=True).start()
    context = browser.new_context()
    try:
        assert f"?token={KEYS.student}" in multi.url
        page = open_lab(context, multi.url)
        wait_for_panel(page)
        assert urlparse(page.url).port in multi.ports
        assert wait_until(lambda: sum(multi.client_counts()) == 1)
        cookies = {c["name"]: c for c in context.cookies()}
        jar = cookies[KEYS.cookie_name]
        assert jar["value"] == KEYS.student and jar["httpOnly"] and jar["sameSite"] == "Strict"
        assert page.evaluate("document.cookie") == ""  # HttpOnly: no script reads it
        # the bare address, key-less: the cookie opens it
        port = urlparse(page.url).port
        page.goto(f"http://127.0.0.1:{port}/")
        wait_for_panel(page)
        page.screenshot(path=str(_artifact("10-opened-with-cookie")))
        page.close()
        stranger = browser.new_context()
        try:
            other = open_lab(stranger, f"http://127.0.0.1:{port}/")
            assert "needs its link" in other.inner_text("body")
            assert other.locator("canvas").count() == 0
        finally:
            stranger.close()
        assert wait_until(lambda: sum(multi.client_counts()) == 0)
    finally:
        context.close()
        multi.stop()


def _artifact(name: str) -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS / f"{name}.png"


def test_a_page_of_another_origin_cannot_open_the_lab(browser) -> None:
    """A page on another origin that the student has open (here a local page on another
    port) opens a websocket to the lab: the browser sends its Origin, the lab refuses the
    handshake, and no session is made."""
    from afe_lab.server.lab import start_server

    lab = start_server(port=0, verbose=False, keys=KEYS)
    html = f"""<!doctype html><script>
      window.result = "pending";
      const ws = new WebSocket("ws://127.0.0.1:{lab.port}/", ["viser-v1"]);
      ws.onopen = () => {{ window.result = "open"; }};
      ws.onerror = () => {{ window.result = "refused"; }};
    </script>""".encode()

    class Evil(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(html)

        def log_message(self, *args) -> None:
            pass

    evil = http.server.HTTPServer(("127.0.0.1", 0), Evil)
    threading.Thread(target=evil.serve_forever, daemon=True).start()
    context = browser.new_context()
    try:
        page = context.new_page()
        page.goto(f"http://localhost:{evil.server_address[1]}/")
        page.wait_for_function("window.result !== 'pending'", timeout=30_000)
        assert page.evaluate("window.result") == "refused"
        assert lab.gate.refused >= 1 and not lab.sessions and lab.sessions_opened == 0
    finally:
        context.close()
        evil.shutdown()
        lab.stop()


def test_the_presenter_has_the_controls_and_a_student_none(browser) -> None:
    from afe_lab.server.lab import start_server

    lab = start_server(port=0, shared=True, verbose=False, keys=KEYS)
    teacher, student = browser.new_context(), browser.new_context()
    try:
        presenter = open_lab(teacher, lab.instructor_url)
        wait_for_panel(presenter)
        presenter.get_by_text("Presenter controls").first.wait_for(timeout=60_000)
        watcher = open_lab(student, lab.url)
        wait_for_panel(watcher)
        assert wait_until(lambda: len(lab.sessions) == 2)
        text = watcher.inner_text("body")
        assert "Presenter controls" not in text and "K_p [" not in text
        assert watcher.get_by_role("button", name="Pause").count() == 0
        watcher.screenshot(path=str(_artifact("11-shared-student")))
        session = lab.shared_session
        assert session.playing
        presenter.get_by_role("button", name="Pause").first.click()
        assert wait_until(lambda: not session.playing, 20.0)
        presenter.screenshot(path=str(_artifact("12-shared-presenter")))
    finally:
        teacher.close()
        student.close()
        lab.stop()
