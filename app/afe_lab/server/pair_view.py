"""The view of a :class:`~.pair_session.PairSession` (``afe-lab serve --controller``): the
lab's view (:class:`~.view.LabView`: panel, scene and plots of the built-in run) with
the student's run drawn beside it.

* :func:`pair_plot_specs` — the lab's charts, each force chart with the student's F̂
  (orange) and real F (purple) beside the built-in AFE's F̂ (red) and real F (blue), each
  force-axis position chart with the student's tool position, the compliance chart with
  the student's Ξ̂;
* :func:`student_html` — the "your controller" block at the top of the plots: which file
  and class run (and which version), the CPU per step of each run, and the last failure
  with its file and line (red) and what runs meanwhile;
* :class:`PairView` — both, refreshed at the view's text rate.
"""

from __future__ import annotations

import html
from dataclasses import replace
from pathlib import Path
from typing import Any

from ._viser_compat import WakeBatch
from .frame import Frame
from .pair_session import PairFrame, yours
from .plots import LivePlots, PlotSpec, SeriesSpec, plot_specs
from .view import LabView

#: the student's run: its F̂ and Ξ̂ orange, its real F and tool position purple (none of
#: the built-in run's colours, :mod:`.plots`)
STUDENT_ESTIMATE, STUDENT_FORCE = "#ff7f0e", "#9467bd"


def pair_plot_specs(sim: Any, student_columns: set[str]) -> list[PlotSpec]:
    """:func:`~.plots.plot_specs` of the built-in run with the student's series added
    (those of ``student_columns``, the frame's column names that hold them)."""
    specs = []
    for spec in plot_specs(sim):
        extra: list[SeriesSpec] = []
        for s in spec.series:
            col = s.column
            if spec.key.startswith("force_") and s.label.startswith("F_") and \
                    s.label.endswith(" real"):
                extra.append(SeriesSpec(f"{s.label} (yours)", yours(col), STUDENT_FORCE,
                                        width=2.0))
            elif spec.key.startswith("force_") and "(AFE)" in s.label:
                extra.append(SeriesSpec(s.label.replace("(AFE)", "(yours)"), yours(col),
                                        STUDENT_ESTIMATE, width=1.6))
            elif spec.key.startswith("pos_") and s.label.endswith(" tool") and \
                    spec.title.endswith(("wall", "rest")):
                extra.append(SeriesSpec(f"{s.label} (yours)", yours(col), STUDENT_FORCE))
            elif spec.key.startswith("xi_") and s.label.startswith("Ξ̂"):
                extra.append(SeriesSpec(f"{s.label} (yours)", yours(col), STUDENT_ESTIMATE,
                                        scale=s.scale))
        extra = [s for s in extra if s.column in student_columns]
        if extra:
            spec = replace(spec, series=spec.series + tuple(extra),
                           title=spec.title.replace(": desired, estimated, real",
                                                    ": yours beside the built-in AFE"))
        specs.append(spec)
    return specs


def student_html(f: PairFrame, path: Path | None = None) -> str:
    """The "your controller" block for a frame (``path``: the student's file, shown by its
    name in the error line)."""
    role = f.student_role
    head = (f"<b>Your {role}</b>: <code>{html.escape(f.student_label)}</code>"
            f" · version {f.student_version}")
    if f.student_us > 0:
        head += (f"<br><small>CPU per 1 ms step: yours {f.student_us:.0f} µs, the built-in "
                 f"law {f.reference_us:.0f} µs</small>")
    legend = (f"<small><b style='color:{STUDENT_ESTIMATE}'>F̂ yours</b>, <b "
              f"style='color:{STUDENT_FORCE}'>F real yours</b> beside the built-in AFE's "
              "<b style='color:#d62728'>F̂</b> and <b style='color:#1f77b4'>F real</b>: two "
              "simulations on the same settings. Save the file: the lab reloads it."
              "</small>")
    body = ""
    if f.error:
        text = f.error
        if path is not None:
            text = text.replace(str(path), path.name)
        if f.error_is_load:
            then = (f"version {f.student_version} keeps running; fix it and save.")
        elif f.student_status == "error":
            then = "the built-in law goes on alone; fix it and save."
        else:
            then = (f"version {f.student_version}, the last good one, runs meanwhile; fix "
                    "it and save.")
        body = ("<div style='color:#c92a2a;font-family:monospace;white-space:pre-wrap;"
                "word-break:break-word;margin-top:3px'>✖ " + html.escape(text) + "</div>"
                f"<small>{html.escape(then)}</small>")
    elif f.student_status == "diverged":
        body = (f"<div style='color:#c92a2a'>✖ {html.escape(f.student_message)}</div>"
                "<small>Press Reset, or save a new version.</small>")
    else:
        body = "<span style='color:#2b8a3e'>● running</span>"
    return ("<div style='font-size:0.85em;line-height:1.4;border-left:4px solid "
            f"{STUDENT_ESTIMATE};padding-left:6px;margin-bottom:4px'>{head}<br>{body}<br>"
            f"{legend}</div>")


class PairView(LabView):
    """A :class:`~.view.LabView` of a :class:`~.pair_session.PairSession`: the "your
    controller" block above the charts, the student's series in them."""

    student: Any = None

    def build_plots(self, gui: Any, frame: Frame) -> None:
        session: Any = self.session
        self._student_text = student_html(frame, session.source.path) \
            if isinstance(frame, PairFrame) else ""
        self.student = gui.add_html(self._student_text)
        mine = {c for c in frame.columns if c.endswith(yours(""))}
        # viser's uPlot elements, each frame's whole window: a pair frame matches the
        # student's rows to the built-in run's times afresh each frame, which rows sent
        # once (LiveCharts) would not follow; one student's own lab, the cost is small
        self.plots = LivePlots(gui, pair_plot_specs(session.sim, mine), frame, frame.wall)

    def publish(self, wakes: WakeBatch | None = None, wait_s: float = 0.0) -> bool:
        if super().publish(wakes, wait_s):
            return True
        with self.lock:
            if self.closed or self.session is None or self.student is None:
                return False
            frame = self.session.latest_frame()
            if not isinstance(frame, PairFrame):
                return False
            text = student_html(frame, self.session.source.path)  # type: ignore[attr-defined]
            if text != self._student_text:
                self._student_text = text
                self.student.content = text
        return False

    def _teardown(self) -> None:
        super()._teardown()
        self.student = None

    def close(self, remove_widgets: bool = False) -> None:
        super().close(remove_widgets)
        self.student = None
