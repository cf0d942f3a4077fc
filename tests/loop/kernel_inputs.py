"""Helpers of the kernel's unit tests (tests/loop): scenarios built into the loop's
arrays, reproducible random states at which each compiled piece is compared with
numpy, numpy forms of the desired signals, the environment and the rigid plant, and
the compiled closed loop's pieces called from Python.

The random states stay near the scenario's initial configuration, where the task
Jacobian of both robots is regular, so that J⁻¹ exists for the numpy side.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from afe_lab import Simulation
from afe_lab.loop.closed_loop import LoopOutputs, closed_loop_rhs_into
from afe_lab.loop.controller import control_law_into
from afe_lab.loop.layout import scratch_size
from afe_lab.loop.observers import observers_rhs_into
from afe_lab.model.kinematics import frames_size, tool_frames
from afe_lab.simulation import inverse_kinematics

#: What an output of closed_loop_rhs_into holds before a call (to see it left alone).
OUTPUT_SENTINEL = 7.0
#: The PHANToM with a joint-space reference (its own joint signals, no force loop).
PHANTOM_JOINT_REFERENCE = {
    "controller.reference": "joint", "controller.force_axes": [],
    "controller.force_estimate_sign": 0,
    "signals.joints": [{"type": "cosine", "offset": -0.2, "amplitude": 0.1, "omega": 2.0},
                       {"type": "sine", "offset": 0.1, "amplitude": 0.2, "omega": 3.0}],
}
BOTH_OBSERVERS = {"observers.momentum.enabled": True, "observers.disturbance.enabled": True}
#: The cases the tests use: case → (scenario, overrides).
SCENARIOS: dict[str, tuple[str, dict[str, Any]]] = {
    "scara": ("paper-sim1", {}),
    "scara-printed": ("paper-sim1", {"controller.force_update": "printed"}),
    "scara-filtered": ("paper-sim1", {"controller.velocity_filter": 40.0}),
    "scara-friction": ("paper-sim2-friction", {}),
    "scara-flexible": ("paper-sim1", {"disturbances.flexibility.enabled": True}),
    "scara-joint": ("paper-singular", {}),
    "scara-observers": ("estimators", {}),
    "scara-momentum": ("estimators", {"observers.disturbance.enabled": False}),
    "scara-disturbance-exact": ("estimators", {"observers.momentum.enabled": False,
                                               "observers.disturbance.model": "exact"}),
    "phantom": ("paper-phantom", {}),
    "phantom-joint": ("paper-phantom", PHANTOM_JOINT_REFERENCE),
    "phantom-observers": ("paper-phantom", BOTH_OBSERVERS),
}


@dataclass(frozen=True)
class ControllerInput:
    """What the control law reads: the time [s], the measured q [rad] and q̇ [rad/s],
    and the controller state z = [φ̂, F̂, Ξ̂_N, p_dN, (q̇_f)]."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    z: np.ndarray


@cache
def simulation(case: str) -> Simulation:
    """The Simulation of SCENARIOS[case], built once per test session (do not step it)."""
    name, overrides = SCENARIOS[case]
    return Simulation(name, overrides)


def random_controller_input(sim: Simulation, seed: int, spread: float = 1.0) -> ControllerInput:
    """A reproducible random (t, q, q̇, z) near the scenario's start; ``spread`` scales
    the departures from it (q − q0, q̇, F̂, p_dN − p0).  F̂ is 0 on the first force axis
    for seeds divisible by 3 (the projection's boundary)."""
    rng = np.random.default_rng(seed)
    lay = sim.layout
    n, m = sim.n, sim.m
    sign = int(sim.scenario.get("controller")["force_estimate_sign"])
    q = sim.q0 + spread * rng.uniform(-0.25, 0.25, n)
    qd = spread * rng.uniform(-1.0, 1.0, n)
    z = np.zeros(lay.n_ctrl)
    z[lay.phi_hat : lay.phi_hat + lay.n_phi] = (sim.nominal_model.phi_urdf
                                                * rng.uniform(0.5, 1.5, lay.n_phi))
    f_hat = np.array([spread * rng.uniform(-5.0, 5.0) if a in sim.estimate_axes else 0.0
                      for a in range(m)])
    for a in sim.force_axes:
        f_hat[a] = spread * (sign * rng.uniform(0.0, 15.0) if sign
                              else rng.uniform(-15.0, 15.0))
    if seed % 3 == 0 and sim.force_axes:
        f_hat[sim.force_axes[0]] = 0.0
    z[lay.f_hat : lay.f_hat + m] = f_hat
    z[lay.xi_hat : lay.xi_hat + lay.n_force] = rng.uniform(2e-4, 1e-3, lay.n_force)
    z[lay.p_dn : lay.p_dn + lay.n_force] = (sim.p0[sim.force_axes]
                                            + spread * rng.uniform(-0.02, 0.02, lay.n_force))
    if lay.filtered:
        z[lay.qd_filtered : lay.qd_filtered + n] = qd + spread * rng.uniform(-0.2, 0.2, n)
    return ControllerInput(float(rng.uniform(0.0, 0.3)), q, qd, z)


