"""The live plots: uPlot charts (viser's ``add_uplot``) over a sliding window.

Measured on this stack: re-sending a plotly figure costs 3–4 ms and 173 kB per
update and keeps the browser's main thread 73–83 % busy at 30 Hz; a uPlot update
costs 0.09 ms.  Each chart gets the decimated rows of the last ~10 s (about 250
points per series) at the publisher's rate.

:func:`plot_specs` (which charts, which columns) and :func:`plot_arrays` are pure
and tested headless; :class:`LivePlots` binds them to a viser GUI.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..colours import ESTIMATE, REAL, REFERENCE, rgba
from ._viser_compat import assign
from .session import Frame

GREEN, GREY = "#2ca02c", "#888888"

#: The plots' numbers on the wire (viser sends arrays as typed binary buffers).
WIRE_DTYPE = np.float32
PALETTE = ("#ff7f0e", "#17becf", "#9467bd", "#e377c2", "#8c564b", "#bcbd22")


@dataclass(frozen=True)
class SeriesSpec:
    label: str
    column: str  # a trace column, or "@wall" for the wall position
    color: str
    dash: tuple[float, ...] | None = None
    width: float = 1.6
    scale: float = 1.0  # plotted value = column × scale (Ξ in mm/N: readable ticks)


@dataclass(frozen=True)
class PlotSpec:
    key: str
    title: str
    unit: str
    series: tuple[SeriesSpec, ...]

    @property
    def heading(self) -> str:
        """The chart's title with its unit, as the lab shows it."""
        return self.title + (f" [{self.unit}]" if self.unit else "")


def plot_specs(sim: Any) -> list[PlotSpec]:
    """The charts of the lab for a simulation's robot, axes and parameters."""
    cols = set(sim.columns)
    specs: list[PlotSpec] = []
    force = [sim.task_axes[k] for k in sim.force_axes]
    env_kind = sim.scenario.get("environment.type")
    env_axis = sim.scenario.get("environment.axis")
    for a in force:
        # real F wide and pale underneath, F̂ on it, F_d dashed on top: all three stay
        # visible when they agree
        series = [SeriesSpec(f"F_{a} real", f"f_{a}", rgba(REAL, 0.55), width=4.0),
                  SeriesSpec(f"F̂_{a} (AFE)", f"f_{a}_hat", ESTIMATE, width=1.6),
                  SeriesSpec(f"F_d{a}", f"f_{a}_des", REFERENCE, (5.0, 4.0), width=1.2)]
        specs.append(PlotSpec(f"force_{a}", f"Force along {a}: desired, estimated, real",
                              "N", tuple(s for s in series if s.column in cols)))
    for a in sim.task_axes:
        if a not in force:
            continue
        series = [SeriesSpec(f"{a} tool", a, REAL), SeriesSpec(f"{a}_d", f"{a}_des", REFERENCE,
                                                               (2.0, 3.0))]
        title = f"Position {a}"
        if env_kind == "wall" and env_axis == a:
            series.append(SeriesSpec(f"wall {a}_e", "@wall", GREY, (8.0, 3.0)))
            title = f"Position {a} vs the wall"
        elif env_kind == "spring" and env_axis == a:
            series.append(SeriesSpec(f"spring rest {a}_e", "@wall", GREY, (8.0, 3.0)))
            title = f"Position {a} vs the spring's rest"
        specs.append(PlotSpec(f"pos_{a}", title, "m", tuple(series)))
    for a in sim.task_axes:
        if a in force:
            continue
        specs.append(PlotSpec(f"pos_{a}", f"Position {a}: desired vs actual", "m", (
            SeriesSpec(f"{a}_d", f"{a}_des", REFERENCE, (6.0, 4.0)),
            SeriesSpec(f"{a} tool", a, GREEN))))
    for a in force:
        specs.append(PlotSpec(f"xi_{a}", f"Compliance Ξ̂_{a} vs 1/K_e", "mm/N", (
            SeriesSpec(f"Ξ̂_{a}", f"xi_{a}_hat", ESTIMATE, scale=1e3),
            SeriesSpec("1/K_e", f"xi_{a}_true", REFERENCE, (6.0, 4.0), scale=1e3))))
    if sim.adapted_names:
        series = []
        for i, name in enumerate(sim.adapted_names):
            c = PALETTE[i % len(PALETTE)]
            series.append(SeriesSpec(f"{name} estimate", f"phi_{name}_hat", c))
            series.append(SeriesSpec(f"{name} true", f"phi_{name}_true", c, (6.0, 4.0)))
        specs.append(PlotSpec("phi", "Parameter estimates vs truth", "", tuple(series)))
    return specs


