"""A student's files for the live-exercise tests: the starter and a solution of the
first exercise, and :func:`save` (a new version, whatever the clock's resolution)."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
STARTER = ROOT / "lessons" / "exercises" / "01-afe-update" / "starter.py"
SOLUTION = ROOT / "tests" / "exercises" / "solutions" / "afe_update.py"


def save(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` and move its mtime a second on (the lab sees a save)."""
    path.write_text(text)
    stamp = path.stat().st_mtime + 1.0  # a new version whatever the clock's resolution
    os.utime(path, (stamp, stamp))
