"""The extra figures of a lesson's ``report.html``: its plots, then its named figures."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config.scenario import Scenario
from ..errors import ConfigError
from ..report.figures import REPORT_FIGURES
from ..report.lesson_plots import plots_figure
from ..report.paper_beside import paper_beside_html
from ..trace import Trace
from .validation import validate_lesson_table


def report_figures(scenario: Scenario, trace: Trace) -> list[Any]:
    """Extra figures for a lesson's report.html: its plots, then its named figures.

    The hook for ``outputs.write_outputs``: ``write_report(…, figures=report_figures(sim.scenario,
    trace))``.  A scenario without a valid [lesson] table gets no extra figure.
    """
    table = scenario.get("lesson") or {}
    if not isinstance(table, dict) or not table:
        return []
    file = scenario.source or scenario.name
    try:
        parts = validate_lesson_table(table, scenario, file,
                                      Path(scenario.source).parent if scenario.source
                                      else None, render=False)
    except ConfigError:
        return []
    figs = []
    if parts["plots"]:
        figs.append(plots_figure(parts["plots"], trace, scenario.get("title")))
    if len(trace) < 2:  # stopped in its first step: no curve for a named figure to draw
        return figs
    for name in parts["figures"]:
        figs.append(REPORT_FIGURES[name](trace, scenario))
    return figs



def report_sections(scenario: Scenario, summary: dict[str, Any]) -> list[str]:
    """Extra HTML sections for a run's report.html: "The paper beside afe-lab" for a paper
    lesson (by the scenario's name), nothing otherwise."""
    block = paper_beside_html(scenario.name, summary, scenario)
    return [block] if block else []
