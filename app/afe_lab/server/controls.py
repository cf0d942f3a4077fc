"""What the lab's controls are: labels, ranges, display units and the scenario keys
they write.  Pure data, no viser: :mod:`afe_lab.server.gui` turns each
:class:`Control` into a widget, and the tests read the same list headless.

Labels carry the paper's symbols ("Λ", "K_V", "K_p", "Γ_φ", "Γ_F", "Γ_Ξ", "K_F",
"K_e").  A gain is shown in display units ``value = display × scale`` with
``scale`` a power of 10³ chosen so that the slider's companion number box shows a
readable number (Γ_F = 5×10⁴ N/m is shown as 50 in "Γ_F [10³ N/m]").  K_e is on a
log scale (the slider moves log₁₀ K_e from 2 to 5), with an exact number box beside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..config.gains import first
from ..config.schema import schema_field
from ..loop.signals import SIGNAL_TYPES

#: The gains of the paper, in the order of the panel: (key, symbol).
GAINS: tuple[tuple[str, str], ...] = (
    ("gains.Lambda", "Λ"),
    ("gains.K_V", "K_V"),
    ("gains.K_p", "K_p"),
    ("gains.Gamma_phi", "Γ_φ"),
    ("gains.Gamma_F", "Γ_F"),
    ("gains.Gamma_Xi", "Γ_Ξ"),
    ("gains.K_F", "K_F"),
)

K_E_MIN, K_E_MAX = 100.0, 1e5  # N/m, the log slider's range
SPEED_MIN, SPEED_MAX = 0.1, 4.0  # × real time

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def power_text(exponent: int) -> str:
    """``10³``, ``10⁻⁶``."""
    return "10" + str(exponent).translate(_SUPERSCRIPT)


def display_scale(value: float) -> float:
    """A power of 10³ such that ``value / scale`` is in [0.1, 1000) (1 when it already is)."""
    v = abs(float(value))
    if v == 0.0 or not math.isfinite(v):
        return 1.0
    e = math.floor(math.log10(v))
    if -1 <= e <= 2:
        return 1.0
    return 10.0 ** (3 * math.floor(e / 3))


def nice_ceiling(x: float) -> float:
    """The smallest of 1, 2, 5 × 10^k that is >= x (x > 0)."""
    if x <= 0 or not math.isfinite(x):
        return 1.0
    e = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10.0**e >= x * (1 - 1e-12):
            return m * 10.0**e
    return 10.0 ** (e + 1)  # pragma: no cover


def slider_step(span: float) -> float:
    """About a thousand positions over ``span``, as a power of ten."""
    if span <= 0:
        return 1.0
    return 10.0 ** (math.floor(math.log10(span)) - 3)


def unit_text(unit: str, scale: float) -> str:
    if scale == 1.0:
        return f" [{unit}]" if unit else ""
    p = power_text(round(math.log10(scale)))
    return f" [{p} {unit}]" if unit else f" [×{p}]"


def hatted(name: str) -> str:
    """``m2`` → ``m̂2``, ``phi1`` → ``φ̂1``: the estimate's symbol."""
    if name.startswith("phi"):
        return "φ̂" + name[3:]
    return name[:1] + "\u0302" + name[1:]


