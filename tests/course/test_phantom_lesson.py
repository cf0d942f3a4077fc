"""The paper-phantom lesson (lessons/08-paper-phantom): the paper's Section 4 experiment.

A PHANToM Premium 1.5 (joint 3 locked) regulates F_d = 2 N in y against a 150 N/m spring
fixed to the tool and tracks a sideways sine in x, with the paper's gains and φ̂(0).
These tests run it headless and check that

* the scenario is the paper's (gains, φ̂(0) and Γ_φ re-ordered from the printed order,
  spring);
* the run passes its [[checks]], within the motors' peak torques and the joint range;
* the checks fail on runs that miss them (the printed sign of (10), a raw force step,
  a velocity filter slow enough to spoil the tracking);
* the φ̂ adapt: the turret inertia M11 = φ1 + φ3 cos 2θ2 is identified, while φ4 and F̂_y
  share one regressor direction, so F̂_y − F_y = (φ4 − φ̂4)/l1 at the end;
* every task of the lesson ([[lesson.tasks]]) passes or fails its checks as it says.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

_APP = Path(__file__).resolve().parents[2] / "app"
if str(_APP) not in sys.path:
    sys.path.insert(0, str(_APP))

from afe_lab.analysis.summary import summarize  # noqa: E402
from afe_lab.config.scenario import load_scenario  # noqa: E402
from afe_lab.course.catalog import expected_outcome, list_lessons  # noqa: E402
from afe_lab.simulation import Simulation  # noqa: E402

LESSON = "paper-phantom"
L1 = 0.215
NAMES = ("phi1", "phi2", "phi3", "phi4")
# The paper prints φ(0) = 1e-3·[2.4, 1.132, 2.4, 16.28] in the order [φ1, φ3, φ2, −φ4].
PHI_HAT0_PAPER = 1e-3 * np.array([2.4, 1.132, 2.4, 16.28])
PHI_HAT0 = np.array([PHI_HAT0_PAPER[0], PHI_HAT0_PAPER[2], PHI_HAT0_PAPER[1],
                     -PHI_HAT0_PAPER[3]])
# True φ of the URDF (tests/model/test_phantom_model.py derives it from the body values).
PHI_TRUE = np.array([2.58792390625e-3, 2.7190692125e-3, 1.27822960625e-3, -1.381755177e-2])


def run(overrides: dict | None = None):
    sim = Simulation(LESSON, overrides or {})
    trace = sim.run()
    return sim, trace, summarize(sim, trace)


def failed_checks(summary: dict) -> set[str]:
    return {c["name"] for c in summary["checks"] if not c["passed"]}


@pytest.fixture(scope="module")
def nominal():
    return run()


# ------------------------------------------------------------------ the scenario
def test_lesson_is_listed_with_text():
    lessons = {les["name"]: les for les in list_lessons()}
    assert lessons[LESSON]["robot"] == "phantom"
    text = (Path(lessons[LESSON]["path"]).parent / "lesson.md").read_text(encoding="utf-8")
    for word in ("gravity", "spring", "(34)", "φ(0)", "Γ_Ξ"):
        assert word in text


def test_scenario_is_the_papers_experiment():
    s = load_scenario(LESSON)
    assert s.get("robot") == "phantom"
    g = s.get("gains")
    assert (g["Lambda"], g["K_V"], g["K_p"], g["Gamma_F"], g["K_F"], g["Gamma_Xi"]) == (
        15.0, 0.3, 0.1, 1e3, 1.0, 0.0)
    # printed diag(1e-3, 1e-3, 1e-2, 1e-2), in φ(0)'s printed order [φ1, φ3, φ2, φ4]
    assert g["Gamma_phi"] == [1e-3, 1e-2, 1e-3, 1e-2]
    phi0 = s.get("initial.phi_hat")
    np.testing.assert_allclose([phi0[k] for k in NAMES], PHI_HAT0, rtol=1e-12)
    env = s.get("environment")
    assert (env["type"], env["axis"], env["stiffness"]) == ("spring", "y", 150.0)
    assert s.get("controller.force_axes") == ["y"]
    assert s.get("controller.force_update") == "derived"
    assert s.get("controller.force_estimate_sign") == 1  # a push: F̂_y ≥ 0
    fd = s.get("signals.force.y")
    assert fd["offset"] + fd["amplitude"] == 2.0


def test_tool_starts_at_rest_at_the_spring_rest_position():
    sim = Simulation(LESSON)
    p0 = sim.nominal_model.tool_position(sim.q0)
    assert p0[1] == pytest.approx(sim.scenario.get("environment.position"), abs=1e-9)
    np.testing.assert_allclose(sim.qd0, 0.0)
    # x_d starts where the tool is, at rest
    xd = sim.scenario.get("signals.position.x")
    assert xd["offset"] + xd["amplitude"] == pytest.approx(p0[0], abs=1e-9)


# ------------------------------------------------------------------ the nominal run
def test_run_passes_its_checks(nominal):
    _, _, summary = nominal
    assert summary["status"] == "completed"
    assert summary["t_end"] == pytest.approx(20.0)
    assert {c["name"] for c in summary["checks"]} >= {
        "force held at 2 N", "force estimate", "x tracked", "M11 identified"}
    assert not failed_checks(summary), summary["checks"]
    m = summary["metrics"]
    assert m["force_max_error"] == pytest.approx(0.011, abs=1e-3)
    assert m["estimate_max_error"] == pytest.approx(0.011, abs=1e-3)
    assert m["position_max_error"] < 1e-4


def test_torques_and_joint_range_within_the_device(nominal):
    sim, trace, summary = nominal
    limits = sim.definition.torque_limits
    for i, limit in enumerate(limits, start=1):
        assert summary["metrics"][f"peak_torque_{i}"] < limit
    d = trace.as_dict()
    assert np.max(np.abs(np.degrees(d["q_1"]))) < 15.0
    theta2 = np.degrees(d["q_2"])
    assert theta2.min() > -55.0 and theta2.max() < 65.0


def test_phi_hat_logged_beside_the_truth(nominal):
    _, trace, _ = nominal
    d = trace.as_dict()
    for k, name in enumerate(NAMES):
        assert d[f"phi_{name}_hat"][0] == pytest.approx(PHI_HAT0[k], rel=1e-12)
        np.testing.assert_allclose(d[f"phi_{name}_true"], PHI_TRUE[k], rtol=1e-9)


def test_phi_hat_adapts_and_identifies_the_turret_inertia(nominal):
    _, trace, _ = nominal
    d = trace.as_dict()
    hat = np.array([d[f"phi_{n}_hat"] for n in NAMES])
    change = np.abs(hat[:, -1] - hat[:, 0]) / np.abs(hat[:, 0])
    assert change.max() > 0.1  # φ̂3 moves by about 14 %
    assert np.all(np.isfinite(hat))

    # M11 = φ1 + φ3 cos 2θ2: the only combination of φ1, φ3 that this motion excites
    # (θ2 is held by the force loop); it converges, while φ1 and φ3 alone do not.
    def m11(phi, theta2):
        return phi[0] + phi[2] * np.cos(2 * theta2)

    t2_0, t2_end = d["q_2"][0], d["q_2"][-1]
    err0 = abs(m11(hat[:, 0], t2_0) / m11(PHI_TRUE, t2_0) - 1)
    err_end = abs(m11(hat[:, -1], t2_end) / m11(PHI_TRUE, t2_end) - 1)
    assert err0 > 0.05
    assert err_end < 0.005


def test_force_estimate_carries_the_gravity_mismatch(nominal):
    # Jᵀ e_y = [0, l1 cos θ2] and φ4's regressor column [0, cos θ2] are parallel, so the
    # AFE cannot tell a force in y from a gravity error: at rest F̂_y − F_y = (φ4 − φ̂4)/l1.
    _, trace, _ = nominal
    d = trace.as_dict()
    expected = (PHI_TRUE[3] - d["phi_phi4_hat"][-1]) / L1
    assert abs(expected) > 5e-3
    assert d["f_y_hat"][-1] - d["f_y"][-1] == pytest.approx(expected, abs=2e-4)
    assert d["f_y_hat"][-1] == pytest.approx(2.0, abs=1e-3)


# ------------------------------------------------------------ the checks can fail
def test_checks_fail_with_the_printed_sign_of_10():
    _, _, summary = run({"controller.force_update": "printed"})
    assert summary["status"] == "diverged"
    assert {"force held at 2 N", "force estimate"} <= failed_checks(summary)


def test_checks_fail_on_a_raw_force_step():
    # ṗ_dy jumps to K_F·2 N = 2 m/s; p̈_d = −K_F Γ_F S_p puts ≈ −19 N·m on joint 2 at t = 0.
    _, _, summary = run({"signals.force.y": {"type": "constant", "value": 2.0}})
    assert summary["status"] == "diverged"
    assert summary["metrics"]["peak_torque_2"] > 1.44
    assert "force held at 2 N" in failed_checks(summary)


def test_tracking_check_fails_with_a_slow_velocity_filter():
    # A 30 rad/s low-pass on q̇ lags the x motion by ≈ 3 mm, and spoils the identification.
    _, _, summary = run({"controller.velocity_filter": 30.0})
    assert summary["status"] == "completed"
    assert failed_checks(summary) == {"x tracked", "M11 identified"}
    assert summary["metrics"]["position_max_error"] > 2e-3


def test_m11_check_needs_eq_9():
    _, _, summary = run({"gains.Gamma_phi": 0.0})
    assert failed_checks(summary) == {"M11 identified"}


# ------------------------------------------------------------------ the tasks
def _tasks():
    return load_scenario(LESSON).get("lesson")["tasks"]


@pytest.mark.parametrize("task", [t for t in _tasks() if "set" in t], ids=lambda t: t["title"])
def test_lesson_task_outcome(task):
    from afe_lab.course.catalog import load_lesson

    les = load_lesson(LESSON, render=False)
    _, _, summary = run(task["set"])
    assert expected_outcome(les.task(task["name"]), summary), (summary["message"],
                                                               summary["checks"])


def test_estimating_fx_stops_the_joint1_adaptation(nominal):
    # With F̂ also in x (free space), F̂_x soaks up joint 1's model error and φ̂1, φ̂3
    # hardly move; the lesson estimates F̂ in y only.
    _, trace_y, _ = nominal
    _, trace_xy, _ = run({"controller.estimate_axes": ["x", "y"]})
    for name in ("phi1", "phi3"):
        h_y, h_xy = trace_y[f"phi_{name}_hat"], trace_xy[f"phi_{name}_hat"]
        assert abs(h_xy[-1] - h_xy[0]) < 0.2 * abs(h_y[-1] - h_y[0])
