"""The persistency-of-excitation condition (6) measured (analysis.excitation): the Gram
matrix of A = [Y, Jᵀ] over a window, against a numpy evaluation; what it says about the
lessons' runs (the PHANToM's φ4 and F_y share a column; three unknowns for two torques
have a null vector at every instant; no motion, no mass); the lab's indicator."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab import Simulation
from afe_lab.analysis.excitation import (
    excitation_along,
    excitation_indicator,
    excitation_over,
)
from afe_lab.config.scenario import load_scenario
from afe_lab.model.robot import RobotModel
from lesson_runs import main_run, preset_run


def _numpy_gram(trace, sim, t_from: float, t_to: float) -> np.ndarray:
    """∫AᵀA dt for the SCARA with m2 and F_x unknown, from the mass matrix alone:
    Y_m2 = ∂(M q̈ + C q̇)/∂m2 by finite differences of two models."""
    d = trace.as_dict()
    k = (d["t"] >= t_from) & (d["t"] <= t_to)
    t = d["t"][k]
    q = np.column_stack([d["q_1"], d["q_2"]])
    qd = np.column_stack([d["qd_1"], d["qd_2"]])
    qdd = np.gradient(qd, d["t"], axis=0)
    lo = RobotModel(sim.definition, phi={"m2": 1.0})
    hi = RobotModel(sim.definition, phi={"m2": 2.0})
    ata = []
    for i in np.nonzero(k)[0]:
        y = (hi.mass_matrix(q[i]) - lo.mass_matrix(q[i])) @ qdd[i] + (
            hi.coriolis_matrix(q[i], qd[i]) - lo.coriolis_matrix(q[i], qd[i])) @ qd[i]
        a = np.column_stack([y, lo.jacobian(q[i])[0]])
        ata.append(a.T @ a)
    ata = np.array(ata)
    return np.tensordot(0.5 * np.diff(t), ata[1:] + ata[:-1], axes=(0, 0))


def test_gram_against_numpy() -> None:
    sim, trace, summary = main_run("excitation")
    gram = _numpy_gram(trace, sim, 15.0, 20.0)
    res = excitation_over(trace, sim.scenario, 15.0, 20.0)
    assert res["names"] == ["m2", "F_x"]
    assert res["min_eig"] == pytest.approx(np.linalg.eigvalsh(gram)[0] / 5.0, rel=1e-6)
    d = np.sqrt(np.diag(gram))
    assert res["min_eig_normalized"] == pytest.approx(
        np.linalg.eigvalsh(gram / np.outer(d, d))[0], rel=1e-6)
    # the metric of summary.json is the same window (metrics.window = 5 s)
    assert summary["metrics"]["pe_min_eig"] == pytest.approx(res["min_eig"], rel=1e-9)


def test_a_shared_column_is_found_exactly() -> None:
    """The PHANToM: φ4's regressor column [0, cos θ2] and Jᵀe_y = [0, l1 cos θ2] are
    parallel at every pose — (6) fails for that pair whatever the motion."""
    sim = Simulation("paper-phantom", {"sim.duration": 3.0})
    trace = sim.run()
    res = excitation_over(trace, sim.scenario, 1.0, 3.0)
    assert res["names"] == ["phi1", "phi2", "phi3", "phi4", "F_y"]
    assert res["min_eig_normalized"] < 1e-9
    w = res["weakest"]
    assert abs(w["phi4"]) == pytest.approx(abs(w["F_y"]), rel=1e-6)
    assert abs(w["phi4"]) == pytest.approx(np.sqrt(0.5), rel=1e-6)
    assert max(abs(w[k]) for k in ("phi1", "phi2", "phi3")) < 1e-6


def test_what_the_excitation_lesson_measures() -> None:
    """x only: excited, and square at every instant; x and y: three unknowns for two
    joint torques — a null vector at every instant (the estimator's memory is a few ms);
    no motion: the mass column vanishes."""
    m = main_run("excitation")[2]["metrics"]
    both = preset_run("excitation", "all-directions")["metrics"]
    still = preset_run("excitation", "no-excitation")["metrics"]
    assert m["pe_instant_min_eig_normalized"] > 0.3
    assert both["pe_instant_min_eig_normalized"] < 1e-9
    assert both["pe_min_eig_normalized"] > 0.3  # over 5 s the columns are not parallel
    assert still["pe_min_eig"] < 0.01 * m["pe_min_eig"]


def test_sliding_window_and_the_lab_indicator() -> None:
    sim = Simulation("excitation", {"sim.duration": 3.0})
    trace = sim.run()
    ex = excitation_along(trace, sim.scenario, window_s=1.0, step_s=0.5)
    assert ex.names == ["m2", "F_x"]
    np.testing.assert_allclose(ex.t, [1.0, 1.5, 2.0, 2.5, 3.0], atol=1e-9)
    assert np.all(ex.min_eig > 0) and np.all((ex.min_eig_normalized > 0)
                                             & (ex.min_eig_normalized <= 1))
    last = excitation_over(trace, sim.scenario, 2.0, 3.0)
    assert ex.min_eig[-1] == pytest.approx(last["min_eig"], rel=1e-6)
    # the lab: the newest second of a running simulation, every 5th row
    live = Simulation("excitation", {"sim.duration": 3.0}, ring_capacity=1500)
    live.step(2500)
    ind = excitation_indicator(live, window_s=1.0, stride=5)
    assert ind["t"] == pytest.approx(2.499, abs=1e-6)
    assert ind["names"] == ["m2", "F_x"] and ind["min_eig"] > 0
    full = excitation_over(live.trace.as_dict(), live.scenario, ind["t"] - 1.0, ind["t"])
    assert ind["min_eig"] == pytest.approx(full["min_eig"], rel=0.05)
    assert np.isnan(excitation_indicator(Simulation("excitation"))["min_eig"])


def test_the_excitation_figure() -> None:
    from afe_lab.report.paper_figures import excitation_figure

    sim, trace, _ = main_run("excitation")
    fig = excitation_figure(trace, sim.scenario)
    names = [d.name for d in fig.data]
    assert names == ["normalised λ_min", "m2"]
    lam = np.asarray(fig.data[0].y)
    assert np.all((lam > 0) & (lam <= 1))


def test_the_stacked_normalised_eigenvalues_equal_one_matrix_at_a_time() -> None:
    """The live indicator's instants in one LAPACK pass give the same bits as one call
    per instant, a column that is zero at an instant included (its value is 0)."""
    from afe_lab.analysis.excitation import _normalized_min_eig, _normalized_min_eigs

    rng = np.random.default_rng(7)
    a = rng.standard_normal((40, 6, 4))  # six rows: full rank at every instant
    grams = np.einsum("rni,rnj->rij", a, a)
    grams[3, :, 1] = grams[3, 1, :] = 0.0  # the second unknown not excited then
    got = _normalized_min_eigs(grams)
    want = np.array([_normalized_min_eig(g) for g in grams])
    np.testing.assert_array_equal(got, want)
    assert got[3] == 0.0 and np.all(got[np.arange(40) != 3] > 0.0)
    assert _normalized_min_eigs(np.zeros((0, 3, 3))).shape == (0,)


def test_the_robot_model_is_reused_for_one_scenario_only() -> None:
    """A scenario's robot is loaded once per thread; a changed scenario (a new object,
    as every setting change makes) gets its own, and another thread its own too."""
    import threading

    from afe_lab.analysis.excitation import _robot_of

    sc = load_scenario("paper-sim1")
    model, names = _robot_of(sc)
    assert _robot_of(sc)[0] is model
    changed = sc.with_overrides({"controller.estimate_axes": ["x"]})
    other, other_names = _robot_of(changed)
    assert other is not model
    assert names[2] == ["x", "y"] and other_names[2] == ["x"]
    seen = []
    thread = threading.Thread(target=lambda: seen.append(_robot_of(sc)[0]))
    thread.start()
    thread.join()
    assert seen and seen[0] is not model
