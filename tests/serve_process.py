"""``afe-lab serve`` in a real subprocess, as a user starts it: its banner read as it
prints (a thread), Ctrl-C to stop it (exit 0, no traceback), killed if a test fails."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time


class ServeProcess:
    """``with ServeProcess("--controller", "mine.py") as lab: text = lab.banner("yours")``."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "afe_lab.cli", "serve",
                                      "--port", "0", *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        assert self.proc.stdout is not None
        reader = threading.Thread(target=lambda: self.lines.extend(
            iter(self.proc.stdout.readline, "")), daemon=True)
        reader.start()

    def banner(self, word: str, timeout: float = 300.0) -> str:
        """What it has printed once a line holds ``word`` (it must not exit before)."""
        end = time.monotonic() + timeout
        while not any(word in ln for ln in self.lines) and time.monotonic() < end:
            assert self.proc.poll() is None, self.proc.stderr.read()
            time.sleep(0.2)
        return "".join(self.lines)

    def interrupt(self) -> None:
        """Ctrl-C: it stops with status 0 and no traceback."""
        self.proc.send_signal(signal.SIGINT)
        assert self.proc.wait(30) == 0
        assert "Traceback" not in self.proc.stderr.read()

    def __enter__(self) -> ServeProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
