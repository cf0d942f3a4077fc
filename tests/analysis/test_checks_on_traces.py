"""Machine checks evaluated on a trace: they see what they claim to check."""

from __future__ import annotations

import numpy as np

from afe_lab.trace import Trace
from lesson_runs import main_run


def test_checks_fail_on_a_perturbed_trace() -> None:
    """The same checks, evaluated on the nominal trace with the estimate spoiled."""
    from afe_lab.analysis.checks import evaluate_checks
    from afe_lab.analysis.metrics import compute_metrics

    sim, trace, _ = main_run("paper-sim1")
    data = trace.as_dict()
    spoiled = Trace(trace.columns, len(trace))
    bad = data.copy()
    bad["f_x_hat"] = data["f_x_hat"] + 0.5 * np.sin(7.0 * data["t"])
    spoiled.extend(np.column_stack([bad[c] for c in trace.columns]))
    metrics = compute_metrics(spoiled, 5.0, [], sim.scenario)
    result = {c["name"]: c["passed"] for c in evaluate_checks(sim.scenario.checks, spoiled,
                                                              metrics)}
    assert result["force estimate"] is False
    assert result["force tracking"] is True  # only the estimate was spoiled