@dataclass(frozen=True)
class Control:
    """One control of the panel.

    ``kind``: "slider" (linear, display units), "log_slider" (display = log₁₀ value),
    "number", "checkbox", "dropdown", "text" (a locked value shown as text).  ``target``
    says what a change writes:

    * ``("key", dotted)`` — the scenario key, value = display × scale (or 10**display);
    * ``("signal", dotted, field)`` — one field of a signal table;
    * ``("table", dotted, name)`` — one entry of a table (initial.phi_hat);
    * ``("axis", dotted, axis)`` — membership of an axis in a list (estimate_axes);
    * ``("speed",)``, ``("robot",)`` — session settings, not scenario keys.
    """

    name: str
    label: str
    kind: str
    target: tuple[str, ...]
    initial: Any
    group: str
    min: float = 0.0
    max: float = 1.0
    step: float = 0.01
    scale: float = 1.0
    hint: str = ""
    options: tuple[str, ...] = ()
    marks: tuple[tuple[float, str], ...] | None = None
    effect: str = "live"  # live | next-reset | reset (structural)
    pair: str | None = None  # name of the twin control (log slider <-> number box)
    locked: bool = False  # shown read-only (disabled): every change is refused
    strict: bool = False  # refuse a value outside [min, max] (a lesson's range), not clamp

    def to_value(self, display: Any) -> Any:
        """The scenario value of a display value (clamped to the control's range; a
        ``strict`` control refuses a value outside it, a ``locked`` one every value)."""
        if self.locked:
            raise ValueError(f"{self.label}: locked in this lesson (shown, not editable)")
        if self.kind in ("checkbox",):
            if self.strict and not isinstance(display, bool):
                raise ValueError(f"{self.label}: {display!r} is not true or false")
            return bool(display)
        if self.kind == "dropdown":
            if str(display) not in self.options:
                raise ValueError(f"{self.label}: {display!r} is not one of {list(self.options)}")
            return str(display)
        if isinstance(display, bool):
            raise ValueError(f"{self.label}: {display!r} is not a number")
        x = float(display)
        if not math.isfinite(x):
            raise ValueError(f"{self.label}: not a finite number")
        if self.strict:
            self._refuse_outside(x)
        x = min(max(x, self.min), self.max)
        if self.kind == "log_slider":
            return float(10.0**x)
        return x * self.scale

    def _refuse_outside(self, x: float) -> None:
        """ValueError naming the value and the range when ``x`` (display units) is outside
        [min, max] by more than rounding (a log slider's range is shown in values)."""
        slack = 1e-9 * max(abs(self.min), abs(self.max), 1e-300)
        if self.min - slack <= x <= self.max + slack:
            return
        if self.kind == "log_slider":
            v, lo, hi = 10.0 ** min(x, 308.0), 10.0**self.min, 10.0**self.max
        else:
            v, lo, hi = x * self.scale, self.min * self.scale, self.max * self.scale
        raise ValueError(f"{self.label}: {v:g} is outside this lesson's range [{lo:g}, {hi:g}]")

    def to_display(self, value: Any) -> Any:
        if self.kind in ("checkbox", "dropdown"):
            return value
        if self.kind == "text":
            return str(value)
        v = float(value)
        d = math.log10(max(v, 1e-300)) if self.kind == "log_slider" else v / self.scale
        d = min(max(d, self.min), self.max)
        return round_to_step(d, self.step)


def round_to_step(x: float, step: float) -> float:
    digits = max(0, -math.floor(math.log10(step))) if step > 0 else 6
    return round(x, digits)


@dataclass
class ControlSet:
    controls: list[Control] = field(default_factory=list)

    def add(self, c: Control) -> Control:
        self.controls.append(c)
        return c

    def by_name(self) -> dict[str, Control]:
        return {c.name: c for c in self.controls}

    def groups(self) -> list[str]:
        out: list[str] = []
        for c in self.controls:
            if c.group not in out:
                out.append(c.group)
        return out

    def labels(self) -> list[str]:
        return [c.label for c in self.controls]


def _gain_control(key: str, symbol: str, value: Any, group: str) -> Control:
    spec = schema_field(key)
    v0 = first(value)
    ref = v0 if v0 > 0 else first(spec.default)
    scale = display_scale(ref)
    top = nice_ceiling(10.0 * ref / scale)
    step = slider_step(top)
    low = step if spec.low_open else 0.0
    return Control(
        name=key, label=f"{symbol}{unit_text(spec.unit, scale)}", kind="slider",
        target=("key", key), initial=round_to_step(min(max(v0 / scale, low), top), step),
        group=group, min=low, max=top, step=step, scale=scale,
        hint=spec.doc + (" Sets every axis to this value." if isinstance(value, list) else ""),
    )


def _linear(name: str, label: str, unit: str, target: tuple[str, ...], value: float,
            group: str, low: float, high: float, hint: str = "", effect: str = "live",
            step: float | None = None) -> Control:
    scale = display_scale(max(abs(low), abs(high)))
    lo, hi = low / scale, high / scale
    st = step / scale if step else slider_step(hi - lo)
    return Control(name=name, label=f"{label}{unit_text(unit, scale)}", kind="slider",
                   target=target,
                   initial=round_to_step(min(max(value / scale, lo), hi), st), group=group,
                   min=lo, max=hi, step=st, scale=scale, hint=hint, effect=effect)


def signal_fields(spec: Mapping[str, Any]) -> dict[str, float]:
    """The GUI's view of a signal: offset, amplitude, omega (and t0 for steps)."""
    kind = spec.get("type", "constant")
    if kind == "constant":
        return {"offset": float(spec.get("value", 0.0)), "amplitude": 0.0, "omega": 1.0}
    omega = spec.get("omega", spec.get("omega_start", 1.0))
    return {"offset": float(spec.get("offset", 0.0)),
            "amplitude": float(spec.get("amplitude", 0.0)), "omega": float(omega),
            "t0": float(spec.get("t0", 0.0))}


