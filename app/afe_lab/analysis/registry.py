"""The metrics a scenario may ask for by name (``metrics.extra``), in one explicit table:
nothing is registered as a side effect of importing a module."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..trace import Trace
from .bandwidth_metrics import (
    afe_bandwidth_metrics,
    flexibility_sign_metrics,
    force_loop_bandwidth_metrics,
)
from .excitation import excitation_metrics
from .run_metrics import (
    estimate_noise_metrics,
    estimate_runaway_metrics,
    first_contact_metrics,
    gain_condition_metrics,
    parameter_convergence_metrics,
)

#: name → fn(trace, scenario) → {metric: value}
EXTRA_METRICS: dict[str, Callable[[Trace, Any], dict[str, float]]] = {
    "afe_bandwidth": afe_bandwidth_metrics,
    "force_loop_bandwidth": force_loop_bandwidth_metrics,
    "flexibility_sign": flexibility_sign_metrics,
    "gain_condition": gain_condition_metrics,
    "estimate_runaway": estimate_runaway_metrics,
    "first_contact": first_contact_metrics,
    "parameter_convergence": parameter_convergence_metrics,
    "excitation": excitation_metrics,
    "estimate_noise": estimate_noise_metrics,
}
