"""The paper beside afe-lab: every number the paper states for a lesson's experiment, beside
the project's, with the departure where there is one (docs/paper.md is the same table
with the derivations; each paper lesson's report.html has a section of it).

:data:`PAPER_VALUES` maps a lesson (scenario) name to rows :class:`PaperValue`.  A row's
``ours`` says where this project's number comes from:

* ``"metric:<name>"``  — summary.json's metric of the run;
* ``"check:<name>"``   — the value of one of the run's checks;
* ``"scenario:<key>"`` — a value of the run's scenario;
* ``"cond12:<key>"``   — summary.json's ``gain_condition`` row (first force axis);
* ``"fig10:<conditions>:<index>:<field>"`` — a step of :func:`.paper_runs.fig10_steps`
  (``measured``, ``predicted`` or ``fit``);
* ``"phantom:<filter rad/s>:<field>"`` — :func:`.paper_runs.phantom_force_step`;
* ``"text:<words>"``  — a value stated, not measured (a reading of a garbled symbol).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class PaperValue:
    """One number the paper states, and where this project's comes from."""

    quantity: str
    paper: str
    """As the paper states it."""
    source: str
    """Where: a figure, an equation, a section."""
    ours: str
    """How to get this project's (see the module docstring)."""
    unit: str = ""
    note: str = ""
    """The departure, or why the two differ."""
    scale: float = 1.0
    """Ours is shown times this (e.g. 1e3 for mm)."""


_BANDWIDTH = "the equivalent LTI system of the step, its −3 dB point"

