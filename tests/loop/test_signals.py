"""Tests for afe_lab.loop.signals: analytic derivatives, spot values, serialisation, validation."""

from __future__ import annotations

import dataclasses
import importlib
import math

import pytest

sig = importlib.import_module("afe_lab.loop.signals")

H = 1e-5  # finite-difference step [s]
REL = 1e-5  # relative tolerance on derivatives


# (signal, characteristic rate [1/s], sample times [s]). The derivative tolerance is
# REL * |amplitude| * rate**n (+ REL for tiny signals), i.e. relative to the derivative scale.
CASES = [
    (sig.Constant(value=3.5), 1.0, [-1.0, 0.0, 2.0]),
    (sig.Step(offset=1.0, amplitude=2.0, t0=0.5, rise_time=0.0), 1.0, [-1.0, 0.4, 0.6, 3.0]),
    (
        sig.Step(offset=-1.0, amplitude=4.0, t0=0.5, rise_time=0.2),
        1 / 0.2,
        [0.0, 0.49, 0.51, 0.55, 0.6, 0.63, 0.69, 0.71, 2.0],
    ),
    (
        sig.Step(offset=10.0, amplitude=-3.0, t0=-1.0, rise_time=2.0),
        1 / 2.0,
        [-2.0, -0.9, 0.0, 0.3, 0.999, 1.2],
    ),
    (sig.Sine(), 1.0, [0.0, 0.3, 1.7, -2.0]),
    (sig.Sine(offset=10.0, amplitude=5.0, omega=3.0), 3.0, [0.0, 0.1, math.pi / 6, 2.5]),
    (sig.Sine(offset=-2.0, amplitude=0.7, omega=12.0, phase=1.1), 12.0, [0.0, 0.05, 1.3]),
    (sig.Sine(offset=1.0, amplitude=2.0, omega=0.0, phase=0.4), 1.0, [0.0, 5.0]),
    (sig.Cosine(offset=math.pi / 4, amplitude=math.pi / 6, omega=1.0), 1.0, [0.0, 1.0, 4.0]),
    (sig.Cosine(offset=0.0, amplitude=3.0, omega=7.0, phase=-0.8), 7.0, [-0.3, 0.2, 0.9]),
    (sig.SmoothSquare(), 10.0, [0.0, 0.5, 1.0, 3.0, 4.5]),
    (
        sig.SmoothSquare(offset=5.0, amplitude=2.0, omega=3.0, sharpness=4.0),
        12.0,
        [0.0, 0.2, 0.9, 1.05, 2.1],
    ),
    (
        sig.SmoothSquare(offset=0.0, amplitude=1.0, omega=2.0, sharpness=0.3),
        2.0,
        [0.0, 0.7, 1.6],
    ),
    (
        sig.Chirp(offset=1.0, amplitude=2.0, omega_start=1.0, omega_end=10.0, duration=5.0),
        10.0,
        [-0.5, 0.0, 0.3, 2.0, 4.9, 5.1, 7.0, 20.0],
    ),
    (
        sig.Chirp(offset=0.0, amplitude=1.0, omega_start=8.0, omega_end=2.0, duration=3.0),
        8.0,
        [0.0, 1.0, 2.99, 3.01, 6.0],
    ),
    (
        sig.Chirp(offset=-3.0, amplitude=0.5, omega_start=0.0, omega_end=0.0, duration=1.0),
        1.0,
        [0.0, 2.0],
    ),
]

IDS = [f"{type(s).__name__}-{i}" for i, (s, _, _) in enumerate(CASES)]


def _amp(s: object) -> float:
    return abs(getattr(s, "amplitude", getattr(s, "value", 1.0)))


@pytest.mark.parametrize(("s", "rate", "times"), CASES, ids=IDS)
def test_first_derivative_matches_central_difference(s, rate, times):
    tol = REL * (1.0 + _amp(s) * rate)
    for t in times:
        _, d, _ = s.eval(t)
        fd = (s.eval(t + H)[0] - s.eval(t - H)[0]) / (2 * H)
        assert d == pytest.approx(fd, abs=tol), f"t={t}"


