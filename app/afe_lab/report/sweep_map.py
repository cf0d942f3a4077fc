"""The map of a sweep (``map.html``): a metric over the first two grid keys (a
slider walks the others), diverged points marked, the simulated stability boundary and
the boundary of condition (12) drawn; and how the simulated stability compares with (12)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from ..config.values import format_cell, point_id


class Axis(Protocol):
    """A grid axis as the map needs it (:class:`afe_lab.sweep.grid.Axis` is one)."""

    key: str
    values: tuple[Any, ...]
    log: bool

DEFAULT_METRIC = "force_rms_error"
COND_COLOUR = "#ff7f0e"  # condition (12) on the map
#: Statuses of a row: a run that reached its end time, one that diverged, one that raised.
STATUSES = ("completed", "diverged", "error")
#: Statuses kept by ``--resume`` (an error is tried again).
FINISHED = ("completed", "diverged")


def _axis_coords(axis: Axis) -> tuple[list[float], dict[str, Any], str]:
    """Plot coordinates of an axis's values, the plotly axis settings, and its title."""
    vals = list(axis.values)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals)
    if numeric and axis.log and all(v > 0 for v in vals):
        coords = [math.log10(v) for v in vals]
        ticks = {"tickmode": "array", "tickvals": coords,
                 "ticktext": [f"{v:.3g}" for v in vals]}
        if len(vals) > 12:
            step = math.ceil(len(vals) / 10)
            ticks = {"tickmode": "array", "tickvals": coords[::step],
                     "ticktext": [f"{v:.3g}" for v in vals[::step]]}
        return coords, ticks, f"{axis.key} (log scale)"
    if numeric:
        return [float(v) for v in vals], {}, axis.key
    return (list(map(float, range(len(vals)))),
            {"tickmode": "array", "tickvals": list(range(len(vals))),
             "ticktext": [format_cell(v) for v in vals]}, axis.key)


def _finite(value: Any) -> float | None:
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return float(value)
    return None


