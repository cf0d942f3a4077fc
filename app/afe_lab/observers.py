"""Force estimators to compare with the AFE (filled in below)."""

from __future__ import annotations

from typing import Any


def build_observers(sim: Any) -> list[Any]:
    return []
