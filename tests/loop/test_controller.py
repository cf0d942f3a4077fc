"""The controller's compiled pieces (loop/controller.py), each against a plain numpy
evaluation of its equation at reproducible random states, with every dynamic quantity
(J, J̇, M, C, g, the Slotine–Li regressor) from pinocchio through RobotModel:

    ṗ_dN = Ξ̂_N Ḟ_dN + K_F e_FN,  e_FN = F_dN − F̂_N                           (8)
    q̇_r = J⁻¹(Λ e_p + ṗ_d),  S = q̇_r − q̇,  S_p = Λ e_p + ė_p = J S
    dF̂/dt = +Γ_F S_p (the sign derived from (16); printed: −), with its projection (10)
    dΞ̂_N/dt = Γ_Ξ e_FN Ḟ_dN,  p̈_dN = dΞ̂ Ḟ_d + Ξ̂ F̈_d + K_F (Ḟ_d − dF̂_N/dt)     (11)
    J q̈_r + J̇ q̇_r = Λ ė_p + p̈_d
    τ = Y_φ φ̂ + τ_known + K_V S + Jᵀ (F̂ + K_p S_p),  dφ̂/dt = Γ_φ Y_φᵀ S    (7), (9)

and control_law_into as a whole against the same equations composed in numpy.
SCARA (robots/scara) and the coupled 2-actuator PHANToM (robots/phantom).
"""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.loop import controller as ctl
from afe_lab.model.kinematics import tool_frames
from kernel_inputs import (
    assert_close,
    assert_differs,
    desired_signal,
    random_controller_input,
    simulation,
)

SEEDS = (1, 2, 3)
TASK_CASES = ("scara", "phantom")
SENTINEL = 7.0  # what an output the function must not touch holds


def scratch() -> np.ndarray:
    return np.empty(4096)


def frames_at(sim, q):
    """The compiled ToolFrames at the actuated q (tests/model compares them with pinocchio)."""
    return tool_frames(sim.rb, sim.rb.coupling @ q)


def z_parts(sim, z):
    lay = sim.layout
    return (z[lay.phi_hat : lay.phi_hat + lay.n_phi], z[lay.f_hat : lay.f_hat + lay.m],
            z[lay.xi_hat : lay.xi_hat + lay.n_force], z[lay.p_dn : lay.p_dn + lay.n_force])


def estimate_mask(sim) -> np.ndarray:
    return np.array([1.0 if a in sim.estimate_axes else 0.0 for a in range(sim.m)])


def afe_rate(sim, s_p, f_hat, update_sign: float) -> np.ndarray:
    """(10) with the sign ``update_sign`` on the estimated axes, then the projection:
    on a force axis, a rate that would push force_sign·F̂ below 0 from F̂ on or past 0
    is 0."""
    c = sim.scenario.get("controller")
    rate = update_sign * sim.gains["Gamma_F"] * s_p * estimate_mask(sim)
    sign = int(c["force_estimate_sign"])
    for a in sim.force_axes:
        if sign and sign * f_hat[a] <= 0.0 and sign * rate[a] < 0.0:
            rate[a] = 0.0
    return rate


def update_sign_of(sim) -> float:
    return 1.0 if sim.scenario.get("controller")["force_update"] == "derived" else -1.0


