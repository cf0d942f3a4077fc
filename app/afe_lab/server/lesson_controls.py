"""The controls a lesson declares (``[[lesson.controls]]``, lessons/README.md) as the
lab's :class:`~.controls.Control` s, and the panel's whole control set for a lesson.

Pure data, no viser (the tests read the same list headless).  A lesson's control is

* a number: a slider over the lesson's ``[min, max]`` (``scale = "log"``: the slider
  moves log₁₀ of the value, as the generic K_e slider does, with an exact number box
  beside it), ``step`` when the lesson gives one;
* a toggle for a boolean, a menu of the schema's choices for a choice;
* ``locked``: shown read-only (disabled) with its value.

Every lesson control is ``strict``: a value outside the lesson's range (or not among
the menu's choices) is refused with a one-line reason, never clamped — whatever a
browser sends.  :func:`panel_controls` puts them first (after the Run group), in the
folder :data:`LESSON_GROUP`; with ``[lesson] settings = "listed"`` (the default) the
generic controls of :func:`~.controls.build_controls` are left out (only the Run group
and the robot menu remain), with ``"all"`` every generic control of a key the lesson
does not list is added after them (a listed key has the lesson's control only: its
range and its lock hold).
"""

from __future__ import annotations

import math
from typing import Any

from ..config.gains import first
from ..config.schema import schema_field
from ..simulation import LIVE_PREFIXES, RESET_PREFIXES
from .controls import Control, ControlSet, build_controls, power_text, slider_step

#: The folder of the lesson's own controls.
LESSON_GROUP = "This lesson"
#: The group of the robot menu (drawn beside the lesson menu, not as a folder).
NAVIGATION = "Navigation"
#: Tables the session edits entry by entry (:meth:`~.session.LabSession.request_table`).
TABLE_KEYS = ("initial.phi_hat",)


def effect_of(key: str) -> str:
    """How :meth:`~afe_lab.simulation.Simulation.apply` takes a change of ``key``: "live",
    "next-reset" (initial conditions) or "reset" (a structural change: the run restarts)."""
    if key.startswith(LIVE_PREFIXES):
        return "live"
    if key.startswith(RESET_PREFIXES):
        return "next-reset"
    return "reset"


def target_of(key: str) -> tuple[str, ...]:
    """What a change of ``key`` writes: one entry of a table the session edits, or the key."""
    parent, _, name = key.rpartition(".")
    if parent in TABLE_KEYS:
        return ("table", parent, name)
    return ("key", key)


def written_key(c: Control) -> str | None:
    """The dotted scenario key a control writes (None: a session setting)."""
    kind = c.target[0]
    if kind == "table":
        return f"{c.target[1]}.{c.target[2]}"
    if kind in ("key", "signal", "axis"):
        return c.target[1]
    return None


def _current(sim: Any, lc: Any) -> Any:
    """The simulation's value of the lesson control's key (a preset or an upload may have
    changed it), else the lesson's."""
    try:
        value = sim.scenario.get(lc.key)
    except (KeyError, TypeError):
        return lc.value
    return lc.value if value is None else value


def _label(lc: Any) -> str:
    unit = lc.unit if lc.kind == "number" else ""
    return f"{lc.label} [{unit}]" if unit and "[" not in lc.label else lc.label


def _hint(lc: Any, effect: str, note: str = "") -> str:
    text = lc.help or ""
    if effect == "reset" and not lc.locked:
        text += " Changing it restarts the run (a structural change)."
    elif effect == "next-reset" and not lc.locked:
        text += " Applies at the next Reset."
    return (text + note).strip()


def _text(value: Any, unit: str) -> str:
    if isinstance(value, list):
        shown = ", ".join(_text(v, "") for v in value)
    elif isinstance(value, float):
        shown = f"{value:g}"
    else:
        shown = str(value)
    return f"{shown} {unit}".strip() if unit else shown