PAPER_VALUES: dict[str, tuple[PaperValue, ...]] = {
    "paper-sim1": (
        PaperValue("wall stiffness K_e", "1500 N/m", "Simulation 1",
                   "scenario:environment.stiffness", "N/m"),
        PaperValue("gains Λ, K_V, K_p, Γ_φ, Γ_F, Γ_Ξ, K_F", "2.5, 150, 150, 5, 5e4, 7e-6, 4e-3",
                   "Simulation 1", "text:as printed"),
        PaperValue("force tracking", "\"satisfactory force tracking convergence\"", "Fig. 6a",
                   "check:force tracking", "N", "max |F − F_d| over 15–20 s"),
        PaperValue("compliance Ξ̂ → 1/K_e", "\"converges to its real value\"", "Fig. 6f",
                   "metric:xi_rel_error_final", "", "relative error at 20 s"),
        PaperValue("m̂2 from 0.5 kg", "converges to 0.8 kg", "Fig. 6e", "metric:phi_m2_final", "kg",
                   "not reproduced: with F̂ on both axes there are three unknowns for two joint "
                   "torques and the AFE absorbs the mass error (lesson excitation)"),
        PaperValue("condition (12) on K_p", "max((1 + Ξ̄Γ_F)², (Ξ̄Γ_F)²Λ)/K_F = 6.94e5",
                   "(12)", "cond12:required", "N·s/m",
                   "re-derived [(1 − Ξ̄Γ_F)² + (Ξ̄Γ_F)²]/(4K_F) (the sign of (10), Λ², the "
                   "completed squares); the paper's K_p = 150 violates both and works"),
        PaperValue("sign of the force update (10)", "dF̂/dt = −Γ_F S_p", "(10)",
                   "text:+Γ_F S_p (the proof's cancellation needs it; the printed sign is "
                   ">10 N off after 5 ms)"),
    ),
    "paper-sim2-friction": (
        PaperValue("contact friction", "F_sy = sgn(ẏ)(1 + 2ẏ) N", "Simulation 2",
                   "text:sgn(ẏ)(1 + 2|ẏ|) N", "", "the viscous part opposes the motion both ways"),
        PaperValue("friction estimated beside the force", "\"estimates force and contact "
                   "friction simultaneously\"", "Fig. 7e", "check:friction estimate", "N",
                   "RMS of F̂_y − F_y over 15–20 s"),
        PaperValue("force tracking with friction", "achieved", "Fig. 7a",
                   "check:force tracking", "N"),
    ),
    "paper-sim3-stiff": (
        PaperValue("wall stiffness K_e", "1.5e4 N/m", "Simulation 3",
                   "scenario:environment.stiffness", "N/m"),
        PaperValue("compliance estimate Ξ̂ at 20 s", "Ξ = 6.7e-5 m/N; Ξ̂ converges",
                   "Fig. 8f", "metric:xi_x_final", "m/N",
                   "0.48 Ξ at 20 s, 0.87 Ξ at 60 s (1/K_e = 6.67e-5); not monotonic: 0.65 Ξ "
                   "at 0.52 s, 0.15 Ξ at 1 s"),
        PaperValue("Γ_Ξ", "7e-7 \"for better convergence\"", "Simulation 3",
                   "scenario:gains.Gamma_Xi"),
        PaperValue("penetration", "\"remains near the environment boundary\"", "Fig. 8b",
                   "check:the tool barely enters the wall", "mm", "max over 15–20 s", 1e3),
    ),
    "paper-flex-noise": (
        PaperValue("wall stiffness K_e", "5.5e3 N/m", "Section 5",
                   "scenario:environment.stiffness", "N/m"),
        PaperValue("the estimator coefficient", "Γ_Ξ = 2.5 × 10⁴", "Section 5",
                   "scenario:gains.Gamma_Xi", "",
                   "as printed it diverges in 1 ms; read as 2.5e-6 (Γ_Ξ/Ξ of Simulations 1 and "
                   "3); the other reading, Γ_F = 2.5e4, passes too (preset)"),
        PaperValue("flexible joints", "\"I_m = 1, I_m = 100\"", "(36), Section 5",
                   "text:I_m = 1 kg·m², K_m = 1e4 N·m/rad, B_m = 10 N·m·s/rad", "",
                   "one symbol garbled; read as K_m = 100 the joint yields 10 cm (preset)"),
        PaperValue("velocity noise", "deviation 1e-3, 1 kHz", "Section 5",
                   "scenario:disturbances.noise.sigma", "rad/s"),
        PaperValue("force tracking under flexibility and noise", "\"affect[s] the force "
                   "estimation accuracy\"", "Fig. 9a", "check:force tracking", "N",
                   "RMS over 15–20 s"),
        PaperValue("motor equation of (36)", "I_m q̈_m + B_m(q̇ − q̇_m) + K_m(q − q_m) = τ",
                   "(36)", "metric:flex_printed_max_real_eig", "1/s",
                   "taken literally unstable (see errata); the plant uses the physical signs"),
    ),
    "paper-afe-bandwidth": (
        PaperValue("estimator bandwidth", "209 rad/s (33.26 Hz)", "Fig. 10",
                   "metric:afe_bandwidth_rad_s", "rad/s", _BANDWIDTH + ", rigid arm"),
        PaperValue("… predicted by (32)–(33)", "α = J M⁻¹ Jᵀ", "(33)",
                   "metric:afe_bandwidth_predicted_rad_s", "rad/s",
                   "α = Γ_F J M⁻¹ Jᵀ (the printed α is 1/kg and predicts 0.003 rad/s)"),
        PaperValue("… with flexible joints (K_m = 1e4) and noise", "209 rad/s", "Fig. 10",
                   "fig10:flexible:0:predicted", "rad/s",
                   "linearised; the noisy step's own −3 dB point is not a measurement"),
        PaperValue("… with joints K_m = 1e6 and noise", "209 rad/s", "Fig. 10",
                   "fig10:stiff joints:0:predicted", "rad/s", "linearised"),
    ),
    "paper-force-bandwidth": (
        PaperValue("force-loop bandwidth, K_e = 1500 N/m", "6.32 rad/s (1 Hz)", "Fig. 10",
                   "metric:force_loop_bandwidth_rad_s", "rad/s", _BANDWIDTH + ", rigid arm"),
        PaperValue("force-loop bandwidth, K_e = 7000 N/m", "33.11 rad/s (5.27 Hz)", "Fig. 10",
                   "fig10:rigid:2:measured", "rad/s", "rigid arm; K_e K_F = 28 rad/s"),
        PaperValue("… 1500 N/m, flexible joints (K_m = 1e4) and noise", "6.32 rad/s", "Fig. 10a",
                   "fig10:flexible:1:measured", "rad/s",
                   "the joint springs in series with the wall: K_eff K_F = 5.3 rad/s"),
        PaperValue("… 7000 N/m, flexible joints (K_m = 1e4) and noise", "33.11 rad/s",
                   "Fig. 10a", "fig10:flexible:2:measured", "rad/s", "K_eff K_F = 17 rad/s"),
        PaperValue("… 1500 N/m, joints K_m = 1e6 and noise", "6.32 rad/s", "Fig. 10a",
                   "fig10:stiff joints:1:predicted", "rad/s", "linearised"),
        PaperValue("… 7000 N/m, joints K_m = 1e6 and noise", "33.11 rad/s", "Fig. 10a",
                   "fig10:stiff joints:2:predicted", "rad/s",
                   "linearised: a joint resonance lifts it above K_e K_F, as the paper says"),
    ),
    "paper-singular": (
        PaperValue("joint trajectory", "q_d = [π/4 + π/6 cos t, −π/4 − π/4 cos t] rad",
                   "Section 5", "text:as printed"),
        PaperValue("AFE near the singularity", "\"significant improvements\"", "Fig. 11a–b",
                   "check:AFE bounded near the singularity", "N", "max |F̂ − F| from 2 s on"),
        PaperValue("disturbance observer + J⁻ᵀ", "blows up", "Fig. 11c–d",
                   "check:DOB blows up at the singularity", "N", "max error at the crossings"),
    ),
    "paper-phantom": (
        PaperValue("desired force, spring", "F_d = 2 N, ≈ 150 N/m", "Section 4",
                   "scenario:environment.stiffness", "N/m"),
        PaperValue("gains Λ, K_V, K_p, Γ_F, K_F, Γ_Ξ", "15, 0.3, 0.1, 1e3, 1, 0", "Section 4",
                   "text:as printed"),
        PaperValue("Γ_φ", "diag(1e-3, 1e-3, 1e-2, 1e-2)", "Section 4",
                   "text:[1e-3, 1e-2, 1e-3, 1e-2] in (34)'s order", "",
                   "read in φ(0)'s printed order; (34)'s order passes too"),
        PaperValue("φ(0)", "1e-3·[2.4, 1.132, 2.4, 16.28]", "Section 4",
                   "text:[2.4, 2.4, 1.132, −16.28]·1e-3 in (34)'s order", "",
                   "printed in the order [φ1, φ3, φ2, −φ4]; (34)'s φ1, φ3, φ4 formulas garbled"),
        PaperValue("force regulation", "regulated, \"inevitable errors … in each cycle\"",
                   "Fig. 3c", "check:force held at 2 N", "N",
                   "the gravity mismatch (φ4 − φ̂4)/l1: φ4 and F_y share a regressor column"),
        PaperValue("parameter convergence", "\"next to their convergences\"", "Fig. 3d",
                   "check:M11 identified", "",
                   "only M11 = φ1 + φ3 cos 2θ2 is excited; (6) fails for φ4 and F_y"),
        PaperValue("force-loop bandwidth", "11 rad/s (1.75 Hz)", "Fig. 4", "phantom:0:measured",
                   "rad/s", "a 0.2 N step from 2 N (linearised: 171 rad/s); the device adds what "
                   "the model lacks"),
        PaperValue("… with a 100 rad/s de-noising filter", "11 rad/s", "Fig. 4",
                   "phantom:100:measured", "rad/s", "\"affected by de-noising filtering delay\""),
    ),
}