def assert_close(actual: Any, expected: Any, rtol: float = 1e-10) -> None:
    """Equal to rtol, relative to the larger of 1 and the expected array's scale."""
    expected = np.asarray(expected, dtype=float)
    scale = max(float(np.max(np.abs(expected))), 1.0) if expected.size else 1.0
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


def assert_differs(actual: Any, other: Any, margin: float = 100.0) -> None:
    """``other`` (a wrong form of the equation) is farther from ``actual`` than the
    tolerance of :func:`assert_close`, by ``margin``: the test tells the two apart."""
    other = np.asarray(other, dtype=float)
    scale = max(float(np.max(np.abs(other))), 1.0) if other.size else 1.0
    gap = float(np.max(np.abs(np.asarray(actual, dtype=float) - other)))
    assert gap > margin * 1e-10 * scale, f"indistinguishable: gap {gap:.3g}, scale {scale:.3g}"


def desired_signal(spec: Mapping[str, Any], t: float) -> tuple[float, float, float]:
    """(value, d/dt, d²/dt²) at t of a scenario's signal spec, written out in numpy
    (the kernel evaluates the same spec through its compiled signal rows)."""
    kind = spec["type"]
    if kind == "constant":
        return float(spec["value"]), 0.0, 0.0
    if kind in ("sine", "cosine"):
        a, w = spec["amplitude"], spec["omega"]
        arg = w * t + spec.get("phase", 0.0)
        if kind == "sine":
            return spec["offset"] + a * np.sin(arg), a * w * np.cos(arg), -a * w * w * np.sin(arg)
        return spec["offset"] + a * np.cos(arg), -a * w * np.sin(arg), -a * w * w * np.cos(arg)
    if kind == "step":  # the quintic smoothstep 10s³ − 15s⁴ + 6s⁵ over the rise time
        off, amp, t0, rise = spec["offset"], spec["amplitude"], spec["t0"], spec["rise_time"]
        if t < t0:
            return off, 0.0, 0.0
        if rise == 0.0 or t >= t0 + rise:
            return off + amp, 0.0, 0.0
        s = (t - t0) / rise
        return (off + amp * (10 * s**3 - 15 * s**4 + 6 * s**5),
                amp * (30 * s**2 - 60 * s**3 + 30 * s**4) / rise,
                amp * (60 * s - 180 * s**2 + 120 * s**3) / rise**2)
    raise ValueError(f"desired_signal: no numpy form of signal type {kind!r}")


# ------------------------------------------------- the closed loop, from Python
def loop_outputs(lay) -> LoopOutputs:
    """Room for closed_loop_rhs_into's outputs: NaN, or OUTPUT_SENTINEL where the held
    (sampled) call must leave them as they are."""
    return LoopOutputs(np.full(lay.size, np.nan), np.full(lay.n, OUTPUT_SENTINEL),
                       np.full(lay.n_ctrl, OUTPUT_SENTINEL), np.full(lay.m, np.nan),
                       np.full(lay.m, OUTPUT_SENTINEL), np.full(lay.m, np.nan),
                       np.full(lay.n_force, OUTPUT_SENTINEL), np.full(lay.m, np.nan),
                       np.full(lay.m, np.nan))


def rhs(sim, t, x, noise=None, held=None):
    """(LoopOutputs, contact) of closed_loop_rhs_into at (t, x), called from Python."""
    lay = sim.layout
    outs = loop_outputs(lay)
    noise = np.zeros(lay.n) if noise is None else noise
    held_tau, held_dz = held if held is not None else (np.zeros(0), np.zeros(0))
    work = np.empty(scratch_size(sim.rb, sim.ct.slotine_li_parameters.shape[0],
                                 frames_size(sim.rb)))
    contact = closed_loop_rhs_into(t, x, noise, sim.rb, sim.pl, sim.env, sim.ct, sim.ob, lay,
                                   held_tau, held_dz, held is not None, work, outs)
    return outs, contact


