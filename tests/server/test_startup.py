"""The first start on an empty compile cache (issue 13, item 9a), as a new user meets it:
``afe-lab serve`` says at once what it is doing, its address answers within seconds with
a page that shows the compile's progress, and the same address is the lab once the
simulator is ready.

One test, with a real subprocess on an empty cache folder: it takes the compile's time
(one to three minutes on two busy cores)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

from lab_clients import free_port

#: what the issue asks of a first start [s]
FIRST_LINE_S, FIRST_ANSWER_S = 3.0, 15.0


def fetch(url: str, timeout: float = 5.0) -> tuple[int, dict[str, str], bytes]:
    """GET ``url`` without following a redirect: status, headers, body."""

    class NoRedirect(urllib.request.HTTPRedirectHandler):
        def redirect_request(self, *args, **kwargs):
            return None

    opener = urllib.request.build_opener(NoRedirect)
    try:
        with opener.open(url, timeout=timeout) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def test_first_start_on_an_empty_cache_answers_at_once_and_shows_progress(tmp_path) -> None:
    port = free_port()
    env = {**os.environ, "AFE_LAB_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONUNBUFFERED": "1"}
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "afe_lab", "serve", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env, cwd=tmp_path, start_new_session=True)
    lines: list[tuple[float, str]] = []

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append((time.monotonic() - t0, line.rstrip()))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        base = f"http://127.0.0.1:{port}"
        # the first answer: the progress page
        first = None
        while time.monotonic() - t0 < 60.0 and proc.poll() is None:
            try:
                first = (time.monotonic() - t0, *fetch(base + "/", timeout=2.0))
                break
            except OSError:
                time.sleep(0.2)
        assert first is not None, lines
        answered_s, status, headers, body = first
        assert lines and lines[0][0] < FIRST_LINE_S, lines[:3]
        assert "starting the lab" in lines[0][1]
        assert answered_s < FIRST_ANSWER_S, (answered_s, lines)
        assert status == 503 and b"afe-lab is starting" in body
        assert b"compiling the simulator" in body
        assert any("compiling the simulator" in text for _, text in lines), lines
        assert any(f":{port}/" in text for _, text in lines if "progress" in text), lines
        # the progress advances (functions counted in the cache folder) until the lab
        seen: list[dict] = []
        lab_s = None
        while time.monotonic() - t0 < 900.0 and proc.poll() is None:
            try:
                status, headers, body = fetch(base + "/afe-lab-progress", timeout=2.0)
            except OSError:
                time.sleep(0.5)  # the start-up page hands the port over to the lab
                continue
            if status == 200 and "json" in headers.get("Content-Type", ""):
                seen.append(json.loads(body))
            elif status == 302:  # a lab process has room: the lab is served
                lab_s = time.monotonic() - t0
                break
            time.sleep(1.0)
        assert lab_s is not None, (seen[-3:], lines[-5:])
        compiling = [p for p in seen if p["stage"].startswith("compiling")]
        assert len(compiling) >= 3, seen
        assert compiling[0]["functions"] < compiling[-1]["functions"], compiling
        fractions = [p["fraction"] for p in compiling]
        assert fractions == sorted(fractions) and fractions[-1] < 1.0
        assert all(not p["ready"] for p in seen)
        # the page a browser reloads into is the lab: a redirect to a lab process that
        # serves viser's client
        status, headers, _ = fetch(base + "/")
        assert status == 302
        status, _, body = fetch(headers["Location"])
        assert status == 200 and b"<html" in body.lower() and b"afe-lab is starting" \
            not in body
        # the banner follows once every lab process is ready
        end = time.monotonic() + 60.0
        while time.monotonic() < end and not any("/instructor?token=" in text
                                                 for _, text in lines):
            time.sleep(0.2)
        assert any(text.startswith("  open") for _, text in lines), lines
        # the banner's instructor line: the instructor's page with the instructor's key
        assert any(text.startswith("  instructor ") and "/instructor?token=" in text
                   for _, text in lines), lines
        print(f"first line {lines[0][0]:.2f} s, first answer {answered_s:.2f} s, "
              f"lab served {lab_s:.0f} s; {compiling[-1]['functions']} functions counted")
        index_files = sum(1 for _ in (tmp_path / "cache").rglob("*.nbi"))
        print(f"index files after the start: {index_files}")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(30.0)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(10.0)
        reader.join(5.0)


def test_the_progress_page_hands_its_port_over_to_a_single_lab(tmp_path) -> None:
    """``--shared`` and ``--public-url`` run one lab process: the progress page holds the
    lab's port while the simulator compiles, then the lab takes that very port, and the
    page's poll gets the lab's answer (no longer the progress: the page reloads)."""
    from afe_lab.server.lab import start_server
    from afe_lab.server.startup import StartupProgress, progress_front

    (tmp_path / "cache" / "sub").mkdir(parents=True)
    progress = StartupProgress(tmp_path / "cache")
    progress.front = progress_front("127.0.0.1", free_port(), progress)
    port = progress.front.port
    status, headers, body = fetch(f"http://127.0.0.1:{port}/?token=anything")
    assert status == 503 and b"afe-lab is starting" in body
    assert b"token" not in body and b"anything" not in body  # nothing of the request
    (tmp_path / "cache" / "sub" / "a-1.py311.nbi").write_bytes(b"")
    status, headers, body = fetch(f"http://127.0.0.1:{port}/lab1/afe-lab-progress?t=1")
    assert status == 200 and json.loads(body)["functions"] == 1
    progress.release()
    lab = start_server(port=port, verbose=False)
    try:
        assert lab.port == port
        status, headers, _ = fetch(f"http://127.0.0.1:{port}/afe-lab-progress?t=2")
        assert "json" not in headers.get("Content-Type", "")
        status, _, body = fetch(f"http://127.0.0.1:{port}/")
        assert status == 200 and b"afe-lab is starting" not in body
    finally:
        lab.stop()
