"""The paper's Simulations 1–3 (Section 5, Figs. 6–8), reproduced to the issue's
tolerances, and the printed sign of eq. (10) shown to diverge."""

from __future__ import annotations

import numpy as np
import pytest

import afe_lab


@pytest.fixture(scope="module")
def sim1():
    return afe_lab.run("paper-sim1")


@pytest.fixture(scope="module")
def sim2():
    return afe_lab.run("paper-sim2-friction")


@pytest.fixture(scope="module")
def sim3():
    return afe_lab.run("paper-sim3-stiff")


def window(trace, t0=15.0, t1=20.0):
    t = trace.t
    return (t >= t0) & (t <= t1)


@pytest.mark.parametrize("name", ["sim1", "sim3"])
def test_force_tracking_and_estimate(name, request):
    trace = request.getfixturevalue(name)
    assert trace.meta["status"] == "completed"
    w = window(trace)
    assert np.max(np.abs(trace["f_x"][w] - trace["f_x_des"][w])) < 0.3
    assert np.max(np.abs(trace["f_x_hat"][w] - trace["f_x"][w])) < 0.3
    assert np.max(np.abs(trace["y"][w] - trace["y_des"][w])) < 2e-3


def test_sim1_compliance_estimate_converges(sim1):
    xi_true = 1.0 / 1500.0
    assert trace_last(sim1, "xi_x_true") == pytest.approx(xi_true)
    assert abs(trace_last(sim1, "xi_x_hat") - xi_true) < 0.05 * xi_true


def test_sim1_stays_in_contact_and_enters_the_wall(sim1):
    w = window(sim1, 2.0, 20.0)
    assert np.all(sim1["contact"][w] == 1.0)
    # F = K_e (x − x_e): the tool sits 10 mm ± 3.3 mm inside the wall
    x = sim1["x"][w]
    assert np.allclose(sim1["f_x"][w], 1500.0 * (x - 0.8))


def test_sim2_friction_tracking_and_estimate(sim2):
    w = window(sim2)
    assert np.max(np.abs(sim2["f_x"][w] - sim2["f_x_des"][w])) < 0.3
    assert np.max(np.abs(sim2["f_x_hat"][w] - sim2["f_x"][w])) < 0.5
    assert np.max(np.abs(sim2["y"][w] - sim2["y_des"][w])) < 2e-3
    # the friction force is really there, and the AFE estimates it in y
    friction = sim2["f_y"][w]
    assert np.max(np.abs(friction)) > 1.0
    rms = np.sqrt(np.mean((sim2["f_y_hat"][w] - friction) ** 2))
    assert rms < 0.4


def test_sim3_tool_barely_enters_the_stiff_wall(sim3, sim1):
    w = window(sim3)
    depth3 = np.max(sim3["x"][w]) - 0.8
    depth1 = np.max(sim1["x"][w]) - 0.8
    assert 0 < depth3 < 0.2 * depth1


def test_printed_sign_of_eq_10_diverges():
    """Erratum: dF̂/dt = −Γ_F S_p as printed makes the estimate run away."""
    sim = afe_lab.Simulation("paper-sim1", {"controller.force_update": "printed",
                                            "sim.duration": 5.0})
    trace = sim.run()
    assert sim.state.status == "diverged", sim.state.message
    assert sim.state.t_diverged is not None and sim.state.t_diverged < 5.0
    assert "diverged at t =" in sim.state.message
    assert np.isfinite(trace.array()).all()  # no NaN row was logged
    # while the derived sign, same settings, completes
    ok = afe_lab.Simulation("paper-sim1", {"sim.duration": 5.0})
    ok.run()
    assert ok.state.status == "completed"


def trace_last(trace, column):
    return float(trace[column][-1])
