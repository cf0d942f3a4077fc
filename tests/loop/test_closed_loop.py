"""The closed loop (loop/closed_loop.py) at reproducible random states:

* closed_loop_rhs_into: the plant part dx = [q̇, M⁻¹(τ − C q̇ − g − Jᵀ F)] (eq. (1)) with
  pinocchio's M, C, g, J of the *true* model and F from the environment's law in numpy;
  the flexible joints of eq. (36); the controller and the observers run on the
  measurement (q, q̇ + noise, or the motor side), and the held torque of sampled control;
* advance: one step is one classical RK4 step of closed_loop_rhs_into evaluated from
  Python (continuous control), or, sampled, RK4 of the plant with τ held while the
  controller state moves by dt·dz of the first stage; each stage's velocity-noise sample;
* the log row advance writes: each quantity in the column log_columns names;
* the status codes: end time, full log, divergence (non-finite state, joint speed, force
  estimate, contact force; +10 when found in the state after the step).
"""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.loop.closed_loop import (
    DIVERGENCE_CAUSES,
    StepSettings,
    Truth,
    advance,
    advance_scratch_size,
)
from afe_lab.loop.controller import clamp_controller_state
from afe_lab.loop.layout import log_columns
from kernel_inputs import (
    OUTPUT_SENTINEL,
    assert_close,
    assert_differs,
    control_law,
    environment_force,
    loop_state,
    observers,
    parts,
    rhs,
    rigid_plant_rate,
    simulation,
)

SEEDS = (1, 2, 3)
SENTINEL = OUTPUT_SENTINEL


# ------------------------------------------------------- the right-hand side
@pytest.mark.parametrize(("case", "touching"), [("scara", True), ("scara", False),
                                                ("scara-friction", True),
                                                ("scara-friction", False),
                                                ("scara-observers", True), ("phantom", True)])
@pytest.mark.parametrize("seed", SEEDS)
def test_rhs_plant_part_is_eq_1(case, touching, seed):
    sim = simulation(case)
    lay = sim.layout
    n = lay.n
    t, x = loop_state(sim, seed, touching)
    outs, contact = rhs(sim, t, x)
    q, qd = x[:n], x[n : 2 * n]
    qdd, force, in_contact = rigid_plant_rate(sim, t, q, qd, outs.tau)
    assert contact == in_contact == touching
    if sim.scenario.get("environment")["type"] == "wall":
        assert (force[sim.force_axes[0]] > 0.0) == touching
        assert np.any(force != 0.0) == touching  # no friction off the wall
    assert_close(outs.force, force)
    assert_close(outs.p, sim.true_model.tool_position(q))
    assert np.array_equal(outs.dx[:n], qd)
    assert_close(outs.dx[n : 2 * n], qdd)
    # the controller's and the observers' parts are theirs, at the same measurement
    _, z, zo = parts(sim, x)
    tau, dz, p_des, fd = control_law(sim, t, q, qd, z)
    assert_close(outs.tau, tau)
    assert_close(outs.dz, dz)
    assert_close(outs.p_des, p_des)
    assert_close(outs.f_des, fd)
    assert_close(parts(sim, outs.dx)[1], dz)
    dzo, f_mob, f_dob = observers(sim, q, qd, tau, zo)
    assert_close(parts(sim, outs.dx)[2], dzo)
    assert_close(outs.f_mob, f_mob)
    assert_close(outs.f_dob, f_dob)


def test_friction_case_slides_along_the_wall():
    sim = simulation("scara-friction")
    _, x = loop_state(sim, 1)
    outs, _ = rhs(sim, 0.1, x)
    assert abs(outs.force[1]) >= sim.scenario.get("environment")["friction"]["c0"]


@pytest.mark.parametrize("seed", SEEDS)
def test_the_controller_and_observers_see_the_noise_the_plant_does_not(seed):
    sim = simulation("scara-observers")
    n = sim.n
    t, x = loop_state(sim, seed)
    noise = np.random.default_rng(seed).normal(0.0, 0.05, n)
    outs, _ = rhs(sim, t, x, noise=noise)
    q, qd = x[:n], x[n : 2 * n]
    _, z, zo = parts(sim, x)
    tau, dz, _, _ = control_law(sim, t, q, qd + noise, z)
    assert_close(outs.tau, tau)
    assert_close(outs.dz, dz)
    assert not np.allclose(tau, control_law(sim, t, q, qd, z)[0])
    assert np.array_equal(outs.dx[:n], qd)  # the true velocity
    assert_close(outs.dx[n : 2 * n], rigid_plant_rate(sim, t, q, qd, tau)[0])
    assert_close(parts(sim, outs.dx)[2], observers(sim, q, qd + noise, tau, zo)[0])


