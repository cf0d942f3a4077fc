"""The lessons' plots in a report: each ``[[lesson.plots]]`` entry a panel of its columns
(or expressions over columns) against time."""

from __future__ import annotations

from typing import Any

from ..colours import REFERENCE, column_colour
from ..config.expressions import evaluate_expression
from ..trace import Trace
from .decimate import decimation_step


def plots_figure(plots: list[Any], trace: Trace, title: str = "") -> Any:
    """The lesson's [[lesson.plots]] as stacked panels (one per plot)."""
    from plotly.subplots import make_subplots

    rows = max(len(plots), 1)
    fig = make_subplots(rows=rows, cols=1, shared_xaxes=False, vertical_spacing=0.25 / rows,
                        subplot_titles=[p.title + (f" [{p.unit}]" if p.unit else "")
                                        for p in plots] or ["—"])
    if not len(trace):
        return fig
    data = trace.as_dict()
    step = decimation_step(len(data["t"]))
    t = data["t"][::step]
    for r, plot in enumerate(plots, start=1):
        for col in plot.columns:
            try:
                y = evaluate_expression(col, data)[::step]
            except ValueError:
                continue
            colour = column_colour(col)  # one colour per quantity (afe_lab.colours)
            line: dict[str, str] = {}
            if colour is not None:
                line = {"color": colour, "dash": "dash" if colour == REFERENCE else "solid"}
            fig.add_scatter(x=t, y=y, name=col, row=r, col=1, legendgroup=str(r), line=line)
        fig.update_xaxes(title_text="t [s]", row=r, col=1)
    fig.update_layout(title=title or "Lesson plots", height=320 * rows + 80,
                      template="plotly_white")
    return fig

