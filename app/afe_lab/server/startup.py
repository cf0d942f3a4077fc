"""The first minutes of ``afe-lab serve`` on an empty compile cache (the first start after
an install, or after a change to a kernel module): the simulator compiles for one to two
minutes, and meanwhile the lab's address already answers with a page that shows how far
it is and opens the lab by itself when it is ready.

* :func:`compile_before_serving` — with a warm cache nothing (a file test); with an empty
  one, a :class:`~.front.Front` on the lab's port that answers every request with the
  progress page, while :func:`afe_lab.warmup.ensure_compiled` compiles the step on two
  cores; the terminal says what it is doing at once and every
  :data:`PRINT_EVERY_S` seconds;
* :class:`StartupProgress` — what the page and the terminal show: the stage, the
  compiled functions counted in numba's cache folder (each compiled function writes its
  index file there: a measure of work done, not of time), the seconds elapsed;
* :func:`progress_page` — the page and its ``afe-lab-progress`` JSON (the page polls it
  every second and reloads itself once the answer is no longer the progress: the lab, a
  lab process's redirect, or the lab's own refusal of a page without its key).

The progress page carries nothing of the lab (no lesson, no key, no address): it is
served before the access checks exist, to whoever asks.
"""

from __future__ import annotations

import html
import json
import threading
import time
from pathlib import Path
from typing import Any

from .front import Choice, Front

#: index files numba writes while ``afe-lab serve`` compiles the step on an empty cache
#: (counted after a first start of this version: 52) — the page's 100 %
EXPECTED_INDEX_FILES = 52
#: the terminal's progress line, every this many seconds [s]
PRINT_EVERY_S = 15.0
#: the path of the progress JSON, relative to the page (works under a path prefix)
PROGRESS_PATH = "afe-lab-progress"


class StartupProgress:
    """The start-up's state, shared by the compiling thread, the page and the terminal."""

    def __init__(self, cache: Path | None = None) -> None:
        self.cache = cache
        self.t0 = time.monotonic()
        self.stage = "compiling the simulator (first start of this version)"
        self.ready = False
        self._lock = threading.Lock()
        #: the progress front that holds the lab's port until :meth:`release`
        self.front: Front | None = None

    def release(self) -> None:
        """Free the lab's port, just before the lab binds it (the page's poll rides
        over the moment between)."""
        if self.front is not None:
            self.front.stop()
            self.front = None

    def set_stage(self, stage: str, ready: bool = False) -> None:
        with self._lock:
            self.stage, self.ready = stage, ready

    def compiled_functions(self) -> int:
        """Index files in numba's cache folder (one per compiled function)."""
        if self.cache is None or not self.cache.is_dir():
            return 0
        return sum(1 for _ in self.cache.rglob("*.nbi"))

    def snapshot(self) -> dict[str, Any]:
        """``stage``, ``ready``, ``elapsed_s``, ``functions`` (compiled so far),
        ``expected`` and ``fraction`` (0–1; never 1 before the lab is ready)."""
        with self._lock:
            stage, ready = self.stage, self.ready
        n = self.compiled_functions()
        fraction = 1.0 if ready else min(0.95, n / EXPECTED_INDEX_FILES)
        if stage.startswith("starting"):
            fraction = max(fraction, 0.95)
        elapsed = time.monotonic() - self.t0
        detail = (f"{n} of about {EXPECTED_INDEX_FILES} functions compiled, "
                  if self.cache is not None else "") + f"{elapsed:.0f} s"
        return {"stage": stage, "ready": ready, "elapsed_s": round(elapsed, 1),
                "functions": n, "expected": EXPECTED_INDEX_FILES, "fraction": fraction,
                "detail": detail}

    def line(self) -> str:
        """The terminal's progress line."""
        s = self.snapshot()
        return f"afe-lab: {s['stage']}: {s['detail']}"


