"""Exercises: students write the estimator and the controller themselves.

* :class:`Controller`, :class:`Observer` — the classes a student subclasses (:mod:`.base`);
* :class:`Context` — what a controller knows (:mod:`.context`), ``ctx.law`` the paper's
  law piece by piece (:mod:`.law`);
* :class:`ExternalSimulation` — a scenario run with a student's class (:mod:`.runner`);
* :func:`load_class` — a class from ``FILE.py[:Class]`` (:mod:`.loader`).

The controller API in full: ``docs/exercises.md``.
"""

from .base import Controller, Observer
from .context import Context
from .loader import StudentCodeError, load_class
from .runner import ExternalSimulation

__all__ = ["Context", "Controller", "ExternalSimulation", "Observer", "StudentCodeError",
           "load_class"]
