"""A run's log: named numpy columns, in a growing buffer or a fixed-size ring.

``Trace`` is what a run returns and what plots, reports, checks and exports take as
is.  In ring mode (live runs in the lab) only the newest ``capacity`` rows are kept.
Rows are only ever written from finite states: a diverged step is never logged.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .float_text import format_rows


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
        """Write (and return) the CSV: a header of column names, SI units, full precision.

        Every value reads back to the same float64 (``repr``'s shortest decimal; an
        integral value up to 1e15 as an integer), formatted by array operations
        (:mod:`afe_lab.float_text`): a 100 s run's 100 000 rows take a fraction of a
        second.
        """
        cols = list(columns) if columns else self.columns
        idx = [self.index[c] for c in cols]
        data = self.array()[:, idx]
        body = format_rows(data)
        head = csv_header(cols)
        if path is not None:
            with open(path, "wb") as fh:
                fh.write(head)
                fh.write(body)
        return (head + body).decode("ascii")

    @classmethod
    def from_csv(cls, path: str | Path) -> Trace:
        """A trace read back from :meth:`to_csv`'s file (bit for bit the values written)."""
        with open(path, newline="") as fh:
            header = next(csv.reader(fh), [])
            body = fh.read()
        if body.strip():
            data = np.loadtxt(io.StringIO(body), delimiter=",", dtype=np.float64, ndmin=2)
        else:
            data = np.zeros((0, len(header)))
        if data.shape[1] != len(header):
            raise ValueError(f"{path}: {data.shape[1]} values per row, {len(header)} columns")
        trace = cls(header, capacity=max(len(data), 1))
        trace.extend(data)
        return trace

    def to_parquet(self, path: str | Path, columns: Sequence[str] | None = None) -> None:
        """Write the columns (float64, exact) to a Parquet file, for large runs: smaller
        and faster to write and read than CSV.  Needs pyarrow (``pip install
        'afe-lab[parquet]'``); the trace's plain metadata goes along (key ``afe_lab``)."""
        pa, pq = parquet_modules()
        cols = list(columns) if columns else self.columns
        data = self.array()
        table = pa.table({c: pa.array(np.ascontiguousarray(data[:, self.index[c]]))
                          for c in cols})
        meta = {k: v for k, v in self.meta.items() if isinstance(v, (str, int, float, bool))}
        table = table.replace_schema_metadata({"afe_lab": json.dumps(meta)})
        pq.write_table(table, str(path), compression="zstd")

    @classmethod
    def from_parquet(cls, path: str | Path) -> Trace:
        """A trace read back from :meth:`to_parquet`'s file (with its metadata)."""
        _, pq = parquet_modules()
        table = pq.read_table(str(path))
        cols = list(table.column_names)
        data = np.column_stack([table.column(c).to_numpy().astype(np.float64) for c in cols]) \
            if cols and table.num_rows else np.zeros((table.num_rows, len(cols)))
        trace = cls(cols, capacity=max(len(data), 1))
        trace.extend(data)
        raw = (table.schema.metadata or {}).get(b"afe_lab")
        if raw:
            trace.meta.update(json.loads(raw))
        return trace


def csv_header(columns: Sequence[str]) -> bytes:
    """The header line as the csv module writes it (names quoted where they must be)."""
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerow(columns)
    return out.getvalue().encode("utf-8")


def parquet_modules() -> tuple[Any, Any]:
    """(pyarrow, pyarrow.parquet), or a ConfigError saying how to install them."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ConfigError("--format", "parquet needs pyarrow: pip install "
                          "'afe-lab[parquet]' (or pip install pyarrow)") from None
    return pa, pq
