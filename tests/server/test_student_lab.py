"""``afe-lab serve --controller FILE.py``: a student's controller live beside the built-in
AFE.  In real subprocesses: the refusals (a lab beyond loopback or one that serves a
class never runs a student's file: one line, exit 2), a first version that does not
load (its file and line), and the private lab starting, serving its page and stopping
on Ctrl-C.  The session headless: test_pair_session.py; in Chromium:
test_browser_student.py."""

from __future__ import annotations

import http.client
import re
import subprocess
import sys
from pathlib import Path

import pytest

from afe_lab.server.student_lab import refuse_student_code
from serve_process import ServeProcess
from student_files import ROOT, STARTER


def serve(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "afe_lab.cli", "serve", "--port", "0",
                           *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize(("args", "words"), [
    (["--host", "0.0.0.0"], "--host 0.0.0.0"),
    (["--host", "192.168.1.10"], "--host 192.168.1.10"),
    (["--shared"], "--shared"),
    (["--processes", "2"], "--processes 2"),
    (["--max-students", "30"], "--max-students"),
    (["--keys", "keys.toml"], "--keys"),
    (["--require-key"], "--require-key"),
    (["--public-url", "https://labs.example.edu/lab1/"], "--public-url"),
    (["--allow-origin", "https://course.example.edu"], "--allow-origin"),
])
def test_controller_is_refused_when_the_lab_serves_beyond_this_machine(
        args: list[str], words: str, tmp_path: Path) -> None:
    mine = tmp_path / "mine.py"
    mine.write_text(STARTER.read_text())
    proc = subprocess.run([sys.executable, "-m", "afe_lab.cli", "serve", "--port", "0",
                           "--controller", str(mine), *args], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-1000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --controller: "), lines
    assert words in lines[0] and "private lab" in lines[0], lines
    assert not (tmp_path / "keys.toml").exists()  # refused before anything was written


def test_the_refusal_is_in_the_lab_itself_too() -> None:
    from afe_lab.errors import ConfigError
    from afe_lab.server.student_lab import StudentLab

    with pytest.raises(ConfigError, match=r"--host 0\.0\.0\.0"):
        StudentLab(STARTER, host="0.0.0.0")
    with pytest.raises(ConfigError, match="--shared"):
        StudentLab(STARTER, shared=True)
    refuse_student_code("127.0.0.1")
    refuse_student_code("::1")
    refuse_student_code("localhost", processes=1)


def test_a_first_version_that_does_not_load_is_one_line_with_its_line(tmp_path) -> None:
    mine = tmp_path / "mine.py"
    text = STARTER.read_text().replace("def step(self, t, q, qd):", "def step(self, t, q, qd)")
    line = text.splitlines().index("    def step(self, t, q, qd)") + 1
    mine.write_text(text)
    proc = serve("--controller", str(mine))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"mine.py:{line}: SyntaxError" in lines[0], lines
    proc = serve("--controller", str(tmp_path / "missing.py"))
    assert proc.returncode == 2 and "missing.py: no such file" in proc.stderr, proc.stderr


def test_serve_controller_starts_a_private_lab_and_stops_on_ctrl_c(tmp_path) -> None:
    mine = tmp_path / "mine.py"
    mine.write_text(STARTER.read_text())
    with ServeProcess("--controller", str(mine)) as lab:
        text = lab.banner("yours")
        assert "mine.py: MyAFE, beside the built-in AFE" in text, text
        found = re.search(r"open\s+http://127\.0\.0\.1:(\d+)\s", text)
        assert found and "token=" not in text and "instructor" not in text, text
        conn = http.client.HTTPConnection("127.0.0.1", int(found.group(1)), timeout=10)
        conn.request("GET", "/")
        assert conn.getresponse().status == 200
        conn.close()
        lab.interrupt()


HANGING = '''

import time as _time


class HangsOnce(ReferenceAFE):
    """The reference AFE, whose step waits 5 s once (as a forgotten loop would)."""

    waited = False

    def step(self, t, q, qd):
        if t > 0.05 and not HangsOnce.waited:
            HangsOnce.waited = True
            _time.sleep(5.0)  # the line the lab must point at
        return super().step(t, q, qd)
'''


def test_a_step_that_does_not_return_is_reported_with_its_line(tmp_path) -> None:
    """Over a real websocket: the tab is told, within a few seconds, that the student's
    code has not returned and at which line of their file it is; then that it returned,
    and the lab goes on."""
    import asyncio

    from afe_lab.server.student_lab import start_student_lab
    from lab_clients import Viewer

    source = (ROOT / "tests" / "exercises" / "solutions" / "reference_afe.py").read_text()
    mine = tmp_path / "mine.py"
    mine.write_text(source + HANGING)
    line = next(i for i, text in enumerate(mine.read_text().splitlines(), start=1)
                if "_time.sleep(5.0)" in text)
    lab = start_student_lab(f"{mine}:HangsOnce", port=0, verbose=False)
    try:
        async def main() -> None:
            async with Viewer(f"ws://127.0.0.1:{lab.port}") as tab:
                assert await tab.until(lambda v: v.told("Your code has not returned"), 30.0)
                assert tab.told("Your code has not returned", f"mine.py:{line} in step")
                assert await tab.until(lambda v: v.told("Your code returned"), 15.0)
                (session,) = lab.sessions.values()
                t = session.sim.t
                assert await tab.until(lambda v: session.sim.t > t + 0.5, 10.0)

        asyncio.run(main())
    finally:
        lab.stop()