def plot_arrays(spec: PlotSpec, frame: Frame, wall: float | None,
                columns: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """x = t, then one array per series, from a frame's decimated rows.

    ``columns`` (:func:`frame_columns` of the same frame) lets several charts share one
    column-major copy of the rows instead of each copying its own columns."""
    rows = frame.rows
    idx = frame.columns
    if len(rows) < 2:  # uPlot wants at least two points
        base = np.vstack([frame.last, frame.last]) if len(rows) == 0 else np.vstack([rows, rows])
        columns = np.ascontiguousarray(base.T, dtype=np.float64)
        t = np.array([frame.t, frame.t + 1e-3])
    else:
        if columns is None:
            columns = np.ascontiguousarray(rows.T, dtype=np.float64)
        t = columns[idx["t"]]
    out = [t]
    for s in spec.series:
        if s.column == "@wall":
            out.append(np.full(len(t), np.nan if wall is None else wall, dtype=t.dtype))
        elif s.scale != 1.0:
            out.append(columns[idx[s.column]] * columns.dtype.type(s.scale))
        else:
            out.append(columns[idx[s.column]])
    return tuple(out)


def frame_columns(frame: Frame, dtype: Any = np.float64) -> np.ndarray | None:
    """The frame's plot rows as contiguous columns (columns × rows), or None when there
    are too few rows to plot."""
    if len(frame.rows) < 2:
        return None
    return np.ascontiguousarray(frame.rows.T, dtype=dtype)


class LivePlots:
    """One uPlot chart per :class:`PlotSpec`, inside the current GUI container."""

    def __init__(self, gui: Any, specs: list[PlotSpec], frame: Frame, wall: float | None,
                 height: int = 140) -> None:
        self.specs = specs
        self.handles = []
        self.updates = 0
        for spec in specs:
            series = [{"label": "t [s]"}]
            for s in spec.series:
                d: dict[str, Any] = {"label": s.label, "stroke": s.color, "width": s.width,
                                     "points": {"show": False}}
                if s.dash:
                    d["dash"] = s.dash
                series.append(d)
            self.handles.append(gui.add_uplot(
                data=plot_arrays(spec, frame, wall),
                series=tuple(series),
                title=spec.heading,
                scales={"x": {"time": False}},
                axes=({"label": "t [s]", "size": 32, "labelSize": 14},
                      {"size": 52}),
                legend={"show": True, "live": False},
                cursor={"show": False},
                height=height,
            ))

    def update(self, frame: Frame, wall: float | None) -> bool:
        # one copy of the rows for every chart, in single precision: the browser draws
        # 300-pixel charts (float32 resolves 1 ms at t = 8000 s, 6e-8 of a value), and
        # half the bytes halve what viser compresses and sends for every student
        columns = frame_columns(frame, WIRE_DTYPE)
        for spec, handle in zip(self.specs, self.handles, strict=True):
            assign(handle, "data", plot_arrays(spec, frame, wall, columns))
        self.updates += 1
        return True

    def remove(self) -> None:
        remove_handles(self.handles)
        self.handles = []


def remove_handles(handles: list[Any]) -> None:
    """Remove viser GUI handles, each at most once (a closed tab's are gone already)."""
    for h in handles:
        with contextlib.suppress(Exception):
            h.remove()
