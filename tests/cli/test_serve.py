"""``afe-lab serve`` as a user starts it, in a real subprocess: the banner prints the
students' link with its key and the instructor's, the link opens the page and the bare
address does not, Ctrl-C stops it; a bad option is one line."""

from __future__ import annotations

import asyncio
import http.client
import os
import re
import subprocess
import sys
import time

import pytest

from lab_clients import Viewer
from serve_process import ServeProcess


def test_serve_prints_both_links_and_the_key_opens_the_page(tmp_path) -> None:
    keys = tmp_path / "keys.toml"
    with ServeProcess("--processes", "1", "--require-key", "--keys", str(keys)) as lab:
        text = lab.banner("instructor")
        student = re.search(r"open\s+http://127\.0\.0\.1:(\d+)/\?token=([\w-]+)", text)
        teacher = re.search(r"instructor\s+http://127\.0\.0\.1:\d+/instructor\?token=([\w-]+)",
                            text)
        assert student and teacher, text
        port, key = int(student.group(1)), student.group(2)
        assert key != teacher.group(1)
        assert f'student = "{key}"' in keys.read_text()  # the keys file it created

        def status(target: str) -> int:
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
            conn.request("GET", target)
            code = conn.getresponse().status
            conn.close()
            return code

        assert status(f"/?token={key}") == 200
        assert status("/") == 403
        lab.interrupt()


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: one lab process")
def test_a_default_serve_spreads_sixty_students_over_three_processes() -> None:
    """On two cores or more, ``afe-lab serve`` alone runs three lab processes for a class
    of 60 (20 each: a process's stepping loop waits less for its GIL than with 30,
    launch.default_processes); the banner says so, and the front sends page loads on."""
    with ServeProcess() as lab:
        text = lab.banner("stop")
        mode = re.search(r"(\d+) lab processes \(ports ([\d, ]+)\).*?(\d+) students at most",
                         text)
        assert mode, text
        assert int(mode.group(1)) == 3 and len(mode.group(2).split(",")) == 3
        assert int(mode.group(3)) == 60
        port = int(re.search(r"open\s+http://[\w.]+:(\d+)", text).group(1))
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        conn.request("GET", "/")
        response = conn.getresponse()
        conn.close()
        assert response.status == 302 and response.getheader("Location")
        lab.interrupt()


def test_a_lower_frame_rate_is_what_a_page_gets() -> None:
    """``afe-lab serve --frame-rate 10`` (a large class on a small machine): the banner says
    so, and a page gets about ten frames a second, each with its charts' new rows (at
    the lab's default a page gets 22)."""
    with ServeProcess("--processes", "1", "--frame-rate", "10") as lab:
        text = lab.banner("stop")
        assert "10 frames a second" in text, text
        port = int(re.search(r"open\s+http://[\w.]+:(\d+)", text).group(1))

        async def frames_per_second() -> float:
            async with Viewer(f"ws://127.0.0.1:{port}") as page:
                def feeds(v: Viewer) -> int:  # the charts' code, then one feed a frame
                    return v.types.get("RunJavascriptMessage", 0)

                assert await page.until(lambda v: feeds(v) >= 4, 120.0), page.types
                n0, t0 = feeds(page), time.monotonic()
                await page.pump(5.0)
                return (feeds(page) - n0) / (time.monotonic() - t0)

        rate = asyncio.run(frames_per_second())
        # every frame: a pass that meets the session stepping draws it at the pass's end
        # (when it skipped it, a page got 5–6 frames a second here)
        assert 8.0 <= rate <= 12.0, rate
        lab.interrupt()


@pytest.mark.parametrize(("args", "words"), [
    (["--lesson", "no-such-lesson"], "unknown scenario"),
    (["--lesson", "/etc/passwd"], "error: "),
    (["--allow-origin", "ftp://x"], "allow-origin"),
    (["--public-url", "http://proxy/a/", "--processes", "2"], "reverse proxy"),
    (["--max-students", "0"], "max-students"),
    (["--frame-rate", "100"], "frame-rate"),
    (["--frame-rate", "nan"], "within 5–30"),
])
def test_bad_serve_options_are_one_line(args: list[str], words: str, tmp_path) -> None:
    proc = subprocess.run([sys.executable, "-m", "afe_lab.cli", "serve", "--port", "0",
                           *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr[-1000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], lines