@pytest.mark.parametrize(("s", "rate", "times"), CASES, ids=IDS)
def test_second_derivative_matches_central_difference(s, rate, times):
    tol = REL * (1.0 + _amp(s) * rate**2)
    for t in times:
        _, _, dd = s.eval(t)
        fd = (s.eval(t + H)[1] - s.eval(t - H)[1]) / (2 * H)
        assert dd == pytest.approx(fd, abs=tol), f"t={t}"


@pytest.mark.parametrize(("s", "rate", "times"), CASES, ids=IDS)
def test_second_derivative_matches_second_difference_of_value(s, rate, times):
    # A pure value-only check; a larger step because (f+ - 2f + f-)/h^2 amplifies round-off.
    h = 1e-4
    tol = 1e-4 * (1.0 + _amp(s) * rate**2)
    for t in times:
        f0, _, dd = s.eval(t)
        fd = (s.eval(t + h)[0] - 2 * f0 + s.eval(t - h)[0]) / (h * h)
        assert dd == pytest.approx(fd, abs=tol), f"t={t}"


@pytest.mark.parametrize(("s", "rate", "times"), CASES, ids=IDS)
def test_eval_returns_python_floats(s, rate, times):
    out = s.eval(times[0])
    assert isinstance(out, tuple) and len(out) == 3
    assert all(type(x) is float for x in out)


def test_every_waveform_has_one_implementation():
    """The dataclasses evaluate through the same row evaluator as the compiled loop."""
    for s in (sig.Sine(1.0, 2.0, 3.0, 0.5), sig.Chirp(0.0, 1.0, 1.0, 5.0, 2.0)):
        for t in (0.0, 0.7, 3.0):
            assert s.eval(t) == tuple(float(v) for v in sig.eval_signal(s._row, t))


# --- closed-form spot values -----------------------------------------------------------------


def test_sine_peak_at_pi_over_6_with_omega_3():
    v, d, dd = sig.Sine(offset=10.0, amplitude=5.0, omega=3.0).eval(math.pi / 6)
    assert v == pytest.approx(15.0, abs=1e-12)
    assert d == pytest.approx(0.0, abs=1e-12)
    assert dd == pytest.approx(-5.0 * 9.0, abs=1e-12)


def test_sine_phase():
    v, d, _ = sig.Sine(offset=1.0, amplitude=2.0, omega=4.0, phase=math.pi / 2).eval(0.0)
    assert v == pytest.approx(3.0, abs=1e-12)
    assert d == pytest.approx(0.0, abs=1e-12)


def test_cosine_paper_reference_trajectory():
    q = sig.Cosine(offset=math.pi / 4, amplitude=math.pi / 6, omega=1.0)
    for t in (0.0, 0.7, 2.0):
        v, d, dd = q.eval(t)
        assert v == pytest.approx(math.pi / 4 + math.pi / 6 * math.cos(t), abs=1e-14)
        assert d == pytest.approx(-math.pi / 6 * math.sin(t), abs=1e-14)
        assert dd == pytest.approx(-math.pi / 6 * math.cos(t), abs=1e-14)


def test_ideal_step_before_and_after():
    s = sig.Step(offset=2.0, amplitude=3.0, t0=1.0)
    assert s.eval(0.999) == (2.0, 0.0, 0.0)
    assert s.eval(1.0) == (5.0, 0.0, 0.0)
    assert s.eval(7.0) == (5.0, 0.0, 0.0)
    assert s.eval(-100.0) == (2.0, 0.0, 0.0)


def test_smooth_step_values_and_c2_ends():
    s = sig.Step(offset=2.0, amplitude=3.0, t0=1.0, rise_time=0.5)
    assert s.eval(0.5) == (2.0, 0.0, 0.0)
    assert s.eval(1.0) == (2.0, 0.0, 0.0)
    assert s.eval(1.5) == (5.0, 0.0, 0.0)
    assert s.eval(9.0) == (5.0, 0.0, 0.0)
    v, d, dd = s.eval(1.25)  # midpoint: p = 1/2, p' = 30/16, p'' = 0
    assert v == pytest.approx(3.5, abs=1e-14)
    assert d == pytest.approx(3.0 * 30.0 / 16.0 / 0.5, abs=1e-12)
    assert dd == pytest.approx(0.0, abs=1e-12)
    # value, rate and acceleration are continuous at both ends of the ramp
    for edge in (1.0, 1.5):
        lo, hi = s.eval(edge - 1e-12), s.eval(edge + 1e-12)
        assert lo == pytest.approx(hi, abs=1e-8)