def build_signal(kind: str, fields: Mapping[str, float], base: Mapping[str, Any]) -> dict[str, Any]:
    """A full signal table from the GUI fields; keeps other fields of ``base`` of the same type."""
    if kind not in SIGNAL_TYPES:
        raise ValueError(f"unknown signal type {kind!r}; types: {sorted(SIGNAL_TYPES)}")
    off, amp, om = fields["offset"], fields["amplitude"], fields["omega"]
    same = base.get("type") == kind
    if kind == "constant":
        return {"type": "constant", "value": off}
    if kind == "step":
        return {"type": "step", "offset": off, "amplitude": amp,
                "t0": float(fields.get("t0", 0.0)),
                "rise_time": float(base.get("rise_time", 0.2)) if same else 0.2}
    if kind in ("sine", "cosine"):
        return {"type": kind, "offset": off, "amplitude": amp, "omega": om,
                "phase": float(base.get("phase", 0.0)) if same else 0.0}
    if kind == "square":
        return {"type": "square", "offset": off, "amplitude": amp, "omega": om,
                "sharpness": float(base.get("sharpness", 10.0)) if same else 10.0}
    # chirp: sweep from ω to 5ω over 20 s
    return {"type": "chirp", "offset": off, "amplitude": amp, "omega_start": om,
            "omega_end": 5.0 * om, "duration": 20.0}


