"""Bode plots of the force estimator and the force loop (Fig. 10b): measured (the
equivalent LTI system of a step response) against predicted (the linearised loop)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..analysis.bandwidth_metrics import bode_data
from ..trace import Trace


def bode_figure(trace: Trace, scenario: Any, kind: str, title: str = "") -> Any:
    """Plotly Bode plot: measured (equivalent LTI of the step) and predicted (linearised)."""
    from plotly.subplots import make_subplots

    bd = bode_data(trace, scenario, kind)
    name = "force estimator (AFE)" if kind == "afe" else "force loop"
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08,
                        subplot_titles=(f"{name}: |H(jω)| [dB]", "phase [deg]"))
    if bd is None:
        fig.update_layout(title=title or f"Bode plot of the {name}: no step in this run")
        return fig
    w = bd["omega"]
    colors = {"measured": "#d62728", "predicted": "black"}
    for which in ("measured", "predicted"):
        for o, h in bd[which].items():
            dash = "solid" if which == "measured" else "dash"
            label = f"{o} / {bd['input']} ({which})"
            col = colors[which] if o.endswith("_hat") or kind == "afe" else (
                "#1f77b4" if which == "measured" else "#555555")
            fig.add_scatter(x=w, y=20 * np.log10(np.maximum(np.abs(h), 1e-12)), name=label,
                            line={"color": col, "dash": dash}, row=1, col=1)
            fig.add_scatter(x=w, y=np.degrees(np.unwrap(np.angle(h))), name=label,
                            line={"color": col, "dash": dash}, showlegend=False, row=2, col=1)
    fig.add_hline(y=-3.0103, line={"color": "#999", "dash": "dot"}, row=1, col=1)
    fig.update_xaxes(type="log", title_text="ω [rad/s]", row=2, col=1)
    fig.update_xaxes(type="log", row=1, col=1)
    fig.update_layout(title=title or f"Bode plot of the {name} (Fig. 10b)", height=650,
                      template="plotly_white", legend={"orientation": "h", "y": -0.15})
    return fig

