"""Time signals with analytic first and second derivatives.

Reference trajectories and desired forces (e.g. ``q_d(t) = pi/4 + pi/6 cos t``) are evaluated
inside the compiled 1 kHz Runge-Kutta loop: every waveform is written once, in
:func:`eval_signal`, on a row ``[code, fields...]``; a dataclass's :meth:`eval` calls the same
function, and returns ``(value, d/dt, d^2/dt^2)`` in one call.

Units: ``t`` is in seconds. A signal's value carries whatever unit the caller gives it (N, rad,
m, ...); the first derivative is in that unit per second and the second in that unit per
second squared. Angular frequencies are in rad/s, phases in rad.

Every signal is a frozen dataclass that validates its fields on construction and serialises to
a plain dict with :meth:`to_dict`; :func:`signal_from_dict` is the inverse and reports bad
input as a :class:`ValueError` whose message starts with the key path, e.g.
``"signals.force.omega: must be a finite number >= 0, got -1"``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from ..model.jit import njit_leaf

__all__ = [
    "SIGNAL_TYPES",
    "Chirp",
    "Constant",
    "Cosine",
    "ScalarSignal",
    "Sine",
    "SmoothSquare",
    "Step",
    "VectorSignal",
    "signal_from_dict",
]


@runtime_checkable
class ScalarSignal(Protocol):
    """A scalar function of time with analytic first and second derivatives."""

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return ``(value, d/dt, d^2/dt^2)`` at time ``t`` [s]."""
        ...

    def to_dict(self) -> dict[str, object]:
        """Return ``{"type": ..., **params}``, which round-trips through `signal_from_dict`."""
        ...


# A field limit: (operator, bound), operator one of ">=" or ">".
_Limit = tuple[str, float]


def _check_number(value: object, where: str, limit: _Limit | None = None) -> float:
    """Return ``value`` as a finite float within ``limit``, or raise ValueError naming ``where``.

    ``bool`` is rejected even though it is an ``int`` subclass.
    """
    bound = "" if limit is None else f" {limit[0]} {limit[1]:g}"
    shown = str(value) if isinstance(value, numbers.Real) else repr(value)
    message = f"{where}: must be a finite number{bound}, got {shown}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(message)
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(message)
    if limit is not None:
        op, b = limit
        if (op == ">=" and not x >= b) or (op == ">" and not x > b):
            raise ValueError(message)
    return x


#: Row codes of the compiled evaluator, in the order of `SIGNAL_TYPES`.
SIGNAL_CODES = {"constant": 0, "step": 1, "sine": 2, "cosine": 3, "square": 4, "chirp": 5}
#: Width of a signal row: the code and up to five fields.
ROW_WIDTH = 6


