"""Shared fixtures.  The numba kernel compiles once per source version (about a minute);
the session-scoped warm-up makes that cost visible as one step, not inside a test."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def compiled_kernel() -> None:
    from afe_lab import Simulation

    sim = Simulation("paper-sim1", {"sim.duration": 0.01})
    sim.run()