def map_summary(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """How the simulated stability compares with condition (12) over a set of rows."""
    stat = {s: sum(1 for r in rows if r.get("status") == s) for s in STATUSES}
    with_cond = [r for r in rows if r.get("cond12_satisfied") is not None
                 and r.get("status") in FINISHED]
    ok_cond = [r for r in with_cond if r["cond12_satisfied"]]
    stable_violating = [r for r in with_cond
                        if r["status"] == "completed" and not r["cond12_satisfied"]]
    diverged_ok = [r for r in ok_cond if r["status"] == "diverged"]
    margins = [m for r in with_cond if r["status"] == "completed"
               and (m := _finite(r.get("cond12_margin"))) is not None]
    return {
        "points": len(rows), **stat,
        "cond12_satisfied": len(ok_cond),
        "stable_violating_cond12": len(stable_violating),
        "diverged_satisfying_cond12": len(diverged_ok),
        "min_stable_margin": min(margins) if margins else None,
    }


def summary_text(s: Mapping[str, Any]) -> str:
    parts = [f"{s['points']} points: {s['completed']} completed, {s['diverged']} diverged"
             + (f", {s['error']} errors" if s["error"] else "")]
    parts.append(f"condition (12) holds at {s['cond12_satisfied']}")
    if s["completed"]:
        parts.append(f"stable although (12) fails: {s['stable_violating_cond12']}")
    if s["diverged_satisfying_cond12"]:
        parts.append(f"diverged although (12) holds: {s['diverged_satisfying_cond12']}")
    if s["min_stable_margin"] is not None:
        m = s["min_stable_margin"]
        parts.append(f"smallest K_p/required among stable points: {m:.3g}"
                     + (f" (stable {1 / m:.3g}× beyond (12))" if m < 1 else ""))
    return "; ".join(parts)


def map_figure(rows: Sequence[Mapping[str, Any]], axes: Sequence[Axis],
               metric: str = DEFAULT_METRIC, title: str = "", note: str = "") -> Any:
    """The plotly figure of map.html (see the module docstring)."""
    import plotly.graph_objects as go

    keys = [a.key for a in axes]
    by_id = {point_id(r, keys): r for r in rows}
    summary = summary_text(map_summary(rows))
    fig = go.Figure()
    values_all = [v for r in rows if r.get("status") == "completed"
                  and (v := _finite(r.get(metric))) is not None]
    positive = [v for v in values_all if v > 0]
    logc = bool(positive) and len(positive) == len(values_all) and \
        max(positive) / min(positive) >= 100.0

    def colour(v: float | None) -> float | None:
        if v is None:
            return None
        return math.log10(v) if logc else v

    def hover(r: Mapping[str, Any] | None, point: Mapping[str, Any]) -> str:
        lines = [f"{k} = {format_cell(point[k])}" for k in keys]
        if r is None:
            return "<br>".join([*lines, "not run"])
        lines.append(f"status: {r.get('status')}")
        v = _finite(r.get(metric))
        lines.append(f"{metric} = {v:.4g}" if v is not None else f"{metric}: —")
        m = _finite(r.get("cond12_margin"))
        if m is not None:
            lines.append(f"K_p / required (12) = {m:.3g}")
        if r.get("status") != "completed":
            lines.append(str(r.get("message", ""))[:120])
        return "<br>".join(lines)

    x_axis = axes[0]
    xc, xticks, xtitle = _axis_coords(x_axis)
    if len(axes) == 1:
        _one_axis(fig, rows, x_axis, xc, metric, logc, hover, by_id)
        fig.update_xaxes(title_text=xtitle, **xticks)
        fig.update_yaxes(title_text=metric, type="log" if logc else "linear")
        visible_sets: list[list[bool]] = []
        slices: list[str] = []
    else:
        y_axis = axes[1]
        yc, yticks, ytitle = _axis_coords(y_axis)
        rest = axes[2:]
        combos = list(itertools.product(*(a.values for a in rest))) or [()]
        visible_sets = []
        slices = []
        for s, combo in enumerate(combos):
            start = len(fig.data)
            fixed = dict(zip([a.key for a in rest], combo, strict=True))
            z, text, cond, stable = [], [], [], []
            div_x, div_y, div_t, err_x, err_y, err_t, ok_x, ok_y = ([] for _ in range(8))
            for j, yv in enumerate(y_axis.values):
                zr, tr, cr, sr = [], [], [], []
                for i, xv in enumerate(x_axis.values):
                    point = {x_axis.key: xv, y_axis.key: yv, **fixed}
                    r = by_id.get(point_id(point, keys))
                    status = r.get("status") if r else None
                    zr.append(colour(_finite(r.get(metric))) if status == "completed" else None)
                    tr.append(hover(r, point))
                    m = _finite(r.get("cond12_margin")) if r else None
                    cr.append(math.log10(m) if m is not None and m > 0 else None)
                    sr.append(1.0 if status == "completed" else 0.0 if status == "diverged"
                              else None)
                    if status == "diverged":
                        div_x.append(xc[i]), div_y.append(yc[j]), div_t.append(tr[-1])
                    elif status == "error":
                        err_x.append(xc[i]), err_y.append(yc[j]), err_t.append(tr[-1])
                    if r and r.get("cond12_satisfied") is True:
                        ok_x.append(xc[i]), ok_y.append(yc[j])
                z.append(zr), text.append(tr), cond.append(cr), stable.append(sr)
            first = s == 0
            fig.add_trace(go.Heatmap(
                x=xc, y=yc, z=z, text=text, hovertemplate="%{text}<extra></extra>",
                colorscale="Viridis", visible=first, hoverongaps=False,
                colorbar={"title": {"text": f"log10 {metric}" if logc else metric}},
                name=metric, showlegend=False))
            fig.add_trace(go.Scatter(
                x=div_x, y=div_y, mode="markers", name="diverged", visible=first,
                marker={"symbol": "x", "color": "crimson", "size": 11,
                        "line": {"width": 1, "color": "white"}},
                text=div_t, hovertemplate="%{text}<extra></extra>", showlegend=first))
            fig.add_trace(go.Scatter(
                x=err_x, y=err_y, mode="markers", name="error (run raised)", visible=first,
                marker={"symbol": "square-open", "color": "grey", "size": 11},
                text=err_t, hovertemplate="%{text}<extra></extra>", showlegend=first))
            fig.add_trace(go.Scatter(
                x=ok_x, y=ok_y, mode="markers", name="condition (12) holds", visible=first,
                marker={"symbol": "circle-open", "color": COND_COLOUR, "size": 9,
                        "line": {"width": 2}},
                hoverinfo="skip", showlegend=first))
            if _has_level(cond, 0.0) and len(xc) > 1 and len(yc) > 1:
                fig.add_trace(go.Contour(
                    x=xc, y=yc, z=cond, visible=first, showscale=False, hoverinfo="skip",
                    contours={"start": 0.0, "end": 0.0, "size": 1.0, "coloring": "lines"},
                    colorscale=[[0, COND_COLOUR], [1, COND_COLOUR]], line={"width": 3},
                    name="boundary of (12): K_p = required", showlegend=first))
            if _has_level(stable, 0.5) and len(xc) > 1 and len(yc) > 1:
                fig.add_trace(go.Contour(
                    x=xc, y=yc, z=stable, visible=first, showscale=False, hoverinfo="skip",
                    contours={"start": 0.5, "end": 0.5, "size": 1.0, "coloring": "lines"},
                    colorscale=[[0, "black"], [1, "black"]],
                    line={"width": 2, "dash": "dash"},
                    name="simulated stability boundary", showlegend=first))
            visible_sets.append([start, len(fig.data)])
            slices.append(", ".join(f"{k} = {format_cell(v)}" for k, v in fixed.items()))
        fig.update_xaxes(title_text=xtitle, showgrid=False, **xticks)
        fig.update_yaxes(title_text=ytitle, showgrid=False, **yticks)
        if len(combos) > 1:
            n = len(fig.data)
            steps = []
            for (a, b), label in zip(visible_sets, slices, strict=True):
                vis = [a <= k < b for k in range(n)]
                steps.append({"method": "update", "args": [{"visible": vis}], "label": label})
            fig.update_layout(sliders=[{"active": 0, "steps": steps, "y": -0.12,
                                        "currentvalue": {"prefix": "slice: "}}])
    header = title or metric
    fig.update_layout(
        title={"text": f"{header}<br><sup>{_wrap(summary + (' — ' + note if note else ''))}"
                       "</sup>"},
        template="plotly_white", plot_bgcolor="#d9d9d9", height=760, margin={"t": 120},
        legend={"orientation": "h", "y": -0.18 if len(axes) > 2 else -0.12},
    )
    return fig


def _wrap(text: str, width: int = 120) -> str:
    """Break a '; '-separated summary into lines for a plotly title."""
    lines: list[str] = []
    for part in text.split("; "):
        if lines and len(lines[-1]) + len(part) + 2 <= width:
            lines[-1] += "; " + part
        else:
            lines.append(part)
    return "<br>".join(lines)


def _has_level(z: list[list[float | None]], level: float) -> bool:
    vals = [v for row in z for v in row if v is not None]
    return bool(vals) and min(vals) < level < max(vals)


def _one_axis(fig: Any, rows: Sequence[Mapping[str, Any]], axis: Axis, xc: list[float],
              metric: str, logc: bool, hover: Callable[..., str],
              by_id: Mapping[tuple[str, ...], Mapping[str, Any]]) -> None:
    import plotly.graph_objects as go

    xs, ys, ts = [], [], []
    div, err, ok = [], [], []
    for i, v in enumerate(axis.values):
        point = {axis.key: v}
        r = by_id.get(point_id(point, [axis.key]))
        if r is None:
            continue
        y = _finite(r.get(metric))
        if r.get("status") == "completed" and y is not None:
            xs.append(xc[i]), ys.append(y), ts.append(hover(r, point))
        elif r.get("status") == "diverged":
            div.append((xc[i], hover(r, point)))
        elif r.get("status") == "error":
            err.append((xc[i], hover(r, point)))
        if r.get("cond12_satisfied") is True and y is not None:
            ok.append((xc[i], y))
    base = min(ys) if ys else 0.0
    fig.add_trace(go.Scatter(x=xs, y=ys, text=ts, mode="lines+markers", name=metric,
                             hovertemplate="%{text}<extra></extra>"))
    for pts, name, symbol, color in ((div, "diverged", "x", "crimson"),
                                     (err, "error (run raised)", "square-open", "grey")):
        fig.add_trace(go.Scatter(x=[p[0] for p in pts], y=[base] * len(pts),
                                 text=[p[1] for p in pts], mode="markers", name=name,
                                 marker={"symbol": symbol, "color": color, "size": 12},
                                 hovertemplate="%{text}<extra></extra>"))
    fig.add_trace(go.Scatter(x=[p[0] for p in ok], y=[p[1] for p in ok], mode="markers",
                             name="condition (12) holds", hoverinfo="skip",
                             marker={"symbol": "circle-open", "color": COND_COLOUR,
                                     "size": 14}))


def write_map_html(path: str | Path, rows: Sequence[Mapping[str, Any]], axes: Sequence[Axis],
                   metric: str = DEFAULT_METRIC, title: str = "", note: str = "") -> None:
    """map.html: standalone (plotly.js inlined, opens offline)."""
    fig = map_figure(rows, axes, metric, title, note)
    fig.write_html(str(path), include_plotlyjs=True, full_html=True)