def our_value(spec: str, summary: dict[str, Any], scenario: Any) -> float | str:
    """This project's value of a :class:`PaperValue` (NaN when the run has none)."""
    from .paper_runs import fig10_steps, phantom_force_step

    kind, _, rest = spec.partition(":")
    if kind == "text":
        return rest
    if kind == "metric":
        v = (summary.get("metrics") or {}).get(rest)
        return math.nan if v is None else float(v)
    if kind == "check":
        for c in summary.get("checks") or []:
            if c["name"] == rest:
                return math.nan if c["value"] is None else float(c["value"])
        return math.nan
    if kind == "scenario":
        v = scenario.get(rest)
        return float(v) if isinstance(v, int | float) else str(v)
    if kind == "cond12":
        rows = summary.get("gain_condition") or []
        return float(rows[0][rest]) if rows else math.nan
    if kind == "fig10":
        conditions, index, field = rest.split(":")
        run = fig10_steps(conditions)[int(index)]
        return float(getattr(run, f"{field}_rad_s"))
    if kind == "phantom":
        filt, field = rest.split(":")
        return float(getattr(phantom_force_step(float(filt)), f"{field}_rad_s"))
    raise ValueError(f"unknown value source {spec!r}")


def paper_beside(name: str, summary: dict[str, Any], scenario: Any
                 ) -> list[dict[str, Any]]:
    """The rows of lesson ``name``: quantity, paper, source, ours (a number, scaled, or
    text), unit, note.  [] for a scenario the table does not know."""
    out = []
    for row in PAPER_VALUES.get(name, ()):
        ours = our_value(row.ours, summary, scenario)
        if isinstance(ours, float):
            ours = ours * row.scale
        out.append({"quantity": row.quantity, "paper": row.paper, "source": row.source,
                    "ours": ours, "unit": row.unit, "note": row.note})
    return out
