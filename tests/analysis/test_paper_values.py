"""The paper beside afe-lab (analysis.paper_values, analysis.paper_runs, report.paper_*):
the table's rows come from the run, docs/paper.md lists every row, Fig. 10a's three steps
under the paper's conditions and the explanation of their difference from the rigid arm,
Fig. 4's PHANToM step, and the report figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from afe_lab.analysis import linear
from afe_lab.analysis.condition import gain_condition
from afe_lab.analysis.paper_runs import fig10_steps, phantom_force_step
from afe_lab.analysis.paper_values import PAPER_VALUES, paper_beside
from afe_lab.report.paper_beside import paper_beside_html
from afe_lab.report.paper_figures import fig10a_figure, speed_tracking_figure
from lesson_runs import PAPER, main_run

DOC = Path(__file__).resolve().parents[2] / "docs" / "paper.md"


def test_every_paper_lesson_has_rows_and_docs_paper_lists_them() -> None:
    assert set(PAPER_VALUES) == set(PAPER) | {"paper-phantom"}
    doc = DOC.read_text(encoding="utf-8")
    for name, rows in PAPER_VALUES.items():
        assert f"`{name}`" in doc, name
        for row in rows:
            assert row.paper in doc, (name, row.paper)
            assert row.quantity in doc, (name, row.quantity)


def test_the_rows_are_the_runs_numbers() -> None:
    sim, _, summary = main_run("paper-sim1")
    rows = {r["quantity"]: r for r in paper_beside("paper-sim1", summary, sim.scenario)}
    checks = {c["name"]: c["value"] for c in summary["checks"]}
    assert rows["force tracking"]["ours"] == checks["force tracking"]
    assert rows["condition (12) on K_p"]["ours"] == gain_condition(sim)[0]["required"]
    assert rows["m̂2 from 0.5 kg"]["ours"] == pytest.approx(0.4976, abs=1e-4)
    html = paper_beside_html("paper-sim1", summary, sim.scenario)
    assert "The paper beside afe-lab" in html and "6.94e5" in html
    assert paper_beside_html("estimators", summary, sim.scenario) == ""


def test_fig10_the_rigid_arm_gives_the_papers_numbers_or_close() -> None:
    afe, soft, stiff = fig10_steps("rigid")
    assert afe.measured_rad_s == pytest.approx(209.0, rel=0.01)
    assert soft.measured_rad_s == pytest.approx(6.32, rel=0.03)
    assert stiff.measured_rad_s == pytest.approx(29.96, rel=0.01)  # the paper: 33.11
    assert all(r.status == "completed" for r in (afe, soft, stiff))


def test_fig10_flexible_joints_in_series_with_the_wall() -> None:
    """The paper's conditions as read for Fig. 9 (K_m = 1e4, encoders on the motors, noise):
    slower loops, predicted by the flexible linearisation and, to first order, by the
    joint springs in series with the wall."""
    afe, soft, stiff = fig10_steps("flexible")
    assert afe.predicted_rad_s == pytest.approx(158.0, abs=0.5)
    assert soft.measured_rad_s == pytest.approx(5.38, abs=0.05)
    assert stiff.measured_rad_s == pytest.approx(18.0, abs=0.3)
    for run in (soft, stiff):
        assert run.measured_rad_s == pytest.approx(run.predicted_rad_s, rel=0.07)
    from afe_lab import Simulation

    sim = Simulation("paper-force-bandwidth", {"sim.duration": 1e-3})
    jac = sim.true_model.jacobian(sim.q0)
    rigid = fig10_steps("rigid")
    for k_e, flex_run, rigid_run in ((1500.0, soft, rigid[1]), (7000.0, stiff, rigid[2])):
        k_eff = linear.series_stiffness(k_e, jac, np.full(2, 1e4), 0)
        # the rigid loop's ratio to K_e K_F, applied to K_eff K_F
        expected = k_eff * 4e-3 * rigid_run.measured_rad_s / (k_e * 4e-3)
        assert flex_run.predicted_rad_s == pytest.approx(expected, rel=0.06)


def test_fig10_stiff_joints_reproduce_the_papers_three_numbers() -> None:
    afe, soft, stiff = fig10_steps("stiff joints")
    assert afe.predicted_rad_s == pytest.approx(209.0, rel=0.03)
    assert soft.predicted_rad_s == pytest.approx(6.32, rel=0.03)
    assert stiff.predicted_rad_s == pytest.approx(33.11, rel=0.05)
    assert stiff.predicted_rad_s > 1.2 * 7000 * 4e-3  # a resonance above K_e K_F


def test_fig4_the_phantom_force_loop() -> None:
    plain, filtered = phantom_force_step(0.0), phantom_force_step(100.0)
    assert plain.status == filtered.status == "completed"
    assert plain.predicted_rad_s == pytest.approx(171.0, abs=2.0)
    assert 180 < plain.measured_rad_s < 220  # φ̂ moves during the step
    assert filtered.measured_rad_s == pytest.approx(filtered.predicted_rad_s, rel=0.01)
    assert filtered.measured_rad_s == pytest.approx(83.0, abs=2.0)
    assert filtered.measured_rad_s > 5 * plain.paper_rad_s  # the paper's device: 11 rad/s
    assert plain.metrics["peak_torque_2"] < 1.44


def test_fig10a_figure_overlays_nine_steps() -> None:
    fig = fig10a_figure()
    assert len(fig.data) == 9
    names = [d.name for d in fig.data]
    assert any("paper 209" in n for n in names) and any("paper 33.11" in n for n in names)
    for d in fig.data:  # normalised steps end near 1
        assert abs(float(np.asarray(d.y)[-1]) - 1.0) < 0.3


def test_speed_tracking_figure_is_j_qdot() -> None:
    sim, trace, _ = main_run("paper-phantom")
    fig = speed_tracking_figure(trace, sim.scenario)
    desired, actual = fig.data[0], fig.data[1]
    assert "x" in actual.name
    # ẋ from the model's J q̇ against the finite difference of the logged x
    t = np.asarray(actual.x)
    dx = np.interp(t, trace["t"], np.gradient(trace["x"], trace["t"]))
    inner = (t > 0.1) & (t < t[-1] - 0.1)  # one-sided differences at the ends
    err = np.abs(np.asarray(actual.y) - dx)[inner]
    assert np.max(err) < 2e-3 * np.max(np.abs(dx))
    assert np.max(np.abs(np.asarray(desired.y) - np.asarray(actual.y))) < 5e-3  # m/s
