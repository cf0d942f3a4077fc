"""A sweep's progress on a terminal: one line on stderr, redrawn after every point."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from typing import Any

from ..report.sweep_map import STATUSES


class TerminalProgress:
    """``sweep  37/100 [###.......]  5 diverged  0 errors  12 s  ETA 20 s`` on stderr.

    ``total``: the grid's points; ``already``: those finished before this run (resumed),
    counted in the bar but not in the ETA.  Called as ``fn(done, total, row)``.
    """

    def __init__(self, total: int, already: int, stream: Any = None) -> None:
        self.total = total
        self.already = already
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self.counts = {s: 0 for s in STATUSES}
        self._shown = False
        self._draw(already)

    def count(self, row: Mapping[str, Any]) -> None:
        """Count a row's status (a resumed row is counted without redrawing)."""
        self.counts[row.get("status") if row.get("status") in self.counts else "error"] += 1

    def __call__(self, done: int, total: int, row: Mapping[str, Any]) -> None:
        self.count(row)
        self._draw(done)

    def _draw(self, done: int) -> None:
        width = 30
        frac = done / self.total if self.total else 1.0
        bar = "#" * round(frac * width)
        elapsed = time.perf_counter() - self.start
        fresh = done - self.already
        eta = ""
        if fresh > 0 and done < self.total:
            eta = f"  ETA {elapsed / fresh * (self.total - done):.0f} s"
        self.stream.write(f"\rsweep {done:>{len(str(self.total))}}/{self.total} "
                          f"[{bar:<{width}}] {self.counts['diverged']} diverged "
                          f"{self.counts['error']} errors  {elapsed:.0f} s{eta}   ")
        self.stream.flush()
        self._shown = True

    def close(self, interrupted: bool = False) -> None:
        """End the line (``interrupted`` after Ctrl-C)."""
        if self._shown:
            self.stream.write("  interrupted\n" if interrupted else "\n")
            self.stream.flush()
