"""The paper's Fig. 6 for any run: :func:`paper_figure` lays out its panels (a) commanded,
estimated and real force; (b) position along the force axis with the wall; (c) the
position axis, desired and actual; (d) its tracking error; (e) the adapted parameters
against their true values; (f) the compliance estimate against the true compliance.
Panels whose data a run does not have (no force loop, no adapted parameter) are left
empty with a note.
"""

from __future__ import annotations

import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ..colours import ESTIMATE, REAL, REFERENCE
from ..trace import Trace
from .decimate import decimate


def paper_figure(trace: Trace, title: str = "") -> go.Figure:
    """The six panels of Fig. 6 for any run (see module docstring)."""
    d = decimate(trace.as_dict())
    t = d["t"]
    axes = [a for a in ("x", "y", "z") if a in d and f"{a}_des" in d]
    force = [a for a in axes if f"f_{a}_des" in d]
    pos = [a for a in axes if a not in force]
    fa = force[0] if force else (axes[0] if axes else "x")
    pa = pos[0] if pos else None
    phis = [c[4:-4] for c in d if c.startswith("phi_") and c.endswith("_hat")]
    fig = make_subplots(
        rows=3, cols=2, shared_xaxes=False, vertical_spacing=0.09, horizontal_spacing=0.09,
        subplot_titles=(
            f"(a) force F_{fa}: commanded, estimated, real [N]",
            f"(b) position {fa} [m]" + (" and the wall" if force else ""),
            f"(c) position {pa}: desired and actual [m]" if pa else "(c) —",
            f"(d) tracking error {pa} [mm]" if pa else "(d) —",
            "(e) adapted parameters: estimate and truth",
            f"(f) compliance Ξ_{fa}: estimate and truth [m/N]" if force else "(f) —",
        ),
    )
    if f"f_{fa}_des" in d:
        fig.add_scatter(x=t, y=d[f"f_{fa}_des"], name=f"F_d{fa}", line={"color": REFERENCE,
                        "dash": "dash"}, row=1, col=1)
    if f"f_{fa}_hat" in d:
        fig.add_scatter(x=t, y=d[f"f_{fa}_hat"], name=f"F̂_{fa} (AFE)",
                        line={"color": ESTIMATE}, row=1, col=1)
    for col, label, color in (("hat_mob", "momentum obs.", "#9467bd"),
                              ("hat_dob", "DOB + J⁻ᵀ", "#8c564b")):
        if f"f_{fa}_{col}" in d:
            fig.add_scatter(x=t, y=d[f"f_{fa}_{col}"], name=f"F̂_{fa} {label}",
                            line={"color": color}, row=1, col=1)
    if f"f_{fa}" in d:
        fig.add_scatter(x=t, y=d[f"f_{fa}"], name=f"F_{fa} (real)", line={"color": REAL},
                        row=1, col=1)
    if fa in d:
        fig.add_scatter(x=t, y=d[fa], name=f"{fa}", line={"color": REAL}, row=1, col=2)
        fig.add_scatter(x=t, y=d[f"{fa}_des"], name=f"{fa}_d", line={"color": REFERENCE,
                        "dash": "dot"}, row=1, col=2)
    if pa:
        fig.add_scatter(x=t, y=d[f"{pa}_des"], name=f"{pa}_d", line={"color": REFERENCE,
                        "dash": "dash"}, row=2, col=1)
        fig.add_scatter(x=t, y=d[pa], name=pa, line={"color": "#2ca02c"}, row=2, col=1)
        fig.add_scatter(x=t, y=1e3 * (d[f"{pa}_des"] - d[pa]), name=f"e_{pa}",
                        line={"color": "#2ca02c"}, row=2, col=2)
    palette = ("#ff7f0e", "#17becf", "#bcbd22", "#e377c2")
    for i, k in enumerate(phis):
        c = palette[i % len(palette)]
        fig.add_scatter(x=t, y=d[f"phi_{k}_hat"], name=f"{k} estimate", line={"color": c},
                        row=3, col=1)
        fig.add_scatter(x=t, y=d[f"phi_{k}_true"], name=f"{k} true",
                        line={"color": c, "dash": "dash"}, row=3, col=1)
    if force:
        fig.add_scatter(x=t, y=d[f"xi_{fa}_hat"], name=f"Ξ̂_{fa}", line={"color": ESTIMATE},
                        row=3, col=2)
        fig.add_scatter(x=t, y=d[f"xi_{fa}_true"], name=f"Ξ_{fa} = 1/K_e",
                        line={"color": REFERENCE, "dash": "dash"}, row=3, col=2)
    for r in (1, 2, 3):
        for c in (1, 2):
            fig.update_xaxes(title_text="t [s]", row=r, col=c)
    fig.update_layout(title=title, height=1000, template="plotly_white",
                      legend={"orientation": "h", "y": -0.06})
    return fig
