"""Fixtures of the server tests."""

from __future__ import annotations

import pytest

from afe_lab import Simulation


@pytest.fixture(scope="session", autouse=True)
def warm() -> None:
    """Compile (or load) the step once, outside any timed test."""
    for lesson in ("paper-sim1", "paper-phantom"):
        Simulation(lesson, {"sim.duration": 0.05}).run()