@pytest.mark.parametrize("seed", SEEDS)
def test_held_torque_and_rates(seed):
    sim = simulation("scara-observers")
    lay = sim.layout
    n = lay.n
    t, x = loop_state(sim, seed)
    rng = np.random.default_rng(seed + 700)
    held_tau, held_dz = rng.normal(0.0, 5.0, n), rng.normal(0.0, 1.0, lay.n_ctrl)
    outs, _ = rhs(sim, t, x, held=(held_tau, held_dz))
    q, qd = x[:n], x[n : 2 * n]
    assert_close(outs.dx[n : 2 * n], rigid_plant_rate(sim, t, q, qd, held_tau)[0])
    assert np.array_equal(parts(sim, outs.dx)[1], held_dz)
    assert_close(parts(sim, outs.dx)[2], observers(sim, q, qd, held_tau, parts(sim, x)[2])[0])
    # the controller did not run: its outputs are as they were
    assert np.all(outs.tau == SENTINEL) and np.all(outs.dz == SENTINEL)
    assert np.all(outs.p_des == SENTINEL) and np.all(outs.f_des == SENTINEL)


@pytest.mark.parametrize("seed", SEEDS)
def test_rhs_flexible_joints_are_eq_36(seed):
    """M q̈ + C q̇ + g + Jᵀ F = K_m (q_m − q) + B_m (q̇_m − q̇),
    I_m q̈_m = τ − K_m (q_m − q) − B_m (q̇_m − q̇); the encoders read the motors."""
    sim = simulation("scara-flexible")
    lay = sim.layout
    n = lay.n
    assert lay.flexible and lay.n_plant == 4 * n
    t, x = loop_state(sim, seed)
    outs, _ = rhs(sim, t, x)
    q, qd, q_m, qd_m = (x[i * n : (i + 1) * n] for i in range(4))
    flex = sim.scenario.get("disturbances.flexibility")
    assert flex["measured"] == "motor"
    k_m, b_m, i_m = (np.broadcast_to(np.asarray(flex[key], float), (n,))
                     for key in ("stiffness", "damping", "motor_inertia"))
    spring = k_m * (q_m - q) + b_m * (qd_m - qd)
    tau, dz, _, _ = control_law(sim, t, q_m, qd_m, parts(sim, x)[1])
    assert_close(outs.tau, tau)  # the controller measures the motor side
    assert_close(outs.dz, dz)
    assert_close(outs.p, sim.true_model.tool_position(q_m))
    true = sim.true_model
    p, jac = true.kinematics(q)  # the contact is at the link side
    force, _ = environment_force(sim, t, np.array(p), jac @ qd)
    assert_close(outs.force, force)
    qdd = np.linalg.solve(true.mass_matrix(q), spring - true.coriolis_matrix(q, qd) @ qd
                          - true.gravity_torque(q) - jac.T @ force)
    assert np.array_equal(outs.dx[:n], qd)
    assert_close(outs.dx[n : 2 * n], qdd)
    assert np.array_equal(outs.dx[2 * n : 3 * n], qd_m)
    assert_close(outs.dx[3 * n : 4 * n], (tau - spring) / i_m)


# --------------------------------------------------------------------- advance
def step_settings(sampled=False, log_every=1, noise=False, max_joint_speed=1e3,
                  max_force=1e6) -> StepSettings:
    return StepSettings(sampled=sampled, log_every=log_every, noise=noise,
                        max_joint_speed=max_joint_speed, max_force=max_force)


