"""``results.csv`` and ``sweep.json``: rows appended as they finish (flushed), rewritten in
grid order at the end, and read back for ``--resume``."""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..config.scenario import Scenario
from ..config.values import format_cell, parse_cell, point_id
from ..errors import ConfigError
from ..report.sweep_map import FINISHED
from .grid import Axis, grid_points
from .point import FIXED_COLUMNS

RESULTS = "results.csv"
MAP = "map.html"
META = "sweep.json"


class ResultsFile:
    """results.csv, appended row by row (flushed); rewritten when a row brings a column."""

    def __init__(self, path: Path, columns: Sequence[str], rows: Sequence[dict[str, str]]) -> None:
        self.path = path
        self.columns = list(columns)
        self.rows: list[dict[str, str]] = list(rows)
        self._file: io.TextIOBase | None = None
        self._rewrite()

    def add(self, row: Mapping[str, Any]) -> None:
        """Append one finished row (flushed)."""
        cells = {k: format_cell(v) for k, v in row.items()}
        self.rows.append(cells)
        new = [k for k in cells if k not in self.columns]
        if new:
            self.columns += new
            self._rewrite()
            return
        assert self._file is not None
        csv.DictWriter(self._file, self.columns, restval="").writerow(cells)
        self._file.flush()

    def _rewrite(self, rows: Sequence[dict[str, str]] | None = None) -> None:
        """The whole file again (atomically, via a .tmp), then reopened for appending."""
        if self._file is not None:
            self._file.close()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, self.columns, restval="")
            writer.writeheader()
            writer.writerows(self.rows if rows is None else rows)
        os.replace(tmp, self.path)
        self._file = self.path.open("a", newline="", encoding="utf-8")

    def finish(self, rows: Sequence[dict[str, str]]) -> None:
        """The final file: ``rows`` (grid order), then rows of points outside the grid."""
        self.rows = list(rows)
        self._rewrite()
        self.close()

    def close(self) -> None:
        """Close the file (the rows written so far stay)."""
        if self._file is not None:
            self._file.close()
            self._file = None


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a results.csv, values parsed (numbers, true/false); a blank metric
    cell is left out, as in the rows :func:`sweep` returns."""
    _, rows = _read_csv(Path(path))
    out = []
    for row in rows:
        parsed = {k: parse_cell(v) for k, v in row.items()}
        out.append({k: v for k, v in parsed.items() if v is not None or k in FIXED_COLUMNS})
    return out


def _read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """The header and the complete rows of a results.csv, as text cells."""
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):  # a row cut short by a kill: not a result
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text, newline=""))
    rows = [r for r in reader if None not in r and None not in r.values()]
    return list(reader.fieldnames or []), rows


def scenario_hash(scenario: Scenario) -> str:
    """A short hash of the whole scenario tree: ``--resume`` refuses another scenario."""
    text = json.dumps(scenario.data, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


_Cells = dict[str, str]


def load_previous(out: Path, scenario: Scenario, axes: Sequence[Axis]
                   ) -> tuple[list[str], dict[tuple[str, ...], _Cells], list[_Cells]]:
    """For --resume: (columns, finished rows by grid point, rows outside this grid)."""
    keys = [a.key for a in axes]
    meta_path = out / META
    if meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            meta = {}
        old_keys = [a.get("key") for a in meta.get("grid", [])]
        if old_keys and old_keys != keys:
            raise ConfigError("--resume", f"{out} holds a sweep over {old_keys}, not {keys}; "
                              "give another --out or drop --resume")
        if meta.get("scenario_hash") not in (None, scenario_hash(scenario)):
            raise ConfigError("--resume", f"{out} holds a sweep of a different scenario or "
                              "--set overrides; give another --out or drop --resume")
    path = out / RESULTS
    if not path.is_file():
        return [], {}, []
    columns, rows = _read_csv(path)
    missing = [k for k in keys if k not in columns]
    if missing:
        raise ConfigError("--resume", f"{path} has no column {missing[0]!r}: it is not a "
                          "sweep over this grid; give another --out or drop --resume")
    grid_ids = {point_id(p, keys) for p in grid_points(axes)}
    done: dict[tuple[str, ...], dict[str, str]] = {}
    extra: list[dict[str, str]] = []
    for row in rows:
        if row.get("status") not in FINISHED:
            continue
        pid = tuple(row[k] for k in keys)
        if pid in grid_ids:
            done[pid] = row
        else:
            extra.append(row)
    return columns, done, extra

