"""The lab's live persistency-of-excitation indicator (condition (6) of the Lemma): the
smallest eigenvalue of the Gram matrix ∫AᵀA dτ of A = [Y, Jᵀ] over the newest
:data:`WINDOW_S` seconds of the run (:func:`afe_lab.analysis.excitation.excitation_over`,
the same function as the ``excitation`` metric and the report's figure).

It never runs in the stepping loop: every :data:`PERIOD_S` seconds of wall time the
panel queues one evaluation on the lab's course worker
(:data:`~.course_progress.WORKER`, at most a tenth of a core), which copies the newest
window's rows under the session's lock and computes outside it, with at most
:data:`ROWS` rows entering the integral (every ``stride``-th logged row).
"""

from __future__ import annotations

import html
import math
import time
from typing import Any

from ..analysis.excitation import excitation_over
from .condition import sci
from .course_progress import WORKER, session_job

#: the sliding window [s] (the report's excitation figure uses the same)
WINDOW_S = 2.0
#: wall-clock seconds between two evaluations
PERIOD_S = 2.0
#: rows of the window that enter the integral, at most
ROWS = 100


def window_rows(session: Any, window_s: float = WINDOW_S) -> tuple[dict[str, Any], Any] | None:
    """(the newest ``window_s`` seconds of the session's trace as columns, its scenario),
    copied under the session's lock; None before there are three rows."""
    with session.lock:
        trace = session.sim.trace
        if len(trace) < 3:
            return None
        rows = trace.tail(window_s).copy()
        columns = list(trace.columns)
        scenario = session.sim.scenario
    return {c: rows[:, i] for i, c in enumerate(columns)}, scenario


def measure(session: Any, window_s: float = WINDOW_S, rows: int = ROWS) -> dict[str, Any] | None:
    """(6) over the newest window of a session: :func:`excitation_over`'s dict with
    ``t`` (the window's end) and ``stride``; None before the run has rows."""
    got = window_rows(session, window_s)
    if got is None:
        return None
    data, scenario = got
    t = data["t"]
    stride = max(1, int(math.ceil(len(t) / rows)))
    res = excitation_over(data, scenario, float(t[-1]) - window_s, float(t[-1]), stride)
    res["t"], res["stride"] = float(t[-1]), stride
    return res


def indicator_html(res: dict[str, Any] | None) -> str:
    """The indicator as HTML: λ_min(∫AᵀA dτ)/T over the window (the α₁ of (6) per
    second; mixed units, comparable within one lesson: it falls by orders of magnitude
    when the motion stops), the same with unit-length columns (0 = a combination of the
    unknowns cannot be learned, 1 = orthogonal) over the window and at each instant, and
    the least excited combination."""
    style = "font-size:0.8em"
    if res is None:
        return f"<div style='{style};color:#666'>Excitation (6): waiting for the run.</div>"
    names = res.get("names") or []
    if not names:
        return (f"<div style='{style};color:#666'>Excitation (6): nothing is adapted or "
                "estimated in this setting.</div>")
    norm = res["min_eig_normalized"]
    if not math.isfinite(norm):
        return f"<div style='{style};color:#666'>Excitation (6): window too short yet.</div>"
    fails = norm < 1e-6
    colour = "#b3541e" if fails else "#1b4f7f"
    verdict = " — (6) fails: a combination of the unknowns cannot be learned" if fails \
        else ""
    weakest = sorted(res["weakest"].items(), key=lambda kv: -abs(kv[1]))[:3]
    combo = " ".join(f"{w:+.2f}·{html.escape(n)}" for n, w in weakest if abs(w) >= 0.05)
    return (f"<div style='{style}'><span style='color:{colour};font-weight:600'>Excitation "
            f"(6), last {res['window_s']:.1f} s: λ_min(∫AᵀA dτ)/T = {sci(res['min_eig'])}"
            f"</span>{verdict}<br>normalised (unit columns: 0 = not excited, 1 = "
            f"orthogonal): {norm:.3f} over the window, "
            f"{res['instant_min_eig_normalized']:.3f} at each instant · least excited: "
            f"{combo or '—'}</div>")


class ExcitationPanel:
    """The indicator's HTML widget of one panel; :meth:`refresh` from the publisher."""

    def __init__(self, gui: Any) -> None:
        self.handle = gui.add_html(indicator_html(None))
        self.result: dict[str, Any] | None = None
        self.version = 0
        self._shown = 0
        self._last = -math.inf

    def _evaluate(self, session: Any) -> None:
        self.result = measure(session)
        self.version += 1

    def refresh(self, session: Any) -> None:
        if session is None:
            return
        now = time.monotonic()
        if now - self._last >= PERIOD_S and not WORKER.pending(id(self)):
            self._last = now
            WORKER.submit(id(self), session_job(session, self._evaluate))
        if self.version != self._shown:
            self._shown = self.version
            self.handle.content = indicator_html(self.result)