_SCRIPT = """
<script>
(function () {
  var stage = document.getElementById('stage'), fill = document.getElementById('fill'),
      detail = document.getElementById('detail');
  function poll() {
    fetch('%(path)s?t=' + Date.now(), {cache: 'no-store', redirect: 'manual'})
      .then(function (r) {
        var type = r.headers.get('content-type') || '';
        if (r.type === 'opaqueredirect' || r.status !== 200 || type.indexOf('json') < 0) {
          location.reload(); return null;  // the lab answers now
        }
        return r.json();
      })
      .then(function (p) {
        if (p === null) return;
        if (p.ready) { location.reload(); return; }
        stage.textContent = p.stage;
        fill.style.width = Math.round(100 * p.fraction) + '%%';
        detail.textContent = p.detail;
        setTimeout(poll, 1000);
      })
      .catch(function () { setTimeout(poll, 1000); });  // switching over: try again
  }
  setTimeout(poll, 1000);
})();
</script>
"""


def progress_page(progress: StartupProgress, path: str) -> tuple[int, str, bytes]:
    """The answer to any request while the lab starts: ``(status, content type, body)``;
    the JSON for a path ending in :data:`PROGRESS_PATH`, else the page (503: not the
    lab yet)."""
    s = progress.snapshot()
    if path.partition("?")[0].endswith("/" + PROGRESS_PATH):
        return 200, "application/json", json.dumps(s).encode()
    pct = round(100 * s["fraction"])
    body = (
        "<!doctype html><html><head><meta charset='utf-8'><title>afe-lab is starting"
        "</title><noscript><meta http-equiv='refresh' content='5'></noscript><style>"
        "body{font-family:sans-serif;max-width:40em;margin:4em auto;color:#222}"
        ".bar{height:14px;background:#e6eef6;border-radius:7px;overflow:hidden}"
        ".bar>div{height:100%;background:#1f77b4;transition:width .5s}</style></head><body>"
        "<h2>afe-lab is starting</h2>"
        f"<p id='stage'>{html.escape(s['stage'])}</p>"
        f"<div class='bar'><div id='fill' style='width:{pct}%'></div></div>"
        f"<p><small id='detail'>{html.escape(s['detail'])}</small></p>"
        "<p><small>The simulator is compiled once per version of afe-lab (one to two "
        "minutes); then it starts in seconds. This page opens the lab by itself when it "
        "is ready.</small></p>" + _SCRIPT % {"path": PROGRESS_PATH} + "</body></html>")
    return 503, "text/html; charset=utf-8", body.encode()


def progress_front(host: str, port: int, progress: StartupProgress) -> Front:
    """A started front on ``host``:``port`` (the next free port if taken) that answers
    every request with :func:`progress_page`."""
    return Front(host, port, lambda: Choice(),
                 starting_page=lambda path: progress_page(progress, path)).start()


def compile_before_serving(host: str, port: int, link: Any = None,
                           say: Any = print) -> tuple[int, StartupProgress | None]:
    """On an empty compile cache, compile the step before the lab starts, with the
    progress page on ``host``:``port`` meanwhile; returns the port it served (the lab
    takes it next) and the progress (None: the cache was warm, nothing was done).

    ``link(port)`` gives the address to print (the students' link); ``say`` prints."""
    from ..model.jit import cache_dir
    from ..warmup import ensure_compiled, kernel_cached

    if kernel_cached():
        return port, None
    progress = StartupProgress(cache_dir())
    front = progress_front(host, port, progress)
    say("afe-lab: compiling the simulator (the first start of this version of afe-lab: "
        "one to two minutes, once; then it starts in seconds)")
    say("afe-lab: the lab's page answers already and shows the progress: "
        f"{link(front.port) if link else f'http://{host}:{front.port}/'}")
    stop = threading.Event()

    def report() -> None:
        while not stop.wait(PRINT_EVERY_S):
            say(progress.line())

    ticker = threading.Thread(target=report, name="afe-lab-startup-progress", daemon=True)
    ticker.start()
    try:
        ensure_compiled()
        progress.set_stage("starting the lab")
        say(f"afe-lab: simulator compiled ({time.monotonic() - progress.t0:.0f} s); "
            "starting the lab")
    except BaseException:
        front.stop()
        raise
    finally:
        stop.set()
    progress.front = front
    return front.port, progress