def run_advance(sim, x, step0, settings, n_steps=1, t_end=100.0, noise=None, noise_k0=0,
                noise_rate=0.0, log_rows=4):
    """advance() on x (in place) → (status, steps, rows, cause, log, names, peak τ)."""
    lay, ct = sim.layout, sim.ct
    names, cols = log_columns(sim.task_axes, sim.force_axes, sim.adapted_names, sim.n,
                              lay.momentum, lay.disturbance)
    truth = Truth(np.full(lay.n_force, float(sim.xi_true)), np.array(sim.true_model.phi))
    log = np.full((log_rows, len(names)), np.nan)
    peak = np.zeros(sim.n)
    work = np.empty(advance_scratch_size(sim.rb, lay, ct.slotine_li_parameters.shape[0]))
    noise = np.zeros((1, sim.n)) if noise is None else noise
    status, steps, rows, cause = advance(x, step0, n_steps, sim.dt, t_end, sim.rb, sim.pl,
                                         sim.env, ct, sim.ob, lay, settings, noise, noise_k0,
                                         noise_rate, log, 0, cols, truth, peak, work)
    return status, steps, rows, cause, log, names, peak


def clamped(sim, x):
    lay = sim.layout
    x = x.copy()
    clamp_controller_state(x[lay.n_plant : lay.n_plant + lay.n_ctrl], lay, sim.ct)
    return x


@pytest.mark.parametrize("case", ["scara", "scara-observers", "scara-filtered", "phantom"])
@pytest.mark.parametrize("seed", SEEDS)
def test_one_continuous_step_is_one_rk4_step(case, seed):
    sim = simulation(case)
    _, x0 = loop_state(sim, seed)
    k = 1000 + seed
    t, dt = k * sim.dt, sim.dt
    x = x0.copy()
    status, steps, rows, _, _, _, _ = run_advance(sim, x, k, step_settings())
    assert (status, steps, rows) == (0, 1, 1)

    def f(tt, xx):
        return rhs(sim, tt, xx)[0].dx.copy()

    k1 = f(t, x0)
    k2 = f(t + dt / 2, x0 + dt / 2 * k1)
    k3 = f(t + dt / 2, x0 + dt / 2 * k2)
    k4 = f(t + dt, x0 + dt * k3)
    assert_close(x, clamped(sim, x0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)), rtol=1e-12)
    assert_differs(x, clamped(sim, x0 + dt * k1))  # not an Euler step


def test_a_step_clamps_the_force_estimate_to_its_side():
    """F̂_x just below 0 with a rate pushing it further: the projection stops the rate at
    every stage, the clamp puts the state back on 0."""
    sim = simulation("scara")
    lay = sim.layout
    i = lay.n_plant + lay.f_hat + sim.force_axes[0]
    for seed in range(1, 40):
        _, x0 = loop_state(sim, seed)
        x0[i] = 1.0
        if rhs(sim, 0.0, x0)[0].dx[i] < 0.0:  # an unprojected rate pushing F̂_x down
            break
    else:
        pytest.fail("no state with a negative AFE rate")
    x0[i] = -1e-3
    assert rhs(sim, 0.0, x0)[0].dx[i] == 0.0  # projected
    x = x0.copy()
    run_advance(sim, x, 0, step_settings())
    assert x[i] == 0.0