@njit_leaf
def eval_signal(row: np.ndarray, t: float) -> tuple[float, float, float]:
    """``(value, d/dt, d²/dt²)`` at ``t`` [s] of the signal encoded in ``row``.

    The one implementation of every waveform: the dataclasses below call it, and so
    does the compiled inner loop.  ``row = [code, fields in dataclass order...]``.
    """
    code = int(row[0])
    if code == 0:  # constant: value
        return row[1], 0.0, 0.0
    if code == 1:  # step: offset, amplitude, t0, rise_time
        offset, amp, t0, rise = row[1], row[2], row[3], row[4]
        if t < t0:
            return offset, 0.0, 0.0
        if rise == 0.0 or t >= t0 + rise:
            return offset + amp, 0.0, 0.0
        s = (t - t0) / rise
        s2 = s * s
        one_minus = 1.0 - s
        p = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
        dp = 30.0 * s2 * one_minus * one_minus
        ddp = 60.0 * s * one_minus * (1.0 - 2.0 * s)
        return offset + amp * p, amp * dp / rise, amp * ddp / (rise * rise)
    if code == 2 or code == 3:  # sine / cosine: offset, amplitude, omega, phase
        offset, amp, w, phase = row[1], row[2], row[3], row[4]
        arg = w * t + phase
        s = amp * math.sin(arg)
        c = amp * math.cos(arg)
        if code == 2:
            return offset + s, w * c, -w * w * s
        return offset + c, -w * s, -w * w * c
    if code == 4:  # smooth square: offset, amplitude, omega, sharpness
        offset, amp, w, k = row[1], row[2], row[3], row[4]
        scale = amp / math.tanh(k)
        sin_wt = math.sin(w * t)
        u = k * sin_wt
        du = k * w * math.cos(w * t)
        ddu = -k * w * w * sin_wt
        th = math.tanh(u)
        sech2 = 1.0 - th * th
        return offset + scale * th, scale * sech2 * du, scale * sech2 * (ddu - 2.0 * th * du * du)
    # chirp: offset, amplitude, omega_start, omega_end, duration
    offset, amp, w0, w1, dur = row[1], row[2], row[3], row[4], row[5]
    if t <= dur:
        rate = (w1 - w0) / dur
        phi = w0 * t + 0.5 * rate * t * t
        dphi = w0 + rate * t
        ddphi = rate
    else:
        phi = 0.5 * (w0 + w1) * dur + w1 * (t - dur)
        dphi = w1
        ddphi = 0.0
    s = amp * math.sin(phi)
    c = amp * math.cos(phi)
    return offset + s, c * dphi, c * ddphi - s * dphi * dphi


@dataclass(frozen=True)
class _SignalBase:
    """Shared validation and serialisation for the scalar signal dataclasses.

    Subclasses declare ``TYPE`` (the key in `SIGNAL_TYPES`) and ``LIMITS`` (range limits per
    field; fields not listed only need to be finite numbers). All fields are floats.
    """

    TYPE: ClassVar[str] = ""
    LIMITS: ClassVar[Mapping[str, _Limit]] = {}

    def __post_init__(self) -> None:
        cls = type(self)
        for f in fields(self):
            where = f"{cls.__name__}.{f.name}"
            value = _check_number(getattr(self, f.name), where, cls.LIMITS.get(f.name))
            object.__setattr__(self, f.name, value)
        object.__setattr__(self, "_row", np.array(self.row()))

    def row(self) -> list[float]:
        """The signal as a row ``[code, field1, ...]`` of width `ROW_WIDTH` for `eval_signal`."""
        values = [float(SIGNAL_CODES[self.TYPE])] + [float(getattr(self, f.name))
                                                      for f in fields(self)]
        return values + [0.0] * (ROW_WIDTH - len(values))

    def eval(self, t: float) -> tuple[float, float, float]:
        """Return ``(value, d/dt, d^2/dt^2)`` at time ``t`` [s]."""
        value, d1, d2 = eval_signal(self._row, float(t))  # type: ignore[attr-defined]
        return float(value), float(d1), float(d2)

    def to_dict(self) -> dict[str, object]:
        """Return ``{"type": TYPE, field: value, ...}`` (all fields, floats)."""
        out: dict[str, object] = {"type": self.TYPE}
        for f in fields(self):
            out[f.name] = getattr(self, f.name)
        return out


@dataclass(frozen=True)
class Constant(_SignalBase):
    """A constant ``value`` [signal unit]; both derivatives are zero."""

    TYPE: ClassVar[str] = "constant"

    value: float = 0.0



@dataclass(frozen=True)
class Step(_SignalBase):
    """A step from ``offset`` to ``offset + amplitude`` at ``t0`` [s].

    With ``rise_time`` > 0 [s] the transition over ``[t0, t0 + rise_time]`` is the C2-smooth
    quintic smoothstep ``p(s) = 10 s^3 - 15 s^4 + 6 s^5``, ``s = (t - t0) / rise_time``, with
    exact first and second derivatives (both zero at the two ends).

    With ``rise_time == 0`` the step is ideal: the value is ``offset`` for ``t < t0`` and
    ``offset + amplitude`` for ``t >= t0``, and both derivatives are reported as 0 everywhere;
    the Dirac impulse (and its derivative) at ``t0`` is ignored.
    """

    TYPE: ClassVar[str] = "step"
    LIMITS: ClassVar[Mapping[str, _Limit]] = {"rise_time": (">=", 0.0)}

    offset: float = 0.0
    amplitude: float = 1.0
    t0: float = 0.0
    rise_time: float = 0.0



