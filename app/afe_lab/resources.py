"""Where the shipped robot and lesson folders live.

In an installed package they sit inside ``afe_lab/`` (``afe_lab/robots``,
``afe_lab/lessons``); in a source checkout they are the top-level ``robots/``
and ``lessons/`` folders beside ``app/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """The folder ``name`` ("robots" or "lessons") of the installed or checked-out package."""
    installed = _PACKAGE_DIR / name
    if installed.is_dir():
        return installed
    checkout = _PACKAGE_DIR.parent.parent / name
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError(f"afe-lab data folder {name!r} not found beside {_PACKAGE_DIR}")


def robots_dir() -> Path:
    return data_dir("robots")


def lessons_dir() -> Path:
    return data_dir("lessons")
