"""The named figures a lesson may add to its report (``[lesson] figures``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..trace import Trace
from .bode import bode_figure
from .paper_figures import excitation_figure, fig10a_figure, speed_tracking_figure

#: name → fn(trace, scenario) → plotly figure
REPORT_FIGURES: dict[str, Callable[[Trace, Any], Any]] = {
    "afe_bode": lambda trace, sc: bode_figure(trace, sc, "afe"),
    "force_bode": lambda trace, sc: bode_figure(trace, sc, "force"),
    "fig10a": fig10a_figure,
    "speed_tracking": speed_tracking_figure,
    "excitation": excitation_figure,
}
