"""The live plots of a student's tab, sent as what changed: one small message a frame.

:class:`~.plots.LivePlots` re-sends every chart's whole window every frame (viser's
uPlot element takes its data whole): five messages and about 14 kB a frame per student,
the most expensive thing the lab does (measured: at half the plot rate the publisher,
viser's loop and the step together spent 0.29 of a core less with 30 students).  Here
the browser keeps the window itself: the tab gets the lab's chart code once
(``web/live_charts.js`` with uPlot, the library of viser's own chart element, in the
message viser uses to send plotly.js), then per frame one message with the plot rows
that are new since the last frame and the newest row, for all the charts at once.

What a student sees is the same chart: the same series, colours, dashes, titles, axes
and legend (:func:`~.plots.plot_specs`), the same decimated rows of the last ``window``
seconds (the session's :class:`~.frame.Frame`), drawn by the same library.

Only for a view of one tab: a shared view's messages go to every browser and viser
keeps such a message for every browser that connects later, so a shared view keeps
:class:`~.plots.LivePlots` (one view for the whole class costs little); so does a
student's own-controller lab (:mod:`.pair_view`: its rows are matched to the built-in
run's times afresh each frame, which rows sent once would not follow).
"""

from __future__ import annotations

import base64
import contextlib
import json
import secrets
import threading
import weakref
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ._viser_compat import run_javascript
from .plots import PlotSpec, remove_handles
from .session import Frame

WEB = Path(__file__).with_name("web")
#: the JS function a frame's message calls (the bench counts these)
FEED = "afeLabCharts.feed("

_given = weakref.WeakSet()  # the tabs (ClientHandles) that have the chart code
_given_lock = threading.Lock()


def give_client_code(target: Any) -> None:
    """Send a tab the chart code, once (a new tab is a new ClientHandle)."""
    with _given_lock:
        if target in _given:
            return
        _given.add(target)
    run_javascript(target, client_source())


@lru_cache(maxsize=1)
def client_source() -> str:
    """The chart code a tab runs once: uPlot, its CSS and ``live_charts.js``."""
    uplot = (WEB / "uPlot.iife.min.js").read_text(encoding="utf-8")
    css = (WEB / "uPlot.min.css").read_text(encoding="utf-8") + "\n" + \
        (WEB / "live_charts.css").read_text(encoding="utf-8")
    charts = (WEB / "live_charts.js").read_text(encoding="utf-8")
    return ("if (!window.afeLabCharts) {\n" + uplot + "\nvar AFE_CHART_CSS = " +
            json.dumps(css) + ";\n" + charts + "\n}\n")


def chart_columns(specs: list[PlotSpec]) -> list[str]:
    """The trace columns the charts draw, ``t`` first, each once, in order of use."""
    out = ["t"]
    for spec in specs:
        for s in spec.series:
            if s.column != "@wall" and s.column not in out:
                out.append(s.column)
    return out


def chart_definition(specs: list[PlotSpec], window: float, row_period: float,
                     height: int) -> dict[str, Any]:
    """What ``afeLabCharts.define`` takes: the window [s] and its slack (half a logged
    row [s]: the session's window is a whole number of rows, and the browser compares
    times in float32), the columns a row carries and, per chart, its series (``col`` an
    index into the columns, -1 for the wall)."""
    columns = chart_columns(specs)
    charts = []
    for spec in specs:
        series = []
        for s in spec.series:
            d: dict[str, Any] = {
                "label": s.label, "stroke": s.color, "width": s.width,
                "col": -1 if s.column == "@wall" else columns.index(s.column),
                "scale": s.scale}
            if s.dash:
                d["dash"] = list(s.dash)
            series.append(d)
        charts.append({"key": spec.key, "height": height, "series": series,
                       "title": spec.heading})
    return {"window": float(window), "slack": 0.5 * float(row_period), "columns": columns,
            "charts": charts}