@dataclass(frozen=True)
class Sine(_SignalBase):
    """``offset + amplitude * sin(omega * t + phase)``; ``omega`` [rad/s] >= 0, ``phase`` [rad]."""

    TYPE: ClassVar[str] = "sine"
    LIMITS: ClassVar[Mapping[str, _Limit]] = {"omega": (">=", 0.0)}

    offset: float = 0.0
    amplitude: float = 1.0
    omega: float = 1.0
    phase: float = 0.0



@dataclass(frozen=True)
class Cosine(_SignalBase):
    """``offset + amplitude * cos(omega * t + phase)``; ``omega`` [rad/s] >= 0, ``phase`` [rad].

    E.g. the paper's joint reference ``q_d(t) = pi/4 + pi/6 cos t`` is
    ``Cosine(offset=math.pi / 4, amplitude=math.pi / 6, omega=1.0)``.
    """

    TYPE: ClassVar[str] = "cosine"
    LIMITS: ClassVar[Mapping[str, _Limit]] = {"omega": (">=", 0.0)}

    offset: float = 0.0
    amplitude: float = 1.0
    omega: float = 1.0
    phase: float = 0.0



@dataclass(frozen=True)
class SmoothSquare(_SignalBase):
    """A smooth square wave ``offset + amplitude * tanh(k sin(omega t)) / tanh(k)``.

    ``k = sharpness`` (dimensionless, > 0) sets the edge steepness: small ``k`` approaches a
    sine, large ``k`` a square wave; the normalisation keeps the peaks at
    ``offset +- amplitude``. ``omega`` [rad/s] >= 0. Derivatives are exact.
    """

    TYPE: ClassVar[str] = "square"
    LIMITS: ClassVar[Mapping[str, _Limit]] = {"omega": (">=", 0.0), "sharpness": (">", 0.0)}

    offset: float = 0.0
    amplitude: float = 1.0
    omega: float = 1.0
    sharpness: float = 10.0



@dataclass(frozen=True)
class Chirp(_SignalBase):
    """A linear chirp ``offset + amplitude * sin(phi(t))``.

    For ``t <= duration`` [s] the phase is
    ``phi(t) = omega_start t + (omega_end - omega_start) t^2 / (2 duration)`` [rad], so the
    instantaneous frequency sweeps linearly from ``omega_start`` to ``omega_end`` [rad/s]
    (the same quadratic is used for ``t < 0``). After ``duration`` the sweep stops and the
    signal continues at ``omega_end``: ``phi(t) = phi(duration) + omega_end (t - duration)``.
    The phase and its rate are continuous at ``duration`` (C1 in phase); the second derivative
    of the value jumps there because the phase acceleration drops to 0.

    ``omega_start`` and ``omega_end`` must be >= 0; ``duration`` must be > 0.
    """

    TYPE: ClassVar[str] = "chirp"
    LIMITS: ClassVar[Mapping[str, _Limit]] = {
        "omega_start": (">=", 0.0),
        "omega_end": (">=", 0.0),
        "duration": (">", 0.0),
    }

    offset: float = 0.0
    amplitude: float = 1.0
    omega_start: float = 0.1
    omega_end: float = 10.0
    duration: float = 10.0



SIGNAL_TYPES: dict[str, type[_SignalBase]] = {
    "constant": Constant,
    "step": Step,
    "sine": Sine,
    "cosine": Cosine,
    "square": SmoothSquare,
    "chirp": Chirp,
}


