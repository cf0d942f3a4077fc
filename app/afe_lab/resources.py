"""Where the shipped robots and lessons are.

They ship as package data, read with :mod:`importlib.resources`: the repository's
top-level ``robots/`` and ``lessons/`` folders are installed as the data packages
``afe_lab.robots`` and ``afe_lab.lessons`` (``pyproject.toml``).  Code imported from a
source checkout (``app/afe_lab``, e.g. with ``PYTHONPATH=app``) reads the folders beside
``app/`` of that same checkout, so that another checkout's editable install cannot mix
its data with this code.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parents[2]


def data_dir(name: str) -> Path:
    """The folder of the data package ``afe_lab.<name>`` ("robots" or "lessons")."""
    if (_CHECKOUT / "app" / "afe_lab").is_dir() and (_CHECKOUT / name / "__init__.py").is_file():
        folder = _CHECKOUT / name  # a source checkout: its own data
    else:
        folder = Path(str(resources.files(f"afe_lab.{name}")))
    if not folder.is_dir():
        raise FileNotFoundError(f"afe-lab data folder {name!r} not found (looked in {folder})")
    return folder


def robots_dir() -> Path:
    return data_dir("robots")


def lessons_dir() -> Path:
    return data_dir("lessons")