# ----------------------------------------------------------------- (8) force loop
@pytest.mark.parametrize("case", TASK_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_force_loop_is_eq_8(case, seed):
    sim = simulation(case)
    lay, ct = sim.layout, sim.ct
    inp = random_controller_input(sim, seed)
    _, f_hat, xi_hat, p_dn = z_parts(sim, inp.z)
    n_n, m = lay.n_force, lay.m
    fd, dfd, ddfd, e_f = (np.full(n_n, np.nan) for _ in range(4))
    p_des, pd_des, dz = np.full(m, SENTINEL), np.full(m, SENTINEL), np.full(lay.n_ctrl, SENTINEL)
    ctl.force_loop_into(inp.t, inp.z, lay, ct, f_hat, xi_hat, fd, dfd, ddfd, e_f, p_des,
                        pd_des, dz)
    specs = sim.scenario.get("signals.force")
    for k, a in enumerate(sim.force_axes):
        force, dforce, ddforce = desired_signal(specs[sim.task_axes[a]], inp.t)
        assert_close([fd[k], dfd[k], ddfd[k]], [force, dforce, ddforce])
        error = force - f_hat[a]
        assert_close(e_f[k], error)
        rate = xi_hat[k] * dforce + sim.gains["K_F"][k] * error  # (8)
        assert_close(pd_des[a], rate)
        assert_close(dz[lay.p_dn + k], rate)
        assert p_des[a] == p_dn[k]  # p_dN is a state
        # e_F = F̂ − F_d (the wrong way round) would give another rate
        assert_differs(rate, xi_hat[k] * dforce - sim.gains["K_F"][k] * error)
    others = [a for a in range(m) if a not in sim.force_axes]
    assert np.all(p_des[others] == SENTINEL) and np.all(pd_des[others] == SENTINEL)
    touched = lay.p_dn + np.arange(n_n)
    assert np.all(np.delete(dz, touched) == SENTINEL)


# --------------------------------------------------------- q̇_r, S, S_p (task space)
@pytest.mark.parametrize("case", TASK_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_task_reference_and_sliding_variables(case, seed):
    sim = simulation(case)
    m, n = sim.m, sim.n
    inp = random_controller_input(sim, seed)
    rng = np.random.default_rng(seed + 100)
    p, jac = sim.nominal_model.kinematics(inp.q)
    p, jac = np.array(p), np.ascontiguousarray(jac)
    p_des = p + rng.uniform(-0.05, 0.05, m)
    pd_des = rng.uniform(-0.3, 0.3, m)
    e_p, ed_p, s_p = np.empty(m), np.empty(m), np.empty(m)
    qd_r, s = np.empty(n), np.empty(n)
    ctl.task_reference_into(sim.rb, jac, p, inp.qd, sim.ct, p_des, pd_des, scratch(), e_p,
                            ed_p, qd_r, s, s_p)
    lam = sim.gains["Lambda"]
    error = p_des - p
    rate_error = pd_des - jac @ inp.qd
    assert_close(e_p, error)
    assert_close(ed_p, rate_error)
    assert_close(qd_r, np.linalg.solve(jac, lam * error + pd_des))  # square, regular J
    assert_close(s, qd_r - inp.qd)
    assert_close(s_p, lam * error + rate_error)
    assert_close(s_p, jac @ s)


# ------------------------------------------------------------------ (10) the AFE
@pytest.mark.parametrize("case", TASK_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_afe_rate_has_the_derived_sign(case, seed):
    sim = simulation(case)
    ct = sim.ct
    rng = np.random.default_rng(seed)
    s_p = rng.normal(0.0, 0.01, sim.m)
    f_hat = rng.uniform(1.0, 10.0, sim.m)  # inside F̂ > 0: no projection
    derived = np.full(sim.m, np.nan)
    ctl.afe_rate_into(ct, s_p, f_hat, derived)
    expected = sim.gains["Gamma_F"] * s_p * estimate_mask(sim)  # dF̂/dt = +Γ_F S_p
    assert_close(derived, expected)
    # the printed sign, update_sign = −1, is the opposite, and a different value
    printed = np.full(sim.m, np.nan)
    ctl.afe_rate_into(ct._replace(update_sign=-1.0), s_p, f_hat, printed)
    assert_close(printed, -expected)
    assert_differs(derived, printed)


def test_force_update_setting_gives_the_update_sign():
    assert simulation("scara").ct.update_sign == 1.0
    assert simulation("scara-printed").ct.update_sign == -1.0


@pytest.mark.parametrize(("case", "mask"), [("scara", [1.0, 1.0]),
                                            ("scara-observers", [1.0, 0.0]),
                                            ("phantom", [0.0, 1.0])])
def test_afe_rate_only_on_the_estimated_axes(case, mask):
    sim = simulation(case)
    assert np.array_equal(sim.ct.estimate_mask, mask)
    s_p = np.array([0.02, -0.03])
    rate = np.full(2, np.nan)
    ctl.afe_rate_into(sim.ct, s_p, np.array([5.0, 5.0]), rate)
    assert_close(rate, sim.gains["Gamma_F"] * s_p * np.array(mask))
    assert np.all(rate[np.array(mask) == 0.0] == 0.0)


@pytest.mark.parametrize(("sign", "f_hat", "s_p", "projected"), [
    (1, 0.0, -1e-3, True),     # at the boundary, pushing across: stopped
    (1, -0.5, -1e-3, True),    # past it (a clamp's leftover), pushing further: stopped
    (1, 0.0, 1e-3, False),     # at the boundary, pushing back in: free
    (1, 2.0, -1e-3, False),    # inside, decreasing: free
    (-1, 0.0, 1e-3, True),     # the mirrored side
    (-1, 0.5, 1e-3, True),
    (-1, -2.0, 1e-3, False),
    (-1, 0.0, -1e-3, False),
    (0, 0.0, -1e-3, False),    # no side kept
    (0, -3.0, -1e-3, False),
])
def test_afe_projection_keeps_the_estimate_on_its_side(sign, f_hat, s_p, projected):
    sim = simulation("scara")  # force axis x (0), y estimated too
    ct = sim.ct._replace(force_sign=sign)
    gamma = sim.gains["Gamma_F"]
    s_p_both = np.array([s_p, s_p])
    rate = np.full(2, np.nan)
    ctl.afe_rate_into(ct, s_p_both, np.array([f_hat, f_hat]), rate)
    assert rate[0] == (0.0 if projected else pytest.approx(gamma[0] * s_p))
    assert rate[1] == pytest.approx(gamma[1] * s_p)  # y is no force axis: never projected


# ------------------------------------------------------ (11) compliance and p̈_dN
@pytest.mark.parametrize("case", TASK_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_compliance_rate_is_eq_11_and_pdd_dn_the_rate_of_eq_8(case, seed):
    sim = simulation(case)
    lay, ct = sim.layout, sim.ct
    rng = np.random.default_rng(seed)
    n_n, m = lay.n_force, lay.m
    xi_hat = rng.uniform(2e-4, 1e-3, n_n)
    e_f, dfd, ddfd = rng.normal(0, 3, n_n), rng.normal(0, 10, n_n), rng.normal(0, 30, n_n)
    df_hat = rng.normal(0.0, 100.0, m)  # distinct per axis: the force axis's is used
    pdd_des, dz = np.full(m, SENTINEL), np.full(lay.n_ctrl, SENTINEL)
    ctl.compliance_rate_into(lay, ct, xi_hat, e_f, dfd, ddfd, df_hat, pdd_des, dz)
    g = sim.gains
    for k, a in enumerate(sim.force_axes):
        dxi = g["Gamma_Xi"][k] * e_f[k] * dfd[k]  # (11)
        assert_close(dz[lay.xi_hat + k], dxi)
        assert_close(pdd_des[a], dxi * dfd[k] + xi_hat[k] * ddfd[k]
                     + g["K_F"][k] * (dfd[k] - df_hat[a]))
    others = [a for a in range(m) if a not in sim.force_axes]
    assert np.all(pdd_des[others] == SENTINEL)
    assert np.all(np.delete(dz, lay.xi_hat + np.arange(n_n)) == SENTINEL)


# ------------------------------------------------------------------------ q̈_r
@pytest.mark.parametrize("case", TASK_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_reference_acceleration_differentiates_the_reference(case, seed):
    sim = simulation(case)
    model, n, m = sim.nominal_model, sim.n, sim.m
    inp = random_controller_input(sim, seed)
    rng = np.random.default_rng(seed + 200)
    ed_p, pdd_des, qd_r = rng.normal(0, 0.2, m), rng.normal(0, 0.5, m), rng.normal(0, 1, n)
    qdd_r = np.full(n, np.nan)
    ctl.reference_acceleration_into(sim.rb, frames_at(sim, inp.q), sim.rb.coupling @ inp.qd,
                                    sim.ct, ed_p, pdd_des, qd_r, scratch(), qdd_r)
    lam = sim.gains["Lambda"]
    jac, jdot = model.jacobian(inp.q), model.jacobian_dot(inp.q, inp.qd)
    assert_close(jac @ qdd_r + jdot @ qd_r, lam * ed_p + pdd_des)
    assert_close(qdd_r, np.linalg.solve(jac, lam * ed_p + pdd_des - jdot @ qd_r))
    # J̇ q̇_r matters at this state: leaving it out gives another q̈_r
    assert_differs(qdd_r, np.linalg.solve(jac, lam * ed_p + pdd_des))


# ------------------------------------------------------ the joint-space reference
@pytest.mark.parametrize("case", ["scara-joint", "phantom-joint"])
@pytest.mark.parametrize("seed", SEEDS)
def test_joint_reference_closed_forms(case, seed):
    sim = simulation(case)
    model, n, m = sim.nominal_model, sim.n, sim.m
    inp = random_controller_input(sim, seed)
    jac = np.ascontiguousarray(model.jacobian(inp.q))
    qd_r, qdd_r, s = np.empty(n), np.empty(n), np.empty(n)
    s_p, p_des = np.empty(m), np.empty(m)
    ctl.joint_reference_into(inp.t, sim.rb, inp.q, inp.qd, jac, sim.ct, scratch(), qd_r,
                             qdd_r, s, s_p, p_des)
    q_d, qd_d, qdd_d = np.array([desired_signal(spec, inp.t)
                                 for spec in sim.scenario.get("signals.joints")]).T
    lam = sim.gains["Lambda"]
    assert lam.shape == (n,)  # one Λ per joint
    assert_close(qd_r, qd_d + lam * (q_d - inp.q))
    assert_close(qdd_r, qdd_d + lam * (qd_d - inp.qd))
    assert_close(s, qd_r - inp.qd)
    assert_close(s_p, jac @ s)
    assert_close(p_des, model.tool_position(q_d))
    assert_differs(p_des, model.tool_position(inp.q))


# ------------------------------------------------------------------ (7) and (9)
@pytest.mark.parametrize("case", TASK_CASES)
@pytest.mark.parametrize("seed", SEEDS)
def test_adaptive_torque_is_eq_7_and_parameter_rate_eq_9(case, seed):
    sim = simulation(case)
    model, lay, n, m = sim.nominal_model, sim.layout, sim.n, sim.m
    inp = random_controller_input(sim, seed)
    rng = np.random.default_rng(seed + 300)
    qd_r, qdd_r, s = rng.normal(0, 1, n), rng.normal(0, 3, n), rng.normal(0, 0.3, n)
    s_p = rng.normal(0, 0.3, m)
    phi_hat, f_hat, _, _ = z_parts(sim, inp.z)
    tau, dz = np.full(n, np.nan), np.full(lay.n_ctrl, SENTINEL)
    ctl.adaptive_torque_into(sim.rb, frames_at(sim, inp.q), sim.rb.coupling @ inp.qd, qd_r,
                             qdd_r, s, s_p, phi_hat, f_hat, lay, sim.ct, scratch(), tau, dz)
    tau_known, y_phi = model.adapted_regressor(inp.q, inp.qd, qd_r, qdd_r)
    jac = model.jacobian(inp.q)
    g = sim.gains
    assert_close(tau, y_phi @ phi_hat + tau_known + g["K_V"] * s
                 + jac.T @ (f_hat + g["K_p"] * s_p))  # (7)
    assert_close(dz[lay.phi_hat : lay.phi_hat + lay.n_phi], g["Gamma_phi"] * (y_phi.T @ s))
    assert np.all(np.delete(dz, lay.phi_hat + np.arange(lay.n_phi)) == SENTINEL)
    # Y(q, q̇, q̇_r, q̈_r) is not Y(q, q̇_r, q̇_r, q̈_r): C(q, q̇) q̇_r, not C(q, q̇_r) q̇_r
    known_r, y_r = model.adapted_regressor(inp.q, qd_r, qd_r, qdd_r)
    assert_differs(tau, y_r @ phi_hat + known_r + g["K_V"] * s
                   + jac.T @ (f_hat + g["K_p"] * s_p))


# ------------------------------------------------------------ the velocity filter
@pytest.mark.parametrize("case", ["scara", "scara-filtered"])
def test_filtered_velocity(case):
    sim = simulation(case)
    lay = sim.layout
    inp = random_controller_input(sim, 4)
    qd, dz = np.full(sim.n, np.nan), np.full(lay.n_ctrl, SENTINEL)
    ctl.filtered_velocity_into(inp.qd, inp.z, lay, sim.ct.filter_cutoff, qd, dz)
    if not lay.filtered:
        assert np.array_equal(qd, inp.qd) and np.all(dz == SENTINEL)
        return
    i = lay.qd_filtered
    cutoff = sim.scenario.get("controller")["velocity_filter"]
    assert np.array_equal(qd, inp.z[i : i + sim.n])
    assert_close(dz[i : i + sim.n], cutoff * (inp.qd - inp.z[i : i + sim.n]))
    assert np.all(dz[:i] == SENTINEL)


# ------------------------------------------------------------- the whole control law
def numpy_control_law(sim, t, q, qd_meas, z, update_sign=None):
    """τ, dz, p_d and F_dN of eqs. (7)–(11), composed in numpy from the scenario's
    settings and gains and pinocchio's J, J̇ and Slotine–Li regressor."""
    model, lay = sim.nominal_model, sim.layout
    n, m = sim.n, sim.m
    c, g = sim.scenario.get("controller"), sim.gains
    sign = update_sign_of(sim) if update_sign is None else update_sign
    phi_hat, f_hat, xi_hat, p_dn = z_parts(sim, z)
    dz = np.zeros(lay.n_ctrl)
    qd = qd_meas
    if lay.filtered:
        i = lay.qd_filtered
        qd = z[i : i + n]
        dz[i : i + n] = c["velocity_filter"] * (qd_meas - qd)
    lam = g["Lambda"]
    p, jac = model.kinematics(q)
    fd = np.zeros(lay.n_force)
    if c["reference"] == "joint":
        q_d, qd_d, qdd_d = np.array([desired_signal(spec, t)
                                     for spec in sim.scenario.get("signals.joints")]).T
        qd_r = qd_d + lam * (q_d - q)
        qdd_r = qdd_d + lam * (qd_d - qd)
        s = qd_r - qd
        s_p = jac @ s
        df_hat = afe_rate(sim, s_p, f_hat, sign)
        p_des = model.tool_position(q_d)
    else:
        p_des, pd_des, pdd_des = np.zeros(m), np.zeros(m), np.zeros(m)
        position_specs = sim.scenario.get("signals.position")
        for a, axis in enumerate(sim.task_axes):
            if axis in position_specs:
                p_des[a], pd_des[a], pdd_des[a] = desired_signal(position_specs[axis], t)
            else:
                p_des[a] = sim.p0[a]  # held
        force_specs = sim.scenario.get("signals.force")
        e_f, dfd, ddfd = np.zeros(lay.n_force), np.zeros(lay.n_force), np.zeros(lay.n_force)
        for k, a in enumerate(sim.force_axes):
            fd[k], dfd[k], ddfd[k] = desired_signal(force_specs[sim.task_axes[a]], t)
            e_f[k] = fd[k] - f_hat[a]
            p_des[a] = p_dn[k]
            pd_des[a] = xi_hat[k] * dfd[k] + g["K_F"][k] * e_f[k]  # (8)
        e_p = p_des - p
        ed_p = pd_des - jac @ qd
        qd_r = np.linalg.solve(jac, lam * e_p + pd_des)
        s = qd_r - qd
        s_p = lam * e_p + ed_p
        df_hat = afe_rate(sim, s_p, f_hat, sign)  # (10)
        for k, a in enumerate(sim.force_axes):
            dxi = g["Gamma_Xi"][k] * e_f[k] * dfd[k]  # (11)
            dz[lay.xi_hat + k] = dxi
            dz[lay.p_dn + k] = pd_des[a]
            pdd_des[a] = dxi * dfd[k] + xi_hat[k] * ddfd[k] + g["K_F"][k] * (dfd[k] - df_hat[a])
        jdot = model.jacobian_dot(q, qd)
        qdd_r = np.linalg.solve(jac, lam * ed_p + pdd_des - jdot @ qd_r)
    tau_known, y_phi = model.adapted_regressor(q, qd, qd_r, qdd_r)
    tau = y_phi @ phi_hat + tau_known + g["K_V"] * s + jac.T @ (f_hat + g["K_p"] * s_p)  # (7)
    dz[lay.phi_hat : lay.phi_hat + lay.n_phi] = g["Gamma_phi"] * (y_phi.T @ s)  # (9)
    dz[lay.f_hat : lay.f_hat + m] = df_hat
    return tau, dz, p_des, fd


def compiled_control_law(sim, t, q, qd_meas, z):
    lay = sim.layout
    tau, dz = np.full(sim.n, np.nan), np.full(lay.n_ctrl, np.nan)
    p_des, fd = np.full(sim.m, np.nan), np.full(lay.n_force, np.nan)
    ctl.control_law_into(t, q, qd_meas, z, sim.rb, lay, sim.ct, frames_at(sim, q), scratch(),
                         tau, dz, p_des, fd)
    return tau, dz, p_des, fd


@pytest.mark.parametrize("case", ["scara", "scara-printed", "scara-filtered", "scara-observers",
                                  "scara-joint", "phantom", "phantom-joint"])
@pytest.mark.parametrize("seed", SEEDS)
def test_control_law_equals_its_numpy_composition(case, seed):
    sim = simulation(case)
    inp = random_controller_input(sim, seed)
    rng = np.random.default_rng(seed + 400)
    qd_meas = inp.qd + rng.normal(0.0, 0.05, sim.n)  # ≠ q̇_f when the filter is on
    z0 = inp.z.copy()
    tau, dz, p_des, fd = compiled_control_law(sim, inp.t, inp.q, qd_meas, inp.z)
    e_tau, e_dz, e_p_des, e_fd = numpy_control_law(sim, inp.t, inp.q, qd_meas, inp.z)
    assert np.array_equal(inp.z, z0)  # the state is read, not written
    assert_close(tau, e_tau, rtol=1e-9)
    assert_close(dz, e_dz, rtol=1e-9)
    assert_close(p_des, e_p_des)
    assert_close(fd, e_fd)
    # the other sign of (10) is a different law at this state
    _, other_dz, _, _ = numpy_control_law(sim, inp.t, inp.q, qd_meas, inp.z,
                                          update_sign=-update_sign_of(sim))
    assert_differs(dz, other_dz)
