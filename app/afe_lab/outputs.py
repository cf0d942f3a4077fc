"""A run's output folder: ``trace.csv`` (task-level columns), ``joints.csv`` (q, q̇, τ per
joint), ``summary.json`` and, unless asked not to, the standalone ``report.html``; for a
lesson, on request, the student's ``worksheet-<name>.html``.

With ``fmt="parquet"`` the two tables are ``trace.parquet`` and ``joints.parquet``
(pyarrow, the ``parquet`` extra): for long runs, smaller and quicker to write and read.
The report (plotly) is imported only when a report or a worksheet is written.
"""

from __future__ import annotations

import json
import os
import queue
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ConfigError

#: The formats of a run's tables.
TABLE_FORMATS = ("csv", "parquet")

if TYPE_CHECKING:
    from .course.worksheet import WorksheetRun


def trace_csv_columns(sim: Any) -> list[str]:
    """The columns of ``trace.csv``: the trace's, less the joint-level ones (joints.csv)."""
    return [c for c in sim.columns if not c.startswith(("q_", "qd_", "tau_"))]


def joint_csv_columns(sim: Any) -> list[str]:
    """The columns of ``joints.csv``: t, then q_i, qd_i, tau_i per joint."""
    return ["t"] + [c for c in sim.columns if c.startswith(("q_", "qd_", "tau_"))]


def table_names(fmt: str = "csv") -> tuple[str, str]:
    """The file names of the trace and joint tables in format ``fmt``."""
    if fmt not in TABLE_FORMATS:
        raise ConfigError("--format", f"must be one of {', '.join(TABLE_FORMATS)}, got {fmt!r}")
    return f"trace.{fmt}", f"joints.{fmt}"


def write_tables(out: Path, sim: Any, trace: Any, fmt: str = "csv") -> list[str]:
    """trace.csv and joints.csv (or the .parquet pair) into ``out``; their names."""
    names = table_names(fmt)
    for name, cols in zip(names, (trace_csv_columns(sim), joint_csv_columns(sim)), strict=True):
        if fmt == "parquet":
            trace.to_parquet(out / name, cols)
        else:
            trace.to_csv(out / name, cols)
    return list(names)


class CsvStream:
    """trace.csv and joints.csv written while the run goes on: each :meth:`feed` hands
    the rows logged since the last one to a writer thread, which formats them (numpy,
    :mod:`afe_lab.float_text`) while the compiled step, which releases the GIL, runs on
    in the main thread.  The files are ``*.part`` until :meth:`close` renames them, so
    an interrupted run leaves no table that looks complete.  The bytes are exactly
    those of :func:`write_tables`."""

    def __init__(self, out: Path, sim: Any) -> None:
        from .trace import csv_header

        columns = (trace_csv_columns(sim), joint_csv_columns(sim))
        self._index = [[sim.columns.index(c) for c in cols] for cols in columns]
        self._paths = [out / name for name in table_names("csv")]
        self._files = [open(f"{path}.part", "wb") for path in self._paths]  # noqa: SIM115
        for fh, cols in zip(self._files, columns, strict=True):
            fh.write(csv_header(cols))
        self._done = 0
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._write, name="afe-lab-csv", daemon=True)
        self._thread.start()

    def feed(self, trace: Any) -> None:
        """Queue the rows of ``trace`` not yet written (a copy: the run goes on)."""
        count = len(trace)
        if count > self._done:
            self._queue.put(trace.array()[self._done : count].copy())
            self._done = count

    def _write(self) -> None:
        from .float_text import format_rows

        while (rows := self._queue.get()) is not None:
            if self._error is not None:
                continue
            try:
                for fh, idx in zip(self._files, self._index, strict=True):
                    fh.write(format_rows(rows[:, idx]))
            except BaseException as exc:  # re-raised by close()
                self._error = exc

    def close(self, keep: bool = True) -> list[str]:
        """Wait for the writer; with ``keep`` the files take their names (else they are
        removed).  Re-raises a write error.  Returns the names written."""
        self._queue.put(None)
        self._thread.join()
        for fh in self._files:
            fh.close()
        keep = keep and self._error is None
        for path in self._paths:
            part = f"{path}.part"
            if keep:
                os.replace(part, path)
            elif os.path.exists(part):
                os.remove(part)
        if self._error is not None:
            raise self._error
        return [p.name for p in self._paths]


def write_outputs(out: Path, sim: Any, trace: Any, summary: dict[str, Any],
                  report: bool = True, fmt: str = "csv", tables: bool = True) -> None:
    """Write a run's output folder ``out`` (which exists): trace.csv, joints.csv (or
    their Parquet files, ``fmt="parquet"``; not with ``tables=False``: a
    :class:`CsvStream` wrote them), summary.json and, with ``report``, report.html with
    the lesson's extra figures."""
    if tables:
        write_tables(out, sim, trace, fmt)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if report:
        from .course.figures import report_figures, report_sections
        from .report.run_report import write_report

        title = sim.scenario.get("title") or sim.scenario.name
        write_report(out / "report.html", trace, summary, title=title,
                     text=sim.scenario.get("description"),
                     figures=report_figures(sim.scenario, trace),
                     sections=report_sections(sim.scenario, summary))


def write_worksheet(out: Path, lesson: Any, runs: list[WorksheetRun],
                    predictions: dict[str, float | str] | None = None,
                    student: str | None = None) -> Path:
    """Write the student's worksheet into the run's folder ``out``
    (``worksheet-<student>.html``, or ``worksheet.html`` without a name); return its path."""
    from .course.worksheet import worksheet_filename
    from .course.worksheet import write_worksheet as write_worksheet_file

    return write_worksheet_file(out / worksheet_filename(student), lesson, runs, predictions,
                                student)
