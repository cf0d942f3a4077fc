"""A student's class and the built-in law side by side, for a live lab: two simulations
on the same settings, stepped by the same counts, changed by the same overrides — so the
student's F̂ and force can be drawn beside the paper's at every instant.

:class:`LockstepPair` also follows the student's file (:class:`~.loader.WatchedClass`):
:meth:`LockstepPair.poll` reloads it when it is saved and restarts both runs; a version
that fails to load, or raises while it runs, leaves ``error`` (file, line, message) for
the lab to show and the last good version running.

"The last good version" is the newest one that has run without raising: a version that
ran for a while and then raised (at contact, say) hands over to the one before it.
``cpu_seconds`` times each half (the stepping thread's CPU time), for the lab's "µs per
step" of the student's class beside the built-in law's.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config.scenario import Scenario, load_scenario
from ..simulation import Simulation
from .base import Observer
from .loader import Reload, StudentCodeError, WatchedClass
from .runner import ExternalSimulation


class LockstepPair:
    """``reference`` (the built-in law, sampled) and ``student`` (an
    :class:`ExternalSimulation` with the student's class) on one scenario.

    ``source`` is a class or a ``FILE.py[:Class]`` spec (then it is watched); ``kind``
    restricts a file to :class:`Controller` or :class:`Observer` subclasses.
    """

    def __init__(self, scenario: Scenario | str | Path, source: type | str | Path,
                 overrides: Mapping[str, Any] | None = None, kind: type | None = None,
                 ring_capacity: int | None = None) -> None:
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario, overrides or {})
        elif overrides:
            scenario = scenario.with_overrides(overrides)
        self.watch = None if isinstance(source, type) else WatchedClass(source, kind)
        cls = source if isinstance(source, type) else self.watch.cls  # type: ignore[union-attr]
        self.role = "observer" if issubclass(cls, Observer) else "controller"
        self.student = ExternalSimulation(scenario, **{self.role: cls},
                                          ring_capacity=ring_capacity)
        # the same settings as the student's (sampled; the observer's columns on)
        self.reference = Simulation(self.student.scenario, None, ring_capacity)
        self.good: type | None = None
        """The last class that ran without an error (None before one has)."""
        self.previous_good: type | None = None
        """The good class before ``good``: it takes over if ``good`` raises later on."""
        self.cpu_seconds = {"reference": 0.0, "student": 0.0}
        """CPU time spent stepping each half [s] (the stepping thread's)."""
        self.steps_timed = {"reference": 0, "student": 0}
        """Steps of each half that ``cpu_seconds`` covers."""
        self.error: StudentCodeError | None = self.student.error
        """The last failure to show: a version that did not load or that raised."""

    @property
    def cls(self) -> type:
        """The student's class now running."""
        return getattr(self.student, f"{self.role}_class")

    def _swap(self, cls: type) -> None:
        self.student.replace_classes(**{self.role: cls})
        self.reference.reset()

    def reset(self) -> None:
        """Both back to t = 0 (a new instance of the student's class)."""
        self.student.reset()
        self.reference.reset()
        self.error = self.student.error or self.error

    def step(self, n_steps: int = 1) -> tuple[str, str]:
        """Advance both by ``n_steps``; (reference status, student status).  When the
        student's class raises, ``error`` says where, and the last good version (if
        another) takes over from t = 0."""
        cpu0 = time.thread_time()
        ref_before, before = self.reference.steps, self.student.steps
        ref_status = self.reference.step(n_steps)
        cpu1 = time.thread_time()
        status = self.student.step(n_steps)
        self.cpu_seconds["reference"] += cpu1 - cpu0
        self.cpu_seconds["student"] += time.thread_time() - cpu1
        self.steps_timed["reference"] += max(self.reference.steps - ref_before, 0)
        self.steps_timed["student"] += max(self.student.steps - before, 0)
        if status == "error":
            self.error = self.student.error
            bad = self.cls
            fallback = self.good if self.good is not bad else self.previous_good
            if fallback is not None and fallback is not bad:
                self.good = fallback
                self._swap(fallback)
                status = self.student.state.status
        elif self.student.steps > before and self.good is not self.cls:
            self.previous_good, self.good = self.good, self.cls
        return ref_status, status

    def apply(self, overrides: Mapping[str, Any]) -> str:
        """The same overrides to both; returns the reference's "live" / "next-reset" /
        "reset"."""
        kind = self.reference.apply(overrides)
        self.student.apply(overrides)
        return kind

    def poll(self) -> Reload:
        """Reload the student's file if it changed: a version that loads restarts both
        runs with it; one that does not leaves ``error`` and the current version running."""
        if self.watch is None:
            return Reload(False, False, None)
        result = self.watch.poll()
        if result.loaded:
            self.error = None
            self._swap(self.watch.cls)
            if self.student.error is not None:  # it loads, but fails at construction
                self.error = self.student.error
                if self.good is not None:
                    self._swap(self.good)
        elif result.error is not None:
            self.error = result.error
        return result
