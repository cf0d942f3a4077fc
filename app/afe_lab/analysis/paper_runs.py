"""The step experiments behind the paper's bandwidth figures, run as the paper describes
them: Fig. 10a (the AFE's and the force loop's step responses "with unmodeled joint
flexibility and in the presence of measurement noise") and Fig. 4 (the force-loop
bandwidth of the PHANToM experiment).

Each experiment is a shipped lesson's scenario with overrides; :func:`step_run` runs it
and measures its step the way the lessons do (:mod:`.bandwidth_metrics`): the
equivalent LTI system's −3 dB point, the linearised loop's prediction (:mod:`.linear`,
flexible joints included) and a second-order fit.

Fig. 10a's conditions (:data:`PAPER_CONDITIONS`) are lesson *paper-flex-noise*'s joints
and noise: I_m = 1 kg·m², K_m = 1e4 N·m/rad, B_m = 10 N·m·s/rad, encoders on the motors,
σ = 1e-3 rad/s at 1 kHz.  Fig. 4's step (:data:`PHANTOM_STEP`) is a small step of F_d,
2 → 2.2 N in 5 ms, from the 2 N equilibrium: the PHANToM lesson's own start (a 0.2 s
ramp from 0 N, needed because a raw step throws the arm) has no content above about
15 rad/s, too little to see a −3 dB point near 170 rad/s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

#: Fig. 10's "unmodeled joint flexibility and ... measurement noise": lesson
#: paper-flex-noise's joints and noise.
PAPER_CONDITIONS: dict[str, Any] = {
    "disturbances.flexibility.enabled": True, "disturbances.flexibility.motor_inertia": 1.0,
    "disturbances.flexibility.stiffness": 1e4, "disturbances.flexibility.damping": 10.0,
    "disturbances.flexibility.measured": "motor",
    "disturbances.noise.enabled": True, "disturbances.noise.sigma": 1e-3,
    "disturbances.noise.rate": 1000.0, "disturbances.noise.seed": 1,
}

#: The conditions :func:`fig10_steps` knows: the paper's as this project reads them
#: ("flexible"), the same with joints a hundred times stiffer ("stiff joints", K_m = 1e6
#: N·m/rad: it gives the paper's three numbers), and the rigid, noise-free arm.
CONDITIONS: dict[str, dict[str, Any]] = {
    "flexible": PAPER_CONDITIONS,
    "stiff joints": {**PAPER_CONDITIONS, "disturbances.flexibility.stiffness": 1e6},
    "rigid": {},
}

#: (label, scenario, overrides, kind, the paper's bandwidth [rad/s]) of Fig. 10a's steps.
FIG10_STEPS: tuple[tuple[str, str, dict[str, Any], str, float], ...] = (
    ("estimator (AFE), 1 N step", "paper-afe-bandwidth", {}, "afe", 209.0),
    ("force loop, K_e = 1500 N/m", "paper-force-bandwidth", {}, "force", 6.32),
    ("force loop, K_e = 7000 N/m", "paper-force-bandwidth", {"environment.stiffness": 7000.0},
     "force", 33.11),
)

#: Fig. 4: a 0.2 N step of F_d on the PHANToM holding 2 N on its spring (150 N/m), from
#: rest at the 2 N equilibrium (y = 2/150 m, F̂(0) = 2 N).
PHANTOM_STEP: dict[str, Any] = {
    "sim.duration": 4.0, "metrics.window": 2.0, "metrics.extra": ["force_loop_bandwidth"],
    "signals.force.y": {"type": "step", "offset": 2.0, "amplitude": 0.2, "t0": 2.0,
                        "rise_time": 0.005},
    "initial.tool_position": [-0.04, 2.0 / 150.0], "initial.force_hat": 2.0,
}
#: The bandwidth the paper measured on the real PHANToM (Fig. 4), "11 (1.75 Hz)" [rad/s].
PHANTOM_PAPER_BANDWIDTH = 11.0


@dataclass
class StepRun:
    """One step experiment and what it measures."""

    label: str
    kind: str
    """"afe" (input the applied force, output F̂) or "force" (input F_d, output F)."""
    status: str
    t: np.ndarray
    """Time from the step [s]."""
    response: np.ndarray
    """The output's change over the input's step size (1: the step completed)."""
    measured_rad_s: float
    """The −3 dB point of the equivalent LTI system."""
    predicted_rad_s: float
    """The linearised loop's (flexible joints included)."""
    fit_rad_s: float
    """A second-order fit to the step."""
    paper_rad_s: float = math.nan
    metrics: dict[str, float] = field(default_factory=dict)


def step_run(label: str, scenario: str, overrides: Mapping[str, Any], kind: str,
             paper: float = math.nan) -> StepRun:
    """Run ``scenario`` with ``overrides`` and measure its step (:class:`StepRun`)."""
    from ..simulation import Simulation
    from .summary import summarize

    extra = "afe_bandwidth" if kind == "afe" else "force_loop_bandwidth"
    sim = Simulation(scenario, {**overrides, "metrics.extra": [extra]})
    trace = sim.run()
    metrics = {k: (v if v is not None else math.nan)
               for k, v in summarize(sim, trace)["metrics"].items()}
    d = trace.as_dict()
    axis = _step_axis(d, kind)
    inp, out = (f"f_{axis}", f"f_{axis}_hat") if kind == "afe" else (f"f_{axis}_des",
                                                                      f"f_{axis}")
    u = d[inp]
    k0 = int(np.argmax(np.abs(u - u[0]) > 1e-9 * max(np.abs(u).max(), 1.0)))
    k0 = max(k0 - 1, 0)
    size = float(u[-1] - u[k0]) or 1.0
    prefix = "afe" if kind == "afe" else "force_loop"
    return StepRun(label, kind, sim.state.status, d["t"][k0:] - d["t"][k0],
                   (d[out][k0:] - d[out][k0]) / size,
                   metrics.get(f"{prefix}_bandwidth_rad_s", math.nan),
                   metrics.get(f"{prefix}_bandwidth_predicted_rad_s", math.nan),
                   metrics.get(f"{prefix}_bandwidth_fit_rad_s", math.nan), paper, metrics)


def _step_axis(d: dict[str, np.ndarray], kind: str) -> str:
    if kind == "force":
        return next(a for a in ("x", "y", "z") if f"f_{a}_des" in d)
    spans = {a: float(np.ptp(d[f"f_{a}"])) for a in ("x", "y", "z") if f"f_{a}" in d}
    return max(spans, key=spans.__getitem__)


@cache
def _fig10(conditions: str) -> tuple[StepRun, ...]:
    over = CONDITIONS[conditions]
    return tuple(step_run(label, name, {**extra, **over}, kind, paper)
                 for label, name, extra, kind, paper in FIG10_STEPS)


def fig10_steps(conditions: str = "flexible") -> list[StepRun]:
    """Fig. 10a's three step responses under one of :data:`CONDITIONS` ("flexible": the
    paper's stated conditions as this project reads them).  Computed once per process."""
    return list(_fig10(conditions))


@cache
def phantom_force_step(velocity_filter: float = 0.0) -> StepRun:
    """Fig. 4: the PHANToM's force-loop step (:data:`PHANTOM_STEP`), with an optional
    de-noising low-pass on q̇ [rad/s] (the real device differentiates encoder counts)."""
    over = {**PHANTOM_STEP, "controller.velocity_filter": float(velocity_filter)}
    label = "PHANToM force loop" + (f", {velocity_filter:g} rad/s velocity filter"
                                    if velocity_filter else "")
    return step_run(label, "paper-phantom", over, "force", PHANTOM_PAPER_BANDWIDTH)
