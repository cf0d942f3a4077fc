"""The step called through its compiled entry (:func:`afe_lab.model.jit.compiled_entry`,
without numba's dispatch) computes exactly what the dispatched call computes, in every
setting that changes the step's argument types, and across live edits and resets."""

from __future__ import annotations

import numpy as np
import pytest

import afe_lab.simulation as simulation_module
from afe_lab.model.jit import JIT_ENABLED, compiled_entry
from afe_lab.simulation import Simulation

SETTINGS = {
    "paper-sim1": {},
    "noise": {"disturbances.noise.enabled": True},
    "flexible, both observers": {"disturbances.flexibility.enabled": True,
                                 "observers.momentum.enabled": True,
                                 "observers.disturbance.enabled": True},
    "sampled control, log every 3": {"sim.control": "sampled", "sim.log_every": 3},
}


def _run(scenario: str, overrides: dict, dispatched: bool, monkeypatch: pytest.MonkeyPatch,
         edit: dict | None = None) -> tuple[np.ndarray, np.ndarray, Simulation]:
    if dispatched:
        monkeypatch.setattr(simulation_module, "compiled_entry", lambda *a: None)
    else:
        monkeypatch.setattr(simulation_module, "compiled_entry", compiled_entry)
    sim = Simulation(scenario, {"sim.duration": 0.6, **overrides})
    for _ in range(7):
        sim.step(20)
    if edit:
        sim.apply(edit)
    while not sim.finished:
        sim.step(37)
    return sim.trace.array().copy(), sim.x.copy(), sim


@pytest.mark.skipif(not JIT_ENABLED, reason="the entry is numba's; without it there is none")
@pytest.mark.parametrize("name", list(SETTINGS))
def test_entry_and_dispatch_give_the_same_bits(name: str,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = "paper-phantom" if "flexible" in name else "paper-sim1"
    a, xa, _ = _run(scenario, SETTINGS[name], True, monkeypatch)
    b, xb, sim = _run(scenario, SETTINGS[name], False, monkeypatch)
    assert sim._step_entry is not None and sim._step_entry is not simulation_module.advance
    assert a.shape == b.shape and len(a) > 100
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(xa, xb)


@pytest.mark.skipif(not JIT_ENABLED, reason="the entry is numba's; without it there is none")
def test_a_live_edit_that_changes_the_types_resolves_the_entry_again(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # switching the noise on replaces the noise block; a gain edit changes only values
    for edit in ({"disturbances.noise.enabled": True}, {"gains.K_F": 3e-3}):
        a, xa, _ = _run("paper-sim1", {}, True, monkeypatch, edit)
        b, xb, _ = _run("paper-sim1", {}, False, monkeypatch, edit)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(xa, xb)


@pytest.mark.skipif(not JIT_ENABLED, reason="the entry is numba's; without it there is none")
def test_reset_drops_the_entry_and_reruns_identically() -> None:
    sim = Simulation("paper-sim1", {"sim.duration": 0.2})
    sim.run()
    first = sim.trace.array().copy()
    assert sim._step_entry is not None
    sim.reset()
    assert sim._step_entry is None
    sim.run()
    np.testing.assert_array_equal(first, sim.trace.array())


def test_no_entry_without_a_compiled_version() -> None:
    assert compiled_entry(lambda *a: None, (1.0,)) is None  # not a numba dispatcher


@pytest.mark.skipif(not JIT_ENABLED, reason="the entry is numba's; without it there is none")
def test_a_students_controller_steps_through_the_entry_with_the_same_bits(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The student-code step (exercises.runner) resolves its entry once per build or
    reset instead of at every chunk; a run with a live edit and a reset gives the bits
    of the dispatched run."""
    from pathlib import Path

    import afe_lab.exercises.runner as runner_module
    from afe_lab.exercises.runner import simulation_with

    solution = Path(__file__).resolve().parents[1] / "exercises" / "solutions" / "afe_update.py"

    def run(dispatched: bool) -> np.ndarray:
        monkeypatch.setattr(runner_module, "compiled_entry",
                            (lambda *a: None) if dispatched else compiled_entry)
        sim = simulation_with("paper-sim1", str(solution))
        sim.apply({"sim.duration": 0.3})
        sim.reset()
        for _ in range(5):
            sim.step(20)
        sim.apply({"disturbances.noise.enabled": True, "gains.K_F": 3e-3})
        while not sim.finished:
            sim.step(23)
        assert (sim._external_entry is runner_module.external_step) == dispatched
        return sim.trace.array().copy()

    a, b = run(True), run(False)
    assert len(a) > 100
    np.testing.assert_array_equal(a, b)