def _packed(values: np.ndarray) -> str:
    """float32 little-endian bytes in base64: 5.3 characters a number, NaN and ±∞ kept,
    and a fraction of the cost of writing the numbers as text (which was 0.4 µs each).

    Single precision, as the charts' numbers were on the wire before: a 300-pixel chart,
    and float32 resolves 1 ms at t = 8000 s and 6e-8 of a value."""
    return base64.b64encode(values.astype("<f4").tobytes()).decode("ascii")


class LiveCharts:
    """The charts of :func:`~.plots.plot_specs` in one tab, fed what changed.

    Args:
        target: The tab's viser ``ClientHandle``.
        gui: Its GUI API, inside the container the charts go in.
        specs: The charts.
        frame: The session's frame now (the first rows).
        window: The plot window [s] (the session's).
        row_period: Time between two logged rows [s] (dt × ``sim.log_every``).
        height: A chart's height [px].
    """

    def __init__(self, target: Any, gui: Any, specs: list[PlotSpec], frame: Frame,
                 window: float, row_period: float, height: int = 140) -> None:
        self.target = target
        self.specs = specs
        self.token = secrets.token_hex(8)
        self._token_text = json.dumps(self.token)
        self.columns = chart_columns(specs)
        self.updates = 0
        self._sent_t = -np.inf  # t of the newest row sent as kept (not as the tail)
        self._sent_rows: Any = None  # the frame's rows object last sent
        self._sent_wall: float | None = None
        self._resets = frame.resets
        self._index: tuple[Any, np.ndarray] | None = None
        give_client_code(target)
        self.handles = [gui.add_html(
            f'<div data-afe-chart="{self.token}/{spec.key}" style="min-height:{height}px">'
            "</div>") for spec in specs]
        definition = json.dumps(chart_definition(specs, window, row_period, height))
        run_javascript(target, f"afeLabCharts.define({self._token_text}, {definition});")
        self.update(frame, frame.wall)

    def _column_index(self, frame: Frame) -> np.ndarray:
        idx = frame.columns
        if self._index is None or self._index[0] is not idx:
            self._index = (idx, np.array([idx[c] for c in self.columns], dtype=np.intp))
        return self._index[1]

    def update(self, frame: Frame, wall: float | None) -> bool:
        """Send the rows new since the last update (all of them after a reset) and the
        newest; nothing when nothing changed.  Returns whether a message went."""
        rows = frame.rows
        if rows is self._sent_rows and wall == self._sent_wall and \
                frame.resets == self._resets:
            return False
        cols = self._column_index(frame)
        if len(rows) == 0:
            rows = frame.last[None, :]
        t_col = int(cols[0])
        n = len(rows)
        reset = frame.resets != self._resets or rows[n - 1, t_col] < self._sent_t
        if reset:
            self._sent_t = -np.inf
        # every row but the newest stays in the window (the decimation is aligned to
        # the trace's row count); the newest is shown until the next frame replaces it.
        # Usually one or two rows are new: look back from the end.
        start = n - 1
        sent_t = self._sent_t
        while start > 0 and rows[start - 1, t_col] > sent_t:
            start -= 1
        block = rows[start:, cols]  # the new kept rows, then the newest
        if n - 1 > start:
            self._sent_t = float(rows[n - 2, t_col])
        wall_text = "null" if wall is None or not np.isfinite(wall) else repr(float(wall))
        run_javascript(self.target, f'{FEED}{self._token_text},{len(self.specs)},{int(reset)},'
                       f'"{_packed(block)}",{wall_text});')
        self._sent_rows, self._sent_wall, self._resets = frame.rows, wall, frame.resets
        self.updates += 1
        return True

    def remove(self) -> None:
        remove_handles(self.handles)  # the placeholders
        self.handles = []
        with contextlib.suppress(Exception):
            run_javascript(self.target, f"afeLabCharts.drop({self._token_text});")
