"""What the publisher draws from a session: a :class:`Frame` (copied under the session's
lock), the :class:`Event` notifications, and :func:`recent_rows` (the decimated plot
window read straight from the trace's ring).  No viser here."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Event:
    """Something the student should be told: ``kind`` is info | warning | error | diverged."""

    kind: str
    title: str
    body: str = ""
    t: float = 0.0


@dataclass
class Frame:
    """What the publisher needs to draw one frame, copied under the session's lock."""

    t: float
    status: str
    message: str
    playing: bool
    speed: float
    rtf: float
    layout: int  # bumps when the robot/columns change: rebuild the GUI and the scene
    values: int  # bumps when the scenario was replaced (upload, robot switch, lesson reset)
    resets: int  # bumps on every reset: clear trails
    columns: dict[str, int]
    rows: np.ndarray  # decimated rows of the plot window (time order)
    last: np.ndarray  # the newest row
    q: np.ndarray  # actuated joint angles now [rad]
    tool: np.ndarray  # tool position in the world now [m]
    contact: bool
    scenario_id: int  # id(sim.scenario): changes whenever a setting changed
    pending_reset: tuple[str, ...] = ()
    wall: float | None = None  # wall / spring position along its axis [m]
    limit: str = ""  # "cpu": the session runs slower than asked, held to its CPU budget


def recent_rows(trace: Any, n_rows: int, stride: int) -> np.ndarray:
    """The last ``n_rows`` rows of a trace, every ``stride``-th one, in time order.

    Decimation is aligned to the global row count, so that the kept rows do not shift
    as the window slides (no shimmer in the plots), and the newest row is always kept.
    Reads the ring buffer directly (O(points), not O(capacity)); see the report for the
    public ``Trace`` method this wants from the core.
    """
    total = trace.total_rows
    kept = len(trace)
    if kept == 0:
        return np.zeros((0, len(trace.columns)))
    n = min(n_rows, kept)
    first = total - n
    stride = max(1, int(stride))
    start = first + (-first) % stride
    idx = np.arange(start, total, stride, dtype=np.int64)
    if idx.size == 0 or idx[-1] != total - 1:
        idx = np.append(idx, total - 1)
    buf = getattr(trace, "_buf", None)
    if buf is None or (not trace.ring and total > buf.shape[0]):  # pragma: no cover
        data = trace.array()
        return data[idx - (total - len(data))]
    cap = buf.shape[0]
    return buf[idx % cap] if trace.ring else buf[idx]