def test_smooth_square_peaks_and_zero_crossings():
    s = sig.SmoothSquare(offset=1.0, amplitude=2.0, omega=2.0, sharpness=6.0)
    assert s.eval(math.pi / 4)[0] == pytest.approx(3.0, abs=1e-12)  # sin = 1
    assert s.eval(3 * math.pi / 4)[0] == pytest.approx(-1.0, abs=1e-12)  # sin = -1
    assert s.eval(0.0)[0] == pytest.approx(1.0, abs=1e-12)
    # slope at the zero crossing: A k w / tanh(k)
    assert s.eval(0.0)[1] == pytest.approx(2.0 * 6.0 * 2.0 / math.tanh(6.0), rel=1e-12)


def test_smooth_square_small_sharpness_approaches_sine():
    s = sig.SmoothSquare(amplitude=1.0, omega=1.0, sharpness=1e-4)
    for t in (0.3, 1.0, 2.5):
        assert s.eval(t)[0] == pytest.approx(math.sin(t), abs=1e-7)


def test_chirp_phase_and_frequency():
    c = sig.Chirp(offset=0.0, amplitude=1.0, omega_start=1.0, omega_end=5.0, duration=2.0)
    # phi(2) = 1*2 + 4*4/4 = 6; after the end phi grows at omega_end
    assert c.eval(2.0)[0] == pytest.approx(math.sin(6.0), abs=1e-14)
    assert c.eval(3.0)[0] == pytest.approx(math.sin(6.0 + 5.0), abs=1e-13)
    assert c.eval(3.0)[1] == pytest.approx(5.0 * math.cos(11.0), abs=1e-13)
    assert c.eval(3.0)[2] == pytest.approx(-25.0 * math.sin(11.0), abs=1e-12)
    # instantaneous frequency at t=1 is 3 rad/s
    _, d, _ = c.eval(1.0)
    assert d == pytest.approx(3.0 * math.cos(1.0 + 1.0), abs=1e-14)


def test_chirp_value_and_rate_continuous_at_end():
    c = sig.Chirp(offset=1.0, amplitude=2.0, omega_start=1.0, omega_end=10.0, duration=5.0)
    lo, hi = c.eval(5.0 - 1e-9), c.eval(5.0 + 1e-9)
    assert lo[0] == pytest.approx(hi[0], abs=1e-6)
    assert lo[1] == pytest.approx(hi[1], abs=1e-6)


def test_constant():
    assert sig.Constant(4).eval(123.0) == (4.0, 0.0, 0.0)
    assert sig.Constant().eval(0.0) == (0.0, 0.0, 0.0)


# --- serialisation -----------------------------------------------------------------------------


@pytest.mark.parametrize("s", [c[0] for c in CASES], ids=IDS)
def test_to_dict_round_trip(s):
    d = s.to_dict()
    assert d["type"] in sig.SIGNAL_TYPES
    assert sig.SIGNAL_TYPES[d["type"]] is type(s)
    assert set(d) == {"type"} | {f.name for f in dataclasses.fields(s)}
    back = sig.signal_from_dict(d)
    assert back == s
    assert back.eval(0.37) == s.eval(0.37)


def test_signal_types_registry():
    expected = {
        "constant": sig.Constant,
        "step": sig.Step,
        "sine": sig.Sine,
        "cosine": sig.Cosine,
        "square": sig.SmoothSquare,
        "chirp": sig.Chirp,
    }
    assert expected == sig.SIGNAL_TYPES


def test_from_dict_defaults_and_int_coercion():
    s = sig.signal_from_dict({"type": "sine", "offset": 10, "amplitude": 5, "omega": 3})
    assert s == sig.Sine(offset=10.0, amplitude=5.0, omega=3.0, phase=0.0)
    assert type(s.offset) is float
    assert sig.signal_from_dict({"type": "square"}) == sig.SmoothSquare()


