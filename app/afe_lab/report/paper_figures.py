"""Figures of the paper that need more than one run or a derived signal: Fig. 10a (three
step responses overlaid, under the paper's stated conditions and on the rigid arm),
Fig. 3b (the PHANToM's x speed tracking) and condition (6) along a run — named figures
of the lessons' reports."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..analysis.excitation import excitation_along
from ..analysis.paper_runs import fig10_steps
from ..trace import Trace
from .decimate import decimation_step

COLOURS = ("#d62728", "#1f77b4", "#2ca02c")


def fig10a_figure(trace: Trace | None = None, scenario: Any = None) -> Any:
    """Fig. 10a: the estimator's and the two force loops' step responses (normalised),
    with the paper's flexible joints (K_m = 1e4) and noise (solid), with joints a hundred
    times stiffer (dashed) and on the rigid, noise-free arm (dotted); the legend gives
    each one's measured and predicted bandwidth beside the paper's."""
    import plotly.graph_objects as go

    fig = go.Figure()
    for runs, dash, tag in ((fig10_steps("flexible"), "solid", "K_m = 1e4 + noise"),
                            (fig10_steps("stiff joints"), "dash", "K_m = 1e6 + noise"),
                            (fig10_steps("rigid"), "dot", "rigid")):
        for colour, run in zip(COLOURS, runs, strict=True):
            keep = run.t <= (0.1 if run.kind == "afe" else 3.0)
            t, y = run.t[keep], run.response[keep]
            step = decimation_step(len(t))
            fig.add_scatter(
                x=t[::step], y=y[::step], line={"color": colour, "dash": dash},
                name=(f"{run.label}, {tag}: {run.measured_rad_s:.3g} rad/s measured, "
                      f"{run.predicted_rad_s:.3g} predicted (paper {run.paper_rad_s:g})"))
    fig.update_xaxes(type="log", title_text="time after the step [s]")
    fig.update_yaxes(title_text="response / step size")
    fig.update_layout(title="Fig. 10a: step responses of the force estimator and the force "
                      "loops (solid: flexible joints K_m = 1e4 N·m/rad and noise; dashed: "
                      "K_m = 1e6; dotted: rigid, noise-free)", height=640,
                      template="plotly_white", legend={"orientation": "h", "y": -0.25})
    return fig


def speed_tracking_figure(trace: Trace, scenario: Any = None) -> Any:
    """Fig. 3b: the tool's speed on the position-controlled axes, ṗ = J(q) q̇ from the
    logged joints, against the desired ṗ_d (the derivative of the logged p_d)."""
    import plotly.graph_objects as go

    from ..config.scenario import scenario_robot
    from ..model.robot import RobotModel

    fig = go.Figure()
    if not len(trace) or scenario is None:
        fig.update_layout(title="Fig. 3b: speed tracking — no run")
        return fig
    d = trace.as_dict()
    model = RobotModel(scenario_robot(scenario))
    n = model.n
    q = np.column_stack([d[f"q_{i}"] for i in range(1, n + 1)])
    qd = np.column_stack([d[f"qd_{i}"] for i in range(1, n + 1)])
    step = decimation_step(len(d["t"]))
    rows = np.arange(0, len(d["t"]), step)
    pdot = np.array([model.jacobian(q[k]) @ qd[k] for k in rows])
    axes = list(model.definition.task_axes)
    force = [a for a in axes if f"f_{a}_des" in d]
    for i, a in enumerate(axes):
        if a in force:
            continue
        desired = np.gradient(d[f"{a}_des"], d["t"])
        fig.add_scatter(x=d["t"][rows], y=desired[rows], name=f"ṗ_d{a} (desired)",
                        line={"color": "black", "dash": "dash"})
        fig.add_scatter(x=d["t"][rows], y=pdot[:, i], name=f"ṗ_{a} = (J q̇)_{a}",
                        line={"color": "#1f77b4"})
    fig.update_xaxes(title_text="t [s]")
    fig.update_yaxes(title_text="speed [m/s]")
    fig.update_layout(title="Fig. 3b: end-effector speed tracking", height=420,
                      template="plotly_white", legend={"orientation": "h", "y": -0.2})
    return fig


def excitation_figure(trace: Trace, scenario: Any = None, window_s: float = 2.0) -> Any:
    """Condition (6) along the run: the normalised λ_min of ∫AᵀA over a sliding window of
    ``window_s`` seconds (0: a combination of the unknowns makes no torque), beside the
    adapted parameters' relative errors."""
    from plotly.subplots import make_subplots

    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.12,
                        subplot_titles=(f"condition (6) over a {window_s:g} s window: "
                                        "normalised λ_min of ∫AᵀA, A = [Y, Jᵀ]",
                                        "adapted parameters: (φ̂ − φ)/φ"))
    if not len(trace) or scenario is None:
        return fig
    ex = excitation_along(trace, scenario, window_s=window_s, step_s=0.05, stride=2)
    fig.add_scatter(x=ex.t, y=ex.min_eig_normalized, name="normalised λ_min",
                    line={"color": "#d62728"}, row=1, col=1)
    d = trace.as_dict()
    step = decimation_step(len(d["t"]))
    for i, col in enumerate(c for c in d if c.startswith("phi_") and c.endswith("_hat")):
        true = d[col.replace("_hat", "_true")]
        rel = (d[col] - true) / np.maximum(np.abs(true), 1e-12)
        fig.add_scatter(x=d["t"][::step], y=rel[::step], name=col[4:-4],
                        line={"color": COLOURS[i % len(COLOURS)]}, row=2, col=1)
    fig.update_xaxes(title_text="t [s]", row=2, col=1)
    fig.update_layout(title=f"Persistency of excitation, unknowns {', '.join(ex.names)}",
                      height=600, template="plotly_white")
    return fig
