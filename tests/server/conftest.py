"""Fixtures of the server tests."""

from __future__ import annotations

import pytest

from afe_lab import Simulation


@pytest.fixture(scope="session", autouse=True)
def warm() -> None:
    """Compile (or load) the step once, outside any timed test."""
    for lesson in ("paper-sim1", "paper-phantom"):
        Simulation(lesson, {"sim.duration": 0.05}).run()


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium per test module (the browser tests import :mod:`chromium`,
    which skips them when it is missing)."""
    from chromium import CHROMIUM, FLAGS, playwright_api

    with playwright_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield b
        b.close()