def loop_state(sim, seed, in_contact=True):
    """A random x = [plant | controller | observers]; on a wall, the tool 1–15 mm in
    (or, not ``in_contact``, 1–15 mm short of it).

    The PHANToM's light links (M ~ 3·10⁻³ kg·m²) under its gains (K_F = 1 m/(N·s),
    Γ_F = 10³) would reach 10⁴ rad/s² in a step from the SCARA's spread of states: a
    tenth of that spread there, and F̂_N within 0.1 N of the final F_d."""
    phantom = sim.definition.name == "phantom"
    inp = random_controller_input(sim, seed, 0.1 if phantom else 1.0)
    rng = np.random.default_rng(seed + 600)
    lay = sim.layout
    q = inp.q
    if phantom:
        specs = sim.scenario.get("signals.force")
        for a in sim.force_axes:
            final = desired_signal(specs[sim.task_axes[a]], sim.duration)[0]
            inp.z[lay.f_hat + a] = final + rng.uniform(-0.1, 0.1)
    env = sim.scenario.get("environment")
    if env["type"] == "wall":
        a = sim.task_axes.index(env["axis"])
        target = sim.p0.copy()
        depth = rng.uniform(1e-3, 15e-3) * (1.0 if in_contact else -1.0)
        target[a] = env["position"] + env["side"] * depth
        target[1 - a] += rng.uniform(-0.05, 0.05)
        q = inverse_kinematics(sim.nominal_model, target, sim.q0)
    plant = [q, inp.qd]
    if lay.flexible:
        plant += [q + rng.uniform(-0.01, 0.01, lay.n), inp.qd + rng.uniform(-0.1, 0.1, lay.n)]
    x = np.concatenate([*plant, inp.z, rng.normal(0.0, 0.5, lay.n_obs)])
    return inp.t, x


def environment_force(sim, t, p, pdot):
    """F of the scenario's environment written out in numpy: the wall of eq. (3) with
    contact friction sgn(ṗ)(c0 + c1|ṗ|) on the other axes, or the attached spring."""
    env = sim.scenario.get("environment")
    force = np.zeros(sim.m)
    a = sim.task_axes.index(env["axis"])
    if env["type"] == "wall":
        depth = env["side"] * (p[a] - env["position"])
        if depth > 0:
            force[a] = env["side"] * env["stiffness"] * depth
            if env["friction"]["enabled"]:
                c0, c1 = env["friction"]["c0"], env["friction"]["c1"]
                for k in range(sim.m):
                    if k != a:
                        force[k] = np.sign(pdot[k]) * (c0 + c1 * abs(pdot[k]))
        return force, depth > 0
    assert env["type"] == "spring"
    force[a] = env["stiffness"] * (p[a] - env["position"])
    return force, True


def rigid_plant_rate(sim, t, q, qd, tau):
    """(q̈ of eq. (1) with the true model, F, contact)."""
    true = sim.true_model
    p, jac = true.kinematics(q)
    force, contact = environment_force(sim, t, np.array(p), jac @ qd)
    rhs_ = tau - true.coriolis_matrix(q, qd) @ qd - true.gravity_torque(q) - jac.T @ force
    return np.linalg.solve(true.mass_matrix(q), rhs_), force, contact


def control_law(sim, t, q, qd_meas, z):
    """(τ, dz, p_d, F_dN) of control_law_into, called from Python."""
    lay = sim.layout
    tau, dz = np.empty(lay.n), np.empty(lay.n_ctrl)
    p_des, fd = np.empty(lay.m), np.empty(lay.n_force)
    frames = tool_frames(sim.rb, sim.rb.coupling @ q)
    control_law_into(t, q, qd_meas, z, sim.rb, lay, sim.ct, frames, np.empty(4096), tau, dz,
                     p_des, fd)
    return tau, dz, p_des, fd


def observers(sim, q, qd_meas, tau, zo):
    """(dz, F̂_momentum, F̂_disturbance) of observers_rhs_into, called from Python."""
    lay = sim.layout
    dz, f_mob, f_dob = np.empty(lay.n_obs), np.empty(lay.m), np.empty(lay.m)
    observers_rhs_into(q, qd_meas, tau, zo, sim.rb, sim.ob, np.empty(4096), dz, f_mob, f_dob)
    return dz, f_mob, f_dob


def parts(sim, x):
    """(plant, controller, observers) parts of a state or its rate."""
    lay = sim.layout
    n_p, n_c = lay.n_plant, lay.n_ctrl
    return x[:n_p], x[n_p : n_p + n_c], x[n_p + n_c :]
