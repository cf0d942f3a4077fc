"""Where everything sits (loop/layout.py): the log's column names are the Simulation's
columns and trace.csv's documented header; each LogColumns index points at the column
of its name; the StateLayout offsets are where Simulation puts and reads the state."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.loop.layout import log_columns, state_layout
from afe_lab.outputs import trace_csv_columns
from kernel_inputs import simulation

#: The log of paper-sim1, documented: trace.csv has the task-level columns,
#: joints.csv t and the joint-level ones (tests/test_install.py reads trace.csv's header).
PAPER_SIM1_COLUMNS = ["t", "x", "x_des", "f_x", "f_x_hat", "y", "y_des", "f_y", "f_y_hat",
                      "f_x_des", "xi_x_hat", "xi_x_true", "phi_m2_hat", "phi_m2_true",
                      "contact", "q_1", "qd_1", "tau_1", "q_2", "qd_2", "tau_2"]
TRACE_CSV_HEADER = PAPER_SIM1_COLUMNS[:15]


def columns_of(sim):
    lay = sim.layout
    return log_columns(sim.task_axes, sim.force_axes, sim.adapted_names, sim.n, lay.momentum,
                       lay.disturbance)


def test_paper_sim1_columns_are_the_documented_ones():
    sim = simulation("scara")
    names, cols = columns_of(sim)
    assert names == PAPER_SIM1_COLUMNS
    assert sim.columns == PAPER_SIM1_COLUMNS
    assert trace_csv_columns(sim) == TRACE_CSV_HEADER
    assert cols.width == len(names)


@pytest.mark.parametrize("case", ["scara", "scara-observers", "scara-momentum", "phantom",
                                  "scara-joint", "scara-flexible"])
def test_each_index_points_at_the_column_of_its_name(case):
    sim = simulation(case)
    names, cols = columns_of(sim)
    assert names == sim.columns and len(set(names)) == len(names)
    axes = sim.task_axes
    assert names[cols.t] == "t" and names[cols.contact] == "contact"
    assert [names[i] for i in cols.p] == axes
    assert [names[i] for i in cols.p_des] == [f"{a}_des" for a in axes]
    assert [names[i] for i in cols.force] == [f"f_{a}" for a in axes]
    assert [names[i] for i in cols.f_hat] == [f"f_{a}_hat" for a in axes]
    force_axes = [axes[a] for a in sim.force_axes]
    assert [names[i] for i in cols.f_des] == [f"f_{a}_des" for a in force_axes]
    assert [names[i] for i in cols.xi_hat] == [f"xi_{a}_hat" for a in force_axes]
    assert [names[i] for i in cols.xi_true] == [f"xi_{a}_true" for a in force_axes]
    assert [names[i] for i in cols.phi_hat] == [f"phi_{k}_hat" for k in sim.adapted_names]
    assert [names[i] for i in cols.phi_true] == [f"phi_{k}_true" for k in sim.adapted_names]
    joints = range(1, sim.n + 1)
    assert [names[i] for i in cols.q] == [f"q_{j}" for j in joints]
    assert [names[i] for i in cols.qd] == [f"qd_{j}" for j in joints]
    assert [names[i] for i in cols.tau] == [f"tau_{j}" for j in joints]
    lay = sim.layout
    assert [names[i] for i in cols.f_mob] == ([f"f_{a}_hat_mob" for a in axes]
                                             if lay.momentum else [])
    assert [names[i] for i in cols.f_dob] == ([f"f_{a}_hat_dob" for a in axes]
                                             if lay.disturbance else [])
    every = np.concatenate([[cols.t, cols.contact], *[getattr(cols, f) for f in (
        "p", "p_des", "force", "f_hat", "f_des", "xi_hat", "xi_true", "phi_hat", "phi_true",
        "q", "qd", "tau", "f_mob", "f_dob")]])
    assert sorted(every.tolist()) == list(range(cols.width))  # each column once


@pytest.mark.parametrize("case", ["scara", "scara-observers", "scara-filtered",
                                  "scara-flexible", "scara-joint", "phantom",
                                  "phantom-observers"])
def test_state_layout_offsets_match_the_controller_state(case):
    sim = simulation(case)
    lay = sim.layout
    n, m = sim.n, sim.m
    n_phi, n_n = len(sim.adapted_names), len(sim.force_axes)
    # z = [φ̂ (n_φ), F̂ (m), Ξ̂_N (n_N), p_dN (n_N), q̇_f (n, with the filter)]
    assert (lay.n, lay.m, lay.n_phi, lay.n_force) == (n, m, n_phi, n_n)
    assert (lay.phi_hat, lay.f_hat, lay.xi_hat, lay.p_dn, lay.qd_filtered) == (
        0, n_phi, n_phi + m, n_phi + m + n_n, n_phi + m + 2 * n_n)
    assert lay.n_ctrl == n_phi + m + 2 * n_n + (n if lay.filtered else 0)
    assert lay.n_plant == (4 if lay.flexible else 2) * n
    assert lay.n_obs == n * (int(lay.momentum) + int(lay.disturbance))
    assert lay.size == lay.n_plant + lay.n_ctrl + lay.n_obs == sim.x.shape[0]
    # the state Simulation.reset wrote, read back through the offsets
    z = sim.x[lay.n_plant : lay.n_plant + lay.n_ctrl]
    state = sim.controller_state()
    assert state["phi_hat"] == z[lay.phi_hat : lay.phi_hat + n_phi].tolist()
    assert state["f_hat"] == z[lay.f_hat : lay.f_hat + m].tolist()
    assert state["xi_hat"] == z[lay.xi_hat : lay.xi_hat + n_n].tolist()
    assert state["p_dN"] == z[lay.p_dn : lay.p_dn + n_n].tolist()
    # and what reset put there: φ̂(0), F̂(0) = 0, Ξ̂(0), p_dN(0) = p(q0) on N, q̇_f(0) = q̇0
    initial = sim.scenario.get("initial")
    phi0 = [initial["phi_hat"].get(k, sim.nominal_model.phi_urdf[i])
            for i, k in enumerate(sim.adapted_names)]
    assert state["phi_hat"] == pytest.approx(phi0, rel=1e-12)
    assert state["f_hat"] == [0.0] * m
    assert state["p_dN"] == pytest.approx(sim.p0[sim.force_axes].tolist(), abs=1e-12)
    if lay.filtered:
        assert z[lay.qd_filtered : lay.qd_filtered + n].tolist() == sim.qd0.tolist()
    # the plant's part: q0, q̇0 first
    assert sim.x[:n].tolist() == sim.q0.tolist()
    assert sim.x[n : 2 * n].tolist() == sim.qd0.tolist()


def test_distinct_values_come_back_from_their_offsets():
    """Every controller-state entry distinct: controller_state() returns each one from
    the offset of its name (no overlap, no shift)."""
    sim = simulation("scara-filtered")
    lay = sim.layout
    saved = sim.x.copy()
    try:
        values = 100.0 + np.arange(lay.n_ctrl)
        sim.x[lay.n_plant : lay.n_plant + lay.n_ctrl] = values
        state = sim.controller_state()
        flat = state["phi_hat"] + state["f_hat"] + state["xi_hat"] + state["p_dN"]
        assert flat == values[: lay.qd_filtered].tolist()
    finally:
        sim.x[:] = saved


def test_state_layout_of_every_combination():
    for flexible in (False, True):
        for filtered in (False, True):
            for momentum in (False, True):
                for disturbance in (False, True):
                    lay = state_layout(3, 2, 4, 1, flexible=flexible, filtered=filtered,
                                       momentum=momentum, disturbance=disturbance)
                    assert lay.n_plant == (12 if flexible else 6)
                    assert lay.n_ctrl == 4 + 2 + 2 + (3 if filtered else 0)
                    assert lay.n_obs == 3 * (momentum + disturbance)
                    assert lay.size == lay.n_plant + lay.n_ctrl + lay.n_obs
                    assert (lay.filtered, lay.momentum, lay.disturbance) == (
                        filtered, momentum, disturbance)