def test_direct_construction_coerces_to_float():
    s = sig.Step(1, 2, 3, 4)
    assert all(type(getattr(s, f.name)) is float for f in dataclasses.fields(s))


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        sig.Sine().omega = 2.0  # type: ignore[misc]


def test_protocol():
    for s, _, _ in CASES:
        assert isinstance(s, sig.ScalarSignal)


# --- validation --------------------------------------------------------------------------------

W = "signals.force"

BAD_SPECS = [
    ({"type": "sine", "omega": -1}, f"{W}.omega: must be a finite number >= 0, got -1"),
    ({"type": "cosine", "omega": -0.5}, f"{W}.omega: must be a finite number >= 0"),
    ({"type": "square", "omega": -2.0}, f"{W}.omega: must be a finite number >= 0"),
    ({"type": "step", "rise_time": -0.1}, f"{W}.rise_time: must be a finite number >= 0"),
    ({"type": "square", "sharpness": 0}, f"{W}.sharpness: must be a finite number > 0, got 0"),
    ({"type": "square", "sharpness": -3}, f"{W}.sharpness: must be a finite number > 0"),
    ({"type": "chirp", "duration": 0.0}, f"{W}.duration: must be a finite number > 0"),
    ({"type": "chirp", "duration": -1.0}, f"{W}.duration: must be a finite number > 0"),
    ({"type": "chirp", "omega_start": -1.0}, f"{W}.omega_start: must be a finite number >= 0"),
    ({"type": "chirp", "omega_end": -1.0}, f"{W}.omega_end: must be a finite number >= 0"),
    ({"type": "sine", "amplitude": float("nan")}, f"{W}.amplitude: must be a finite number"),
    ({"type": "sine", "offset": float("inf")}, f"{W}.offset: must be a finite number"),
    ({"type": "step", "t0": float("-inf")}, f"{W}.t0: must be a finite number"),
    ({"type": "sine", "omega": float("nan")}, f"{W}.omega: must be a finite number >= 0"),
    ({"type": "constant", "value": "3"}, f"{W}.value: must be a finite number, got '3'"),
    ({"type": "constant", "value": None}, f"{W}.value: must be a finite number, got None"),
    ({"type": "constant", "value": [1.0]}, f"{W}.value: must be a finite number"),
    ({"type": "constant", "value": 1j}, f"{W}.value: must be a finite number"),
    ({"type": "constant", "value": True}, f"{W}.value: must be a finite number, got True"),
    ({"type": "sine", "omega": False}, f"{W}.omega: must be a finite number >= 0, got False"),
    ({"type": "sine", "omgea": 1.0}, f"{W}.omgea: unknown field for signal type 'sine'"),
    ({"type": "step", "phase": 1.0}, f"{W}.phase: unknown field for signal type 'step'"),
    ({"type": "triangle"}, f"{W}.type: must be one of"),
    ({"type": "Sine"}, f"{W}.type: must be one of"),
    ({"type": 3}, f"{W}.type: must be one of"),
    ({"omega": 1.0}, f"{W}.type: missing"),
    ({}, f"{W}.type: missing"),
]


@pytest.mark.parametrize(("spec", "message"), BAD_SPECS, ids=[str(s) for s, _ in BAD_SPECS])
def test_bad_spec_raises_with_key_path(spec, message):
    with pytest.raises(ValueError) as exc:
        sig.signal_from_dict(spec, W)
    assert str(exc.value).startswith(message)


@pytest.mark.parametrize("spec", [None, 3.0, "sine", ["type", "sine"]])
def test_non_mapping_spec(spec):
    with pytest.raises(ValueError, match=r"^signals\.force: must be a mapping"):
        sig.signal_from_dict(spec, W)


def test_default_where_is_signal():
    with pytest.raises(ValueError, match=r"^signal\.omega: "):
        sig.signal_from_dict({"type": "sine", "omega": -1})


def test_type_error_lists_valid_types():
    with pytest.raises(ValueError) as exc:
        sig.signal_from_dict({"type": "triangle"}, W)
    for name in sig.SIGNAL_TYPES:
        assert name in str(exc.value)
    assert "'triangle'" in str(exc.value)