def signal_from_dict(spec: Mapping[str, object], where: str = "signal") -> ScalarSignal:
    """Build a scalar signal from ``{"type": ..., field: number, ...}``.

    Missing fields take the dataclass defaults. ``where`` is the key path used as the prefix
    of every error message, e.g. ``"signals.force"`` gives
    ``"signals.force.omega: must be a finite number >= 0, got -1"``.

    Raises:
        ValueError: ``spec`` is not a mapping, ``type`` is missing or unknown, a field is
            unknown, or a value is not a finite number (``bool`` is not a number) or is out of
            range (omegas < 0, ``rise_time`` < 0, ``sharpness`` <= 0, ``duration`` <= 0).
    """
    valid_types = ", ".join(sorted(SIGNAL_TYPES))
    if not isinstance(spec, Mapping):
        raise ValueError(f"{where}: must be a mapping with a 'type' key, got {spec!r}")
    if "type" not in spec:
        raise ValueError(f"{where}.type: missing; must be one of {valid_types}")
    kind = spec["type"]
    if not isinstance(kind, str) or kind not in SIGNAL_TYPES:
        raise ValueError(f"{where}.type: must be one of {valid_types}, got {kind!r}")
    cls = SIGNAL_TYPES[kind]
    names = [f.name for f in fields(cls)]
    kwargs: dict[str, float] = {}
    for key, value in spec.items():
        if key == "type":
            continue
        if key not in names:
            raise ValueError(
                f"{where}.{key}: unknown field for signal type {kind!r}; "
                f"valid fields: {', '.join(names)}"
            )
        kwargs[key] = _check_number(value, f"{where}.{key}", cls.LIMITS.get(key))
    return cls(**kwargs)


@dataclass(frozen=True)
class VectorSignal:
    """A vector of independent scalar signals (e.g. one per joint or per force axis).

    ``components`` must be a non-empty tuple (a list is accepted and converted) of objects
    implementing `ScalarSignal`.
    """

    components: tuple[ScalarSignal, ...]

    def __post_init__(self) -> None:
        comps = self.components
        if isinstance(comps, list):
            comps = tuple(comps)
            object.__setattr__(self, "components", comps)
        if not isinstance(comps, tuple):
            raise ValueError(
                f"VectorSignal.components: must be a non-empty tuple of signals, got {comps!r}"
            )
        if not comps:
            raise ValueError(
                "VectorSignal.components: must contain at least 1 signal, got 0 components"
            )
        for i, c in enumerate(comps):
            if not isinstance(c, ScalarSignal):
                raise ValueError(
                    f"VectorSignal.components[{i}]: must be a ScalarSignal "
                    f"(with eval and to_dict), got {c!r}"
                )

    def __len__(self) -> int:
        """Number of components."""
        return len(self.components)

    def eval(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """Return ``(values, d/dt, d^2/dt^2)`` at ``t`` [s], one list entry per component."""
        values: list[float] = []
        rates: list[float] = []
        accels: list[float] = []
        for c in self.components:
            v, d, dd = c.eval(t)
            values.append(v)
            rates.append(d)
            accels.append(dd)
        return values, rates, accels

    def to_list(self) -> list[dict[str, object]]:
        """Return the components' `to_dict` results, the inverse of `from_specs`."""
        return [c.to_dict() for c in self.components]

    @classmethod
    def from_specs(
        cls, specs: Sequence[Mapping[str, object]], where: str = "signals"
    ) -> VectorSignal:
        """Build from a sequence of `signal_from_dict` specs; errors name ``where[i].field``."""
        if isinstance(specs, (str, bytes, Mapping)) or not isinstance(specs, Sequence):
            raise ValueError(f"{where}: must be a non-empty list of signal specs, got {specs!r}")
        if not specs:
            raise ValueError(f"{where}: must contain at least 1 signal spec, got 0")
        return cls(tuple(signal_from_dict(s, f"{where}[{i}]") for i, s in enumerate(specs)))