@pytest.mark.parametrize("case", ["scara", "scara-observers", "phantom"])
@pytest.mark.parametrize("seed", SEEDS)
def test_one_sampled_step_holds_torque_and_controller_rates(case, seed):
    sim = simulation(case)
    lay = sim.layout
    n = lay.n
    _, x0 = loop_state(sim, seed)
    k = 500 + seed
    t, dt = k * sim.dt, sim.dt
    x = x0.copy()
    status, steps, _, _, _, _, _ = run_advance(sim, x, k, step_settings(sampled=True))
    assert (status, steps) == (0, 1)
    first, _ = rhs(sim, t, x0)
    tau, dz = first.tau.copy(), first.dz.copy()
    # the controller state: one Euler step of its first-stage rate
    _, z0, zo0 = parts(sim, x0)
    _, z1, zo1 = parts(sim, x)
    euler = np.concatenate([x0[: lay.n_plant], z0 + dt * dz, zo0])
    assert_close(z1, parts(sim, clamped(sim, euler))[1], rtol=1e-12)

    # the plant: RK4 of eq. (1) in numpy with τ held
    def plant(tt, y):
        return np.concatenate([y[n:], rigid_plant_rate(sim, tt, y[:n], y[n:], tau)[0]])

    y0 = x0[: 2 * n]
    k1 = plant(t, y0)
    k2 = plant(t + dt / 2, y0 + dt / 2 * k1)
    k3 = plant(t + dt / 2, y0 + dt / 2 * k2)
    k4 = plant(t + dt, y0 + dt * k3)
    assert_close(x[: 2 * n], y0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), rtol=1e-9)
    # the observers: RK4 with τ held as well (the stages held by closed_loop_rhs_into)
    if lay.n_obs:
        def full(tt, xx):
            return rhs(sim, tt, xx, held=(tau, dz))[0].dx.copy()

        s1 = first.dx.copy()
        s2 = full(t + dt / 2, x0 + dt / 2 * s1)
        s3 = full(t + dt / 2, x0 + dt / 2 * s2)
        s4 = full(t + dt, x0 + dt * s3)
        assert_close(zo1, parts(sim, x0 + dt / 6 * (s1 + 2 * s2 + 2 * s3 + s4))[2], rtol=1e-12)
    # a continuous step from the same state differs
    y = x0.copy()
    run_advance(sim, y, k, step_settings())
    assert_differs(y, x)


def test_each_stage_uses_the_noise_sample_in_force_at_its_time():
    """Noise sampled at 2/dt: the step's first stage at t uses sample 2k, the stages at
    t + dt/2 and the left limit at t + dt use sample 2k + 1."""
    sim = simulation("scara")
    n = sim.n
    _, x0 = loop_state(sim, 2)
    k = 40
    t, dt = k * sim.dt, sim.dt
    rate = 2.0 / dt
    k0 = 2 * k - 3
    noise = np.random.default_rng(9).normal(0.0, 0.05, (8, n))
    x = x0.copy()
    run_advance(sim, x, k, step_settings(noise=True), noise=noise, noise_k0=k0,
                noise_rate=rate)
    at_t, later = noise[2 * k - k0], noise[2 * k + 1 - k0]

    def f(tt, xx, nz):
        return rhs(sim, tt, xx, noise=nz)[0].dx.copy()

    k1 = f(t, x0, at_t)
    k2 = f(t + dt / 2, x0 + dt / 2 * k1, later)
    k3 = f(t + dt / 2, x0 + dt / 2 * k2, later)
    k4 = f(t + dt, x0 + dt * k3, later)
    assert_close(x, clamped(sim, x0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)), rtol=1e-12)


# ------------------------------------------------------------------- the log row
@pytest.mark.parametrize(("case", "touching"), [("scara", True), ("scara", False),
                                                ("scara-observers", True), ("phantom", True)])
@pytest.mark.parametrize("seed", SEEDS)
def test_log_row_holds_each_quantity_in_its_named_column(case, touching, seed):
    sim = simulation(case)
    lay = sim.layout
    n, m = lay.n, lay.m
    _, x0 = loop_state(sim, seed, touching)
    k = 200 + seed
    x = x0.copy()
    status, _, rows, _, log, names, peak = run_advance(sim, x, k, step_settings())
    assert status == 0 and rows == 1 and np.all(np.isnan(log[1:]))
    row = dict(zip(names, log[0], strict=True))
    first, contact = rhs(sim, k * sim.dt, x0)
    _, z, _ = parts(sim, x0)
    assert row["t"] == pytest.approx(k * sim.dt, abs=1e-15)
    for a, axis in enumerate(sim.task_axes):
        assert row[axis] == first.p[a]
        assert row[f"{axis}_des"] == first.p_des[a]
        assert row[f"f_{axis}"] == first.force[a]
        assert row[f"f_{axis}_hat"] == z[lay.f_hat + a]
        if lay.momentum:
            assert row[f"f_{axis}_hat_mob"] == first.f_mob[a]
        if lay.disturbance:
            assert row[f"f_{axis}_hat_dob"] == first.f_dob[a]
    for j, a in enumerate(sim.force_axes):
        axis = sim.task_axes[a]
        assert row[f"f_{axis}_des"] == first.f_des[j]
        assert row[f"xi_{axis}_hat"] == z[lay.xi_hat + j]
        assert row[f"xi_{axis}_true"] == sim.xi_true
    for j, name in enumerate(sim.adapted_names):
        assert row[f"phi_{name}_hat"] == z[lay.phi_hat + j]
        assert row[f"phi_{name}_true"] == pytest.approx(sim.true_model.phi[j], rel=1e-15)
    assert row["contact"] == (1.0 if contact else 0.0) == (1.0 if touching else 0.0)
    for i in range(n):
        assert row[f"q_{i + 1}"] == x0[i]
        assert row[f"qd_{i + 1}"] == x0[n + i]
        assert row[f"tau_{i + 1}"] == first.tau[i]
    assert np.array_equal(peak, np.abs(first.tau))
    # and the values are the physical ones: p(q), the wall's force
    q = x0[:n]
    p, jac = sim.true_model.kinematics(q)
    assert_close([row[a] for a in sim.task_axes], p)
    force, _ = environment_force(sim, 0.0, np.array(p), jac @ x0[n : 2 * n])
    assert_close([row[f"f_{a}"] for a in sim.task_axes], force)
    assert len(names) == len(set(names)) and m == len(sim.task_axes)


