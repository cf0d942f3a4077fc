"""Shared fixtures.  The numba kernel compiles once per source version (about a minute);
the session-scoped warm-up makes that cost visible as one step, not inside a test.

Child processes import the code under test too: pytest puts ``app`` (``pythonpath`` in
pyproject.toml) on this process's ``sys.path`` only, so without ``PYTHONPATH`` a
``python -m afe_lab.cli`` subprocess, or a sweep's forkserver (Python 3.11's forkserver
preloads its modules before it applies the parent's ``sys.path``), would import whichever
afe_lab is installed instead.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

APP = str(Path(__file__).resolve().parents[1] / "app")
os.environ["PYTHONPATH"] = os.pathsep.join(
    [APP, *(p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != APP)])


@pytest.fixture(scope="session", autouse=True)
def compiled_kernel() -> None:
    from afe_lab import Simulation

    sim = Simulation("paper-sim1", {"sim.duration": 0.01})
    sim.run()
