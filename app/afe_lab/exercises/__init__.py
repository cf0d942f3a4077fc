"""Exercises: students write the estimator and the controller themselves.

* :class:`Controller`, :class:`Observer` — the classes a student subclasses (:mod:`.base`);
* :class:`Context` — what a controller knows (:mod:`.context`), ``ctx.law`` the paper's
  law piece by piece (:mod:`.law`);
* :class:`ExternalSimulation` — a scenario run with a student's class (:mod:`.runner`);
* :func:`load_class` — a class from ``FILE.py[:Class]`` (:mod:`.loader`);
* :func:`load_exercise`, :func:`grade` — an exercise (:mod:`.exercise`) and grading a class
  on it in this process (:mod:`.grading`; many files in processes of their own:
  :mod:`.batch`, ``afe-lab grade``).

The controller API in full: ``docs/exercises.md``.
"""

from .base import Controller, Observer
from .context import Context
from .exercise import Exercise, list_exercises, load_exercise
from .grading import Grade
from .grading import grade_class as grade
from .loader import StudentCodeError, load_class
from .runner import ExternalSimulation

__all__ = ["Context", "Controller", "Exercise", "ExternalSimulation", "Grade", "Observer",
           "StudentCodeError", "grade", "list_exercises", "load_class", "load_exercise"]