BAD_CONSTRUCTIONS = [
    (lambda: sig.Sine(omega=-1.0), "Sine.omega: must be a finite number >= 0, got -1.0"),
    (lambda: sig.Cosine(omega=-1.0), "Cosine.omega: must be a finite number >= 0"),
    (lambda: sig.Sine(phase=float("nan")), "Sine.phase: must be a finite number, got nan"),
    (lambda: sig.Step(rise_time=-1.0), "Step.rise_time: must be a finite number >= 0"),
    (lambda: sig.Step(t0=float("inf")), "Step.t0: must be a finite number, got inf"),
    (
        lambda: sig.SmoothSquare(sharpness=0.0),
        "SmoothSquare.sharpness: must be a finite number > 0",
    ),
    (lambda: sig.SmoothSquare(omega=-3.0), "SmoothSquare.omega: must be a finite number >= 0"),
    (lambda: sig.Chirp(duration=0.0), "Chirp.duration: must be a finite number > 0"),
    (lambda: sig.Chirp(omega_end=-2.0), "Chirp.omega_end: must be a finite number >= 0"),
    (lambda: sig.Constant(True), "Constant.value: must be a finite number, got True"),
    (lambda: sig.Constant("1"), "Constant.value: must be a finite number, got '1'"),
    (lambda: sig.Sine(amplitude=None), "Sine.amplitude: must be a finite number, got None"),
]


@pytest.mark.parametrize(
    ("make", "message"), BAD_CONSTRUCTIONS, ids=[m for _, m in BAD_CONSTRUCTIONS]
)
def test_bad_direct_construction_raises(make, message):
    with pytest.raises(ValueError) as exc:
        make()
    assert str(exc.value).startswith(message)


def test_boundary_values_are_accepted():
    sig.Sine(omega=0.0)
    sig.Step(rise_time=0.0)
    sig.Chirp(omega_start=0.0, omega_end=0.0, duration=1e-9)
    sig.SmoothSquare(sharpness=1e-9, omega=0.0)


# --- VectorSignal ------------------------------------------------------------------------------


def test_vector_signal_eval():
    comps = (sig.Constant(2.0), sig.Sine(amplitude=3.0, omega=2.0), sig.Step(t0=1.0))
    v = sig.VectorSignal(comps)
    assert len(v) == 3
    vals, rates, accels = v.eval(1.5)
    for i, c in enumerate(comps):
        assert (vals[i], rates[i], accels[i]) == c.eval(1.5)
    assert all(isinstance(x, list) and len(x) == 3 for x in (vals, rates, accels))


def test_vector_signal_accepts_list():
    v = sig.VectorSignal([sig.Constant(1.0), sig.Constant(2.0)])
    assert isinstance(v.components, tuple)
    assert v.eval(0.0) == ([1.0, 2.0], [0.0, 0.0], [0.0, 0.0])


def test_vector_signal_specs_round_trip():
    specs = [{"type": "cosine", "offset": 0.785, "amplitude": 0.5}, {"type": "constant"}]
    v = sig.VectorSignal.from_specs(specs)
    assert sig.VectorSignal.from_specs(v.to_list()) == v


def test_vector_signal_bad_inputs():
    with pytest.raises(ValueError, match=r"^VectorSignal\.components: must contain"):
        sig.VectorSignal(())
    with pytest.raises(ValueError, match=r"^VectorSignal\.components: must be"):
        sig.VectorSignal(sig.Constant(1.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^VectorSignal\.components\[1\]: must be a ScalarSignal"):
        sig.VectorSignal((sig.Constant(1.0), 3.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^q_d\[1\]\.omega: must be a finite number >= 0"):
        sig.VectorSignal.from_specs([{"type": "sine"}, {"type": "sine", "omega": -1}], "q_d")
    with pytest.raises(ValueError, match=r"^q_d: must contain"):
        sig.VectorSignal.from_specs([], "q_d")
    with pytest.raises(ValueError, match=r"^q_d: must be a non-empty list"):
        sig.VectorSignal.from_specs({"type": "sine"}, "q_d")  # type: ignore[arg-type]
