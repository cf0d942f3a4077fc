"""A run's log: named numpy columns, in a growing buffer or a fixed-size ring.

``Trace`` is what a run returns and what plots, reports, checks and exports take as
is.  In ring mode (live runs in the lab) only the newest ``capacity`` rows are kept.
Rows are only ever written from finite states: a diverged step is never logged.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np


class Trace:
    """Rows of named float columns; ``trace["f_x"]`` is a numpy view in time order."""

    def __init__(self, columns: Sequence[str], capacity: int = 1024, ring: bool = False) -> None:
        if len(set(columns)) != len(columns):
            raise ValueError(f"repeated column names in {list(columns)}")
        self.columns = list(columns)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.ring = ring
        self._buf = np.zeros((max(int(capacity), 1), len(columns)))
        self._count = 0  # rows written in total
        self.meta: dict[str, object] = {}

    # ---------------------------------------------------------------- write
    def append(self, row: Sequence[float]) -> None:
        cap = self._buf.shape[0]
        if self.ring:
            self._buf[self._count % cap] = row
        else:
            if self._count == cap:
                self._buf = np.concatenate([self._buf, np.zeros_like(self._buf)])
            self._buf[self._count] = row
        self._count += 1

    def extend(self, rows: np.ndarray) -> None:
        """Append a block of rows (k × columns)."""
        k = rows.shape[0]
        if k == 0:
            return
        cap = self._buf.shape[0]
        if self.ring:
            if k >= cap:
                self._buf[:] = rows[k - cap :]
                self._count += k
                # keep the ring's write position consistent: rotate so the oldest is next
                shift = self._count % cap
                self._buf = np.roll(self._buf, shift, axis=0)
                return
            start = self._count % cap
            first = min(k, cap - start)
            self._buf[start : start + first] = rows[:first]
            self._buf[: k - first] = rows[first:]
        else:
            while self._count + k > self._buf.shape[0]:
                self._buf = np.concatenate([self._buf, np.zeros_like(self._buf)])
            self._buf[self._count : self._count + k] = rows
        self._count += k

    def clear(self) -> None:
        self._count = 0

    # ----------------------------------------------------------------- read
    def __len__(self) -> int:
        return min(self._count, self._buf.shape[0]) if self.ring else self._count

    @property
    def total_rows(self) -> int:
        """Rows written since the start, including those a ring has dropped."""
        return self._count

    def array(self) -> np.ndarray:
        """All kept rows in time order (a copy in ring mode once it has wrapped)."""
        cap = self._buf.shape[0]
        if not self.ring or self._count <= cap:
            return self._buf[: len(self)]
        start = self._count % cap
        return np.concatenate([self._buf[start:], self._buf[:start]])

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.index:
            raise KeyError(f"no column {name!r}; columns: {self.columns}")
        return self.array()[:, self.index[name]]

    def __contains__(self, name: object) -> bool:
        return name in self.index

    def __iter__(self) -> Iterator[str]:
        return iter(self.columns)

    @property
    def t(self) -> np.ndarray:
        return self["t"]

    def last(self) -> dict[str, float]:
        if not len(self):
            return {}
        row = self._buf[(self._count - 1) % self._buf.shape[0]]
        return dict(zip(self.columns, row.tolist(), strict=True))

    def tail(self, seconds: float) -> np.ndarray:
        """Rows of the last ``seconds`` of simulated time."""
        data = self.array()
        if not len(data):
            return data
        t = data[:, self.index["t"]]
        return data[t >= t[-1] - seconds]

    def window(self, t_from: float | None = None, t_to: float | None = None) -> np.ndarray:
        data = self.array()
        t = data[:, self.index["t"]]
        keep = np.ones(len(t), dtype=bool)
        if t_from is not None:
            keep &= t >= t_from - 1e-12
        if t_to is not None:
            keep &= t <= t_to + 1e-12
        return data[keep]

    def as_dict(self) -> dict[str, np.ndarray]:
        data = self.array()
        return {c: data[:, i] for i, c in enumerate(self.columns)}

    # --------------------------------------------------------------- export
    def to_csv(self, path: str | Path | None = None, columns: Sequence[str] | None = None) -> str:
        """Write (and return) the CSV: a header of column names, SI units, full precision."""
        cols = list(columns) if columns else self.columns
        idx = [self.index[c] for c in cols]
        data = self.array()[:, idx]
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(cols)
        for row in data.tolist():
            writer.writerow([repr(v) if v != int(v) or abs(v) > 1e15 else f"{int(v)}"
                             for v in row])
        text = out.getvalue()
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_csv(cls, path: str | Path) -> Trace:
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader)
            rows = [[float(v) for v in r] for r in reader]
        trace = cls(header, capacity=max(len(rows), 1))
        for r in rows:
            trace.append(r)
        return trace
