"""A lab session's limits (:mod:`afe_lab.server.limits`), headless: the step floor, the
steps per second, the trace's bytes, the CPU budget, and the reason each one gives."""

from __future__ import annotations

import time

import pytest

from afe_lab.config.scenario import load_scenario
from afe_lab.server.limits import CpuBudget, LabLimits
from afe_lab.server.session import LabSession


def events(session: LabSession) -> list[tuple[str, str]]:
    return [(e.title, e.body) for e in session.take_events()]


def test_the_step_floor_refuses_a_finer_step_with_its_reason() -> None:
    s = LabSession("paper-sim1")
    s.replace_scenario(load_scenario("paper-sim1", {"sim.dt": 1e-6}))
    s.advance()
    (_title, body), = [e for e in events(s) if e[0] == "Scenario refused"]
    assert "sim.dt >= 0.0001" in body and "afe-lab run" in body
    assert s.sim.dt == 1e-3  # the simulation stayed as it was
    with pytest.raises(Exception, match=r"sim\.dt"):
        LabSession(load_scenario("paper-sim1", {"sim.dt": 1e-6}))
    # a lab whose lessons step finer lowers its floor to theirs
    fine = LabSession(load_scenario("paper-sim1", {"sim.dt": 2e-5}), dt_floor=2e-5)
    assert fine.sim.dt == 2e-5


def test_the_trace_is_held_to_its_bytes_and_logs_at_most_every_millisecond() -> None:
    limits = LabLimits(trace_bytes=4 * 2**20)
    s = LabSession(load_scenario("paper-sim1", {"sim.dt": 1e-4}), limits=limits)
    sim = s.sim
    assert sim.scenario.get("sim.log_every") == 10  # a row per ms, not per step
    ring_bytes = sim.trace._buf.nbytes
    assert ring_bytes <= limits.trace_bytes
    assert sim.ring_capacity == limits.trace_bytes // (8 * len(sim.columns))
    # the downloaded setup is the student's, not the live run's
    text = s.scenario_toml()
    assert "log_every = 1\n" in text and "duration = 20.0" in text
    default = LabSession("paper-sim1")
    assert default.sim.ring_capacity == 60_001  # 60 s at 1 ms: within 16 MiB
    assert default.sim.trace._buf.nbytes <= LabLimits().trace_bytes


def test_the_speed_is_held_to_the_steps_per_second() -> None:
    s = LabSession(load_scenario("paper-sim1", {"sim.dt": 1e-4}))
    s.take_events()
    s.set_speed(4.0)
    assert s.speed == pytest.approx(2.0)  # 20000 steps/s at 1e-4 s
    assert any("Speed limited to 2.0×" in t and "20,000 steps per second" in b
               for t, b in events(s))
    s.replace_scenario(load_scenario("paper-sim1"))
    s.advance()
    assert s.speed == 4.0  # the student's choice, once the step allows it


def test_the_cpu_budget_slows_a_heavy_setting_and_says_why() -> None:
    """A step that looks 200× dearer than it is (the CPU clock is scaled) exceeds the
    budget: the session runs slower than real time and the student is told why."""
    s = LabSession("paper-sim1", cpu_clock=lambda: 200.0 * time.thread_time())
    t0, wall0 = s.sim.t, time.monotonic()
    while time.monotonic() - wall0 < 2.5:
        s.advance()
        time.sleep(0.02)
    rate = (s.sim.t - t0) / (time.monotonic() - wall0)
    assert rate < 0.8, rate
    assert s.limited and s.latest_frame().limit == "cpu"
    told = [b for t, b in events(s) if "CPU budget" in t]
    assert told and "% of a processor core" in told[0] and "10 %" in told[0]
    # without the scaling the same session keeps real time
    light = LabSession("paper-sim1")
    t0, wall0 = light.sim.t, time.monotonic()
    while time.monotonic() - wall0 < 1.5:
        light.advance()
        time.sleep(0.02)
    assert (light.sim.t - t0) / (time.monotonic() - wall0) > 0.9
    assert not light.limited


def test_the_budget_bucket() -> None:
    now = [0.0]
    b = CpuBudget(0.1, burst=0.5, clock=lambda: now[0])
    assert b.allowed(1000) == 100  # the first pass measures the cost
    b.spend(0.001, 100)  # 10 µs a step
    assert b.allowed(1000) == 1000
    b.spend(0.05, 1000)  # a heavier pass: 50 µs a step
    assert b.limited is False
    for _ in range(20):
        n = b.allowed(10_000)
        b.spend(n * b.cost, n)
    assert b.limited and b.credit <= b.cost
    now[0] += 1.0  # a second later the bucket has 0.05 s (its burst)
    assert b.allowed(10_000) == int(0.05 / b.cost)


@pytest.mark.parametrize(("size", "parts", "busy", "words"), [
    (10 * 2**20, 20, 0, "too large"), (100, 1, 1, "one upload at a time"),
    (100, 10**6, 0, "impossible"), (-1, 1, 0, "impossible"), (5000, 1, 0, None),
])
def test_upload_refusals(size: int, parts: int, busy: int, words: str | None) -> None:
    reason = LabLimits().upload_refusal(size, parts, busy)
    assert (reason is None) if words is None else (words in reason)
