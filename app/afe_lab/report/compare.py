"""A run's panels beside a reference run's: each plot's columns from both, the reference
dashed (a student's controller against the built-in law on the same settings)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..config.expressions import evaluate_expression
from ..trace import Trace
from .decimate import decimation_step

_COLORS = ("#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b")


def compare_figure(plots: Sequence[Any], trace: Trace, reference: Trace | None = None,
                   title: str = "", label: str = "yours", reference_label: str = "paper's law"
                   ) -> Any:
    """Stacked panels, one per plot (``.title``, ``.columns``, ``.unit``): each column of
    ``trace`` solid and, with a ``reference``, the same column of it dashed."""
    from plotly.subplots import make_subplots

    rows = max(len(plots), 1)
    fig = make_subplots(rows=rows, cols=1, vertical_spacing=0.25 / rows,
                        subplot_titles=[p.title + (f" [{p.unit}]" if p.unit else "")
                                        for p in plots] or ["—"])
    for run, dash, suffix in ((trace, "solid", f" ({label})" if reference else ""),
                              (reference, "dash", f" ({reference_label})")):
        if run is None or not len(run):
            continue
        data = run.as_dict()
        step = decimation_step(len(data["t"]))
        t = data["t"][::step]
        for r, plot in enumerate(plots, start=1):
            for i, col in enumerate(plot.columns):
                try:
                    y = evaluate_expression(col, data)[::step]
                except ValueError:
                    continue
                fig.add_scatter(x=t, y=y, name=col + suffix, row=r, col=1,
                                legendgroup=str(r),
                                line={"color": _COLORS[i % len(_COLORS)], "dash": dash})
    for r in range(1, rows + 1):
        fig.update_xaxes(title_text="t [s]", row=r, col=1)
    fig.update_layout(title=title, height=300 * rows + 100, template="plotly_white")
    return fig