def test_log_every_logs_only_every_so_many_steps():
    sim = simulation("scara")
    _, x0 = loop_state(sim, 1)
    status, steps, rows, _, log, names, _ = run_advance(sim, x0.copy(), 7,
                                                        step_settings(log_every=5), n_steps=9)
    assert (status, steps, rows) == (0, 9, 2)  # of steps 7…15, 10 and 15
    assert_close(log[:rows, names.index("t")], np.array([10, 15]) * sim.dt)


# --------------------------------------------------------------- status codes
def test_status_at_the_end_time_and_with_a_full_log():
    sim = simulation("scara")
    _, x0 = loop_state(sim, 1)
    x = x0.copy()
    status, steps, rows, _, _, _, _ = run_advance(sim, x, 10, step_settings(), n_steps=5,
                                                  t_end=12 * sim.dt)
    assert (status, steps) == (1, 2)  # steps 10 and 11 taken; t = 12 dt is the end
    x = x0.copy()
    status, steps, rows, _, _, _, _ = run_advance(sim, x, 0, step_settings(), n_steps=5,
                                                  log_rows=0)
    assert (status, steps, rows) == (3, 0, 0)
    assert np.array_equal(x, x0)  # no step taken without its row


@pytest.mark.parametrize("cause", [1, 2, 3, 4])
def test_divergence_before_the_step(cause):
    sim = simulation("scara")
    lay = sim.layout
    _, x0 = loop_state(sim, 2)
    settings = step_settings(max_joint_speed=5.0, max_force=100.0)
    if cause == 1:
        x0[lay.n_plant] = np.nan  # a non-finite controller state
    elif cause == 2:
        x0[lay.n + 1] = -6.0  # |q̇_2| > 5 rad/s
    elif cause == 3:
        x0[lay.n_plant + lay.f_hat + 1] = -150.0  # |F̂_y| > 100 N
    else:
        x0[lay.n_plant + lay.f_hat : lay.n_plant + lay.f_hat + lay.m] = 0.5
        settings = step_settings(max_force=1.0)  # the wall pushes back with more
    x = x0.copy()
    status, steps, rows, found, _, _, _ = run_advance(sim, x, 0, settings, n_steps=3)
    assert (status, steps, rows, found) == (2, 0, 0, cause)
    assert np.array_equal(x, x0, equal_nan=True)  # nothing written
    assert cause in DIVERGENCE_CAUSES


def test_divergence_found_after_the_step_is_not_written():
    sim = simulation("scara")
    lay = sim.layout
    n = lay.n
    _, x0 = loop_state(sim, 1)
    x0[n : 2 * n] = 0.0  # at rest; the controller accelerates it
    probe = x0.copy()
    run_advance(sim, probe, 0, step_settings())
    speed = float(np.max(np.abs(probe[n : 2 * n])))
    assert speed > 0.0
    x = x0.copy()
    status, steps, rows, found, _, _, _ = run_advance(
        sim, x, 0, step_settings(max_joint_speed=speed / 2), n_steps=3)
    assert (status, steps, rows, found) == (2, 0, 1, 12)  # joint speed, in the new state
    assert np.array_equal(x, x0)