def lesson_control(sim: Any, lc: Any) -> list[Control]:
    """The lab's widgets of one lesson control (two for a log-scale number: the slider
    and its exact box)."""
    key, effect = lc.key, effect_of(lc.key)
    name, label = f"lesson:{key}", _label(lc)
    value = _current(sim, lc)
    common = {"target": target_of(key), "group": LESSON_GROUP, "effect": effect,
              "strict": True}
    if lc.locked:
        if lc.kind == "bool" and isinstance(value, bool):
            return [Control(name=name, label=label, kind="checkbox", initial=value,
                            hint=_hint(lc, effect), locked=True, **common)]
        if lc.kind == "choice" and lc.choices and value in lc.choices:
            return [Control(name=name, label=label, kind="dropdown", initial=str(value),
                            options=tuple(str(c) for c in lc.choices),
                            hint=_hint(lc, effect), locked=True, **common)]
        return [Control(name=name, label=label, kind="text", initial=_text(value, lc.unit),
                        hint=_hint(lc, effect), locked=True, **common)]
    if lc.kind == "bool":
        return [Control(name=name, label=label, kind="checkbox", initial=bool(value),
                        hint=_hint(lc, effect), **common)]
    if lc.kind == "choice":
        return [Control(name=name, label=label, kind="dropdown", initial=str(value),
                        options=tuple(str(c) for c in lc.choices), hint=_hint(lc, effect),
                        **common)]
    v = float(first(value))
    lo, hi = float(lc.min), float(lc.max)
    note = " Sets every axis to this value." if isinstance(value, list) else ""
    if not lo <= v <= hi:
        note += f" Now {v:g} (set by a preset or an upload), outside the slider's range."
    integer = schema_field(key).kind == "int"
    if lc.scale == "log":
        log_lo, log_hi = math.log10(lo), math.log10(hi)
        marks = tuple((float(e), power_text(e))
                      for e in range(math.ceil(log_lo - 1e-9), math.floor(log_hi + 1e-9) + 1))
        shown = min(max(math.log10(v) if v > 0 else log_lo, log_lo), log_hi)
        box_step = lc.step or 10.0 ** (math.floor(math.log10(lo)) - 2)
        return [
            Control(name=f"{name}:log", label=f"{label} (log scale)", kind="log_slider",
                    initial=round(shown, 2), min=log_lo, max=log_hi, step=0.01,
                    marks=marks or None, pair=name,
                    hint=_hint(lc, effect, note + f" Log scale from {lo:g} to {hi:g}; the box "
                               "beside the slider shows log₁₀ of the value."), **common),
            Control(name=name, label=label, kind="number", initial=min(max(v, lo), hi),
                    min=lo, max=hi, step=box_step, pair=f"{name}:log",
                    hint=_hint(lc, effect, note + " (exact value)"), **common),
        ]
    step = lc.step or (1.0 if integer else slider_step(hi - lo))
    if integer:
        step = max(1.0, round(step))
    return [Control(name=name, label=label, kind="slider", initial=min(max(v, lo), hi),
                    min=lo, max=hi, step=step, hint=_hint(lc, effect, note), **common)]


def lesson_controls(sim: Any, lesson: Any) -> list[Control]:
    """Every control the lesson declares, in its order (but an estimate the simulation's
    robot does not have: the lesson on another robot, from the robot menu)."""
    out: list[Control] = []
    for lc in lesson.controls:
        target = target_of(lc.key)
        if target[0] == "table" and target[2] not in getattr(sim, "adapted_names", ()):
            continue
        out.extend(lesson_control(sim, lc))
    return out


def panel_controls(sim: Any, robots: list[str] | None, lesson: Any | None) -> ControlSet:
    """The panel's controls: the Run group, the lesson's own controls (if ``lesson``),
    then the generic ones the lesson's ``settings`` leave editable (all of them for a
    plain scenario; with ``"listed"`` the desired force's waveform only, unless the lesson
    lists a ``signals.force`` key itself), and the robot menu (:data:`NAVIGATION`)."""
    generic = build_controls(sim, robots)
    cs = ControlSet()
    for c in generic.controls:
        if c.group == "Run":
            cs.add(c)
    listed: set[str] = set()
    if lesson is not None:
        for c in lesson_controls(sim, lesson):
            cs.add(c)
            listed.add(c.target[1] if c.target[0] == "key" else f"{c.target[1]}.{c.target[2]}")
    every = lesson is None or lesson.settings == "all"
    # the desired force F_d is the experiment's input, not a setting of the loop: its
    # waveform stays in the student's hands unless the lesson lists a key of its own
    waveform = not any(k.startswith(FORCE_SIGNALS) for k in listed)
    for c in generic.controls:
        if c.group == "Run":
            continue
        key = written_key(c)
        if c.target == ("robot",):
            cs.add(Control(**{**c.__dict__, "group": NAVIGATION}))
        elif (every or (waveform and is_force_waveform(c))) and key not in listed:
            cs.add(c)
    return cs


#: The scenario keys of the desired force's waveforms (``signals.force.<axis>``).
FORCE_SIGNALS = "signals.force"


def is_force_waveform(c: Control) -> bool:
    """Whether ``c`` sets the desired force F_d's waveform (type, offset, amplitude, ω)."""
    return c.target[0] == "signal" and str(c.target[1]).startswith(FORCE_SIGNALS + ".")
