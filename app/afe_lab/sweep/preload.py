"""Imported once by a sweep's forkserver (:data:`~afe_lab.sweep.executors.FORKSERVER_PRELOAD`):
loads the compiled kernel there, so that every worker forked from it starts with the
kernel in memory instead of each loading numba's cache (about half a second a worker,
on two cores the whole start-up of a small sweep).

The kernel's compiled specialisation does not depend on the scenario (its arrays' types
are the same for every robot and lesson), so warming it with ``paper-sim1`` serves every
sweep; a worker still warms its own scenario (:func:`~afe_lab.sweep.point.warm`), at no
cost when the kernel is already there.
"""

from __future__ import annotations

from .point import warm


def load_kernel() -> bool:
    """Load (or compile and cache) the kernel in this process; whether it ran."""
    from ..config.scenario import load_scenario

    try:
        return warm(load_scenario("paper-sim1")) is not None
    except Exception:  # the workers warm their own scenario anyway
        return False


KERNEL_LOADED = load_kernel()
