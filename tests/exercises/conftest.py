"""Fixtures of the exercise tests: the reference solutions' classes."""

from __future__ import annotations

import pytest
from submissions import SOLUTION_FILES, SOLUTIONS

from afe_lab.exercises import load_class


@pytest.fixture(scope="session")
def solutions() -> dict[str, type]:
    """exercise name → the class of its reference solution."""
    return {name: load_class(path) for name, path in SOLUTION_FILES.items()}


@pytest.fixture(scope="session")
def reference_afe() -> type:
    """The whole law in plain numpy + pinocchio, independent of ctx.law."""
    return load_class(SOLUTIONS / "reference_afe.py")



@pytest.fixture(scope="session", autouse=True)
def compiled_external_step() -> None:
    """The external step compiles once (about a minute on a cold cache), here."""
    from afe_lab.exercises.runner import warm_up

    warm_up()
