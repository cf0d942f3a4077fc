"""The named figures a lesson may add to its report (``[lesson] figures``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..trace import Trace
from .bode import bode_figure

#: name → fn(trace, scenario) → plotly figure
REPORT_FIGURES: dict[str, Callable[[Trace, Any], Any]] = {
    "afe_bode": lambda trace, sc: bode_figure(trace, sc, "afe"),
    "force_bode": lambda trace, sc: bode_figure(trace, sc, "force"),
}
