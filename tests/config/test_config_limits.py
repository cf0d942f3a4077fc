"""The scenario's limits: TOML size and nesting, check expressions, magnitudes of every
number (signals included), integer ranges, the noise block and the trace's size."""

from __future__ import annotations

import pytest

from afe_lab.config.expressions import parse_expression
from afe_lab.config.scenario import load_scenario
from afe_lab.config.toml_text import MAX_DEPTH, nesting_depth, parse_toml
from afe_lab.config.validation import MAX_TRACE_BYTES, check_trace_size
from afe_lab.errors import MAX_MESSAGE_CHARS, ConfigError


def test_nesting_is_counted_without_recursion() -> None:
    deep: list = []
    node = deep
    for _ in range(100_000):  # far beyond Python's recursion limit
        child: list = []
        node.append(child)
        node = child
    assert nesting_depth(deep) == MAX_DEPTH + 1  # stops counting past the limit
    assert nesting_depth({"a": {"b": [1, {"c": 2}]}}) == 4


@pytest.mark.parametrize("text", [
    "a = " + "[" * 5000 + "]" * 5000,  # RecursionError inside tomllib
    "a = " + "[" * 100 + "]" * 100,  # parses, but deeper than the limit
    "a = " + "{b = " * 3000 + "1" + "}" * 3000,
])
def test_deep_toml_is_one_config_error(text: str) -> None:
    with pytest.raises(ConfigError, match="nested too deeply") as info:
        parse_toml(text, "upload.toml")
    assert str(info.value).startswith("upload.toml: toml:")


def test_a_huge_toml_is_refused_before_parsing() -> None:
    with pytest.raises(ConfigError, match="too large"):
        parse_toml("#" * 2_000_000)


@pytest.mark.parametrize(("expr", "words"), [
    ("+".join(["t"] * 1000), "too long"),
    ("-" * 400 + "t", "too many terms"),
    ("(" * 240 + "t" + ")" * 240, "not an expression"),
    ("t.__class__", "not allowed"),
])
def test_check_expressions_are_bounded(expr: str, words: str) -> None:
    with pytest.raises(ValueError, match=words) as info:
        parse_expression(expr)
    assert len(str(info.value)) < 200  # the expression is not echoed whole


@pytest.mark.parametrize(("key", "value", "words"), [
    ("gains.K_V", 1e308, "<= 1e+09"),
    ("environment.position", -1e308, ">= -1e+09"),
    ("initial.force_hat", 1e12, "<= 1e+09"),
    ("signals.force.x", {"type": "sine", "amplitude": 1e308}, "signals.force.x.amplitude"),
    ("signals.position.y", {"type": "step", "t0": 1e300}, "signals.position.y.t0"),
    ("disturbances.noise.seed", -1, ">= 0"),
    ("disturbances.noise.seed", 2**64, "<= 9223372036854775807"),
    ("sim.log_every", 10**30, "<= 1000"),
    ("gains.K_F", 10**400, "finite"),  # an int beyond any float
    ("initial.phi_hat", {"m2": float("inf")}, "initial.phi_hat.m2"),
])
def test_every_number_has_a_range(key: str, value: object, words: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario("paper-sim1", {key: value})
    assert words in str(info.value)
    assert key.split(".")[0] in info.value.key


def test_the_noise_block_is_bounded() -> None:
    ok = load_scenario("paper-sim1", {"disturbances.noise.enabled": True,
                                      "disturbances.noise.rate": 1e5})
    assert ok.get("disturbances.noise.rate") == 1e5  # 100 samples per row
    with pytest.raises(ConfigError, match="noise samples per logged row"):
        load_scenario("paper-sim1", {"disturbances.noise.enabled": True,
                                     "disturbances.noise.rate": 1e6, "sim.log_every": 10})
    # off, the rate is only a number in its range
    load_scenario("paper-sim1", {"disturbances.noise.rate": 1e6, "sim.log_every": 10})


def test_the_trace_size_is_checked_before_it_is_allocated() -> None:
    from afe_lab import Simulation

    assert check_trace_size(20.0, 1e-3, 1, 21) == 20002
    with pytest.raises(ConfigError, match="GiB") as info:
        check_trace_size(1e5, 1e-6, 1, 21)
    assert info.value.key == "sim.duration"
    rows = MAX_TRACE_BYTES // (21 * 8)
    check_trace_size((rows - 2) * 1e-3, 1e-3, 1, 21)  # exactly the limit
    with pytest.raises(ConfigError, match=r"sim\.log_every"):
        Simulation("paper-sim1", {"sim.duration": 1e5, "sim.dt": 1e-5})
    # a live run keeps a ring of fixed size: no limit on its duration
    Simulation("paper-sim1", {"sim.duration": 1e5, "sim.dt": 1e-5}, ring_capacity=1000)


def test_messages_are_one_short_line() -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario("paper-sim1", {"gains.K_V": list(range(100_000))})
    text = str(info.value)
    assert "\n" not in text and len(text) <= MAX_MESSAGE_CHARS + 10
    with pytest.raises(ConfigError) as info:
        load_scenario("x.toml", file_text='title = "a"\nrobot = 3\n' + "x = 1\n" * 10)
    assert "\n" not in str(info.value)