def build_controls(sim: Any, robots: list[str] | None = None) -> ControlSet:
    """The controls for a simulation (its robot's axes, force axes and parameters)."""
    sc = sim.scenario
    cs = ControlSet()
    # ---- run
    cs.add(Control(name="speed", label="Speed [× real time]", kind="slider", target=("speed",),
                   initial=1.0, group="Run", min=SPEED_MIN, max=SPEED_MAX, step=0.1,
                   marks=((0.1, "0.1"), (1.0, "1"), (2.0, "2"), (3.0, "3"), (4.0, "4")),
                   hint="Simulated seconds per wall-clock second."))
    # ---- gains
    for key, symbol in GAINS:
        cs.add(_gain_control(key, symbol, sc.get(key), "Controller gains"))
    # ---- environment
    kind = sc.get("environment.type")
    if kind in ("wall", "spring"):
        k_e = float(sc.get("environment.stiffness"))
        axis = sc.get("environment.axis")
        log_v = math.log10(min(max(k_e, K_E_MIN), K_E_MAX))
        cs.add(Control(name="environment.stiffness:log", label="K_e [N/m] (log scale)",
                       kind="log_slider", target=("key", "environment.stiffness"),
                       initial=round(log_v, 2), group="Environment", min=2.0, max=5.0,
                       step=0.01, marks=((2.0, "10²"), (3.0, "10³"), (4.0, "10⁴"), (5.0, "10⁵")),
                       hint="Environment stiffness K_e, log scale from 100 to 10⁵ N/m; "
                       "the box beside the slider shows log₁₀ K_e.",
                       pair="environment.stiffness"))
        cs.add(Control(name="environment.stiffness", label="K_e [N/m]", kind="number",
                       target=("key", "environment.stiffness"), initial=round(k_e, 3),
                       group="Environment", min=K_E_MIN, max=K_E_MAX, step=1.0,
                       hint="Environment stiffness K_e (exact value).",
                       pair="environment.stiffness:log"))
        x_e = float(sc.get("environment.position"))
        what = "wall" if kind == "wall" else "spring rest"
        cs.add(Control(name="environment.position", label=f"{axis}_e {what} [m]", kind="slider",
                       target=("key", "environment.position"), initial=round(x_e, 3),
                       group="Environment", min=round(x_e - 0.2, 3), max=round(x_e + 0.2, 3),
                       step=0.001, hint=f"Position {axis}_e of the {what} along the task axis "
                       f"{axis}."))
        cs.add(Control(name="environment.friction.enabled", label="Contact friction",
                       kind="checkbox", target=("key", "environment.friction.enabled"),
                       initial=bool(sc.get("environment.friction.enabled")), group="Environment",
                       hint="Friction tangential to the wall: F_t = sgn(v)(c0 + c1|v|)."))
        cs.add(_linear("environment.friction.c0", "c0 Coulomb", "N",
                       ("key", "environment.friction.c0"),
                       float(sc.get("environment.friction.c0")), "Environment", 0.0, 10.0))
        cs.add(_linear("environment.friction.c1", "c1 viscous", "N·s/m",
                       ("key", "environment.friction.c1"),
                       float(sc.get("environment.friction.c1")), "Environment", 0.0, 20.0))
    # ---- desired force, per force axis
    for k in sim.force_axes:
        a = sim.task_axes[k]
        key = f"signals.force.{a}"
        spec = sc.get("signals.force").get(a, {"type": "constant", "value": 0.0})
        f = signal_fields(spec)
        group = f"Desired force F_d{a}"
        cs.add(Control(name=f"{key}:type", label="Waveform", kind="dropdown",
                       target=("signal", key, "type"), initial=spec.get("type", "constant"),
                       group=group, options=tuple(SIGNAL_TYPES),
                       hint="constant: offset only; step: offset → offset + amplitude at the "
                       "moment you choose it; chirp: ω → 5ω over 20 s."))
        top = nice_ceiling(max(2.0 * (abs(f["offset"]) + abs(f["amplitude"])), 10.0))
        cs.add(_linear(f"{key}:offset", f"F_d{a} offset", "N", ("signal", key, "offset"),
                       f["offset"], group, -top if f["offset"] < 0 else 0.0, top, step=0.1))
        cs.add(_linear(f"{key}:amplitude", f"F_d{a} amplitude", "N",
                       ("signal", key, "amplitude"), f["amplitude"], group, 0.0, top,
                       step=0.1))
        cs.add(_linear(f"{key}:omega", f"F_d{a} ω", "rad/s", ("signal", key, "omega"),
                       f["omega"], group, 0.0, nice_ceiling(max(3.0 * f["omega"], 10.0)),
                       step=0.05))
    # ---- position trajectory, per position axis with a signal
    for a in sim.task_axes:
        if sim.task_axes.index(a) in sim.force_axes:
            continue
        spec = sc.get("signals.position").get(a)
        if spec is None:
            continue
        f = signal_fields(spec)
        key = f"signals.position.{a}"
        group = f"Desired position p_d{a}"
        top = nice_ceiling(max(2.0 * abs(f["amplitude"]), 0.1))
        cs.add(_linear(f"{key}:amplitude", f"p_d{a} amplitude", "m",
                       ("signal", key, "amplitude"), f["amplitude"], group, 0.0, top,
                       step=0.001))
        cs.add(_linear(f"{key}:omega", f"p_d{a} ω", "rad/s", ("signal", key, "omega"),
                       f["omega"], group, 0.0, nice_ceiling(max(3.0 * f["omega"], 5.0)),
                       step=0.05))
    # ---- disturbances
    cs.add(Control(name="disturbances.noise.enabled", label="Velocity noise", kind="checkbox",
                   target=("key", "disturbances.noise.enabled"),
                   initial=bool(sc.get("disturbances.noise.enabled")), group="Disturbances",
                   hint="White noise on the measured joint velocities."))
    cs.add(_linear("disturbances.noise.sigma", "σ noise", "rad/s",
                   ("key", "disturbances.noise.sigma"), float(sc.get("disturbances.noise.sigma")),
                   "Disturbances", 0.0, 0.05, step=1e-4))
    cs.add(Control(name="disturbances.flexibility.enabled", label="Joint flexibility (resets)",
                   kind="checkbox", target=("key", "disturbances.flexibility.enabled"),
                   initial=bool(sc.get("disturbances.flexibility.enabled")),
                   group="Disturbances", effect="reset",
                   hint="Elastic joints, eq. (36): a structural change, the run restarts."))
    k_m = first(sc.get("disturbances.flexibility.stiffness"))
    ctl = _gain_control("disturbances.flexibility.stiffness", "K_m joint stiffness", k_m,
                        "Disturbances")
    cs.add(Control(**{**ctl.__dict__, "effect": "reset",
                      "hint": "Joint stiffness K_m (applies with flexibility on; resets)."}))
    # ---- initial estimates
    given = sc.get("initial.phi_hat")
    for k, (name, param) in enumerate(zip(sim.adapted_names, sim.nominal_model.adapted,
                                          strict=True)):
        phi0 = float(given.get(name, sim.nominal_model.phi_urdf[k]))
        true = float(sim.true_model.phi[k])
        big = max(abs(phi0), abs(true), 1e-9)
        low = 0.0 if (phi0 >= 0 and true >= 0) else -3.0 * big
        cs.add(_linear(f"initial.phi_hat.{name}", f"{hatted(name)}(0)", param.unit,
                       ("table", "initial.phi_hat", name), float(phi0), "Initial estimates",
                       low, nice_ceiling(3.0 * big) if low == 0.0 else 3.0 * big,
                       hint=f"Initial estimate of {param.description}; applies at the next "
                       "Reset.", effect="next-reset"))
    # ---- F̂ directions
    for a in sim.task_axes:
        est = [sim.task_axes[i] for i in sim.estimate_axes]
        cs.add(Control(name=f"controller.estimate_axes:{a}", label=f"F̂ estimates along {a}",
                       kind="checkbox", target=("axis", "controller.estimate_axes", a),
                       initial=a in est, group="Force estimator", effect="reset",
                       hint="Directions in which the AFE estimates F̂ (Remark 1); "
                       "changing them restarts the run."))
    if robots:
        cs.add(Control(name="robot", label="Robot (resets)", kind="dropdown", target=("robot",),
                       initial=sim.definition.name, group="Force estimator",
                       options=tuple(robots), effect="reset",
                       hint="Another robot: a structural change that restarts the lesson."))
    return cs
