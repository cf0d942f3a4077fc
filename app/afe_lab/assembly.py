"""From a scenario to the compiled loop's named arrays: the robot's, the true plant's,
the environment's, the controller's and the observers'.

Each function reads only what its part is allowed to know.  The controller's arrays
come from the *nominal* model (π_known + D φ̂) and the scenario's gains and desired
signals; the plant's and the environment's from the true model and the configured
world.  :class:`~afe_lab.simulation.Simulation` calls them when it builds, resets and
applies live changes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .config.gains import expand
from .config.scenario import Scenario
from .errors import ConfigError
from .loop.controller import REFERENCE_JOINT, REFERENCE_TASK, ControllerArrays
from .loop.environment import EnvironmentArrays, compliance, environment_arrays
from .loop.friction import FRICTION_KINDS
from .loop.observers import ObserverArrays
from .loop.plant import PlantArrays, plant_arrays
from .loop.signals import ROW_WIDTH, Constant, signal_from_dict
from .model.robot import RobotModel

#: λ of the damped least-squares J† at an exact singularity.
PINV_DAMPING = 1e-6


def axis_index(task_axes: Sequence[str], axis: str, key: str, robot: str) -> int:
    """The index of ``axis`` among the robot's task axes (ConfigError naming ``key``)."""
    if axis not in task_axes:
        raise ConfigError(key, f"axis {axis!r} is not a task axis of robot {robot!r} "
                          f"({list(task_axes)})")
    return list(task_axes).index(axis)


def joint_friction_of(scenario: Scenario, n: int, prefix: str) -> dict[str, np.ndarray]:
    """``{"viscous": (n,), "coulomb": (n,)}``: the joint friction coefficients under
    ``prefix`` (``plant.friction``: the truth; ``controller.friction``: the model's)."""
    return {kind: expand(scenario.get(f"{prefix}.{kind}"), n, f"{prefix}.{kind}")
            for kind in FRICTION_KINDS}


def friction_parameter_names(scenario: Scenario, n: int) -> list[str]:
    """The adapted friction coefficients' names, in their order in φ̂ (after the inertial
    parameters): viscous_1 … viscous_n, coulomb_1 … coulomb_n with
    ``controller.friction.model = "adapted"``; none otherwise."""
    if scenario.get("controller.friction.model") != "adapted":
        return []
    return [f"{kind}_{i}" for kind in FRICTION_KINDS for i in range(1, n + 1)]


def friction_columns(names: Sequence[str]) -> np.ndarray:
    """(n_B, 2) int: [joint index, kind] of each adapted friction coefficient."""
    rows = []
    for name in names:
        kind, joint = name.rsplit("_", 1)
        rows.append((int(joint) - 1, FRICTION_KINDS.index(kind)))
    return np.array(rows, dtype=np.int64).reshape(-1, 2)


def friction_values(scenario: Scenario, names: Sequence[str], n: int,
                    prefix: str) -> np.ndarray:
    """The coefficients ``names`` (:func:`friction_parameter_names`) under ``prefix``:
    ``plant.friction`` the truth (the log's), ``controller.friction`` φ̂(0)."""
    coeffs = joint_friction_of(scenario, n, prefix)
    return np.array([coeffs[FRICTION_KINDS[kind]][joint]
                     for joint, kind in friction_columns(names)], dtype=float)


def plant_arrays_from(scenario: Scenario, true_model: RobotModel) -> PlantArrays:
    """The true plant: its inertial parameters, the joint friction B(q̇) of (1) and the
    joint flexibility (36)."""
    flex = scenario.get("disturbances.flexibility")
    n = true_model.n
    fr = joint_friction_of(scenario, n, "plant.friction")
    if not flex["enabled"]:
        return plant_arrays(true_model.inertial_parameters(), n, B_v=fr["viscous"],
                            B_c=fr["coulomb"])
    return plant_arrays(
        true_model.inertial_parameters(), n, flexible=True,
        motor_side=flex["measured"] == "motor",
        K_m=expand(flex["stiffness"], n, "disturbances.flexibility.stiffness"),
        B_m=expand(flex["damping"], n, "disturbances.flexibility.damping"),
        I_m=expand(flex["motor_inertia"], n, "disturbances.flexibility.motor_inertia"),
        B_v=fr["viscous"], B_c=fr["coulomb"])


def environment_arrays_from(scenario: Scenario, task_axes: Sequence[str],
                            robot: str) -> tuple[EnvironmentArrays, float]:
    """(the environment's arrays, its compliance Ξ = 1/K_e [m/N], 0 without one)."""
    env = scenario.get("environment")
    kind = env["type"]
    m = len(task_axes)
    axis = axis_index(task_axes, env["axis"], "environment.axis", robot) \
        if kind in ("wall", "spring") else 0
    rows = None
    if kind == "force":
        rows = [Constant(0.0).row() for _ in range(m)]
        for ax, spec in scenario.get("signals.applied").items():
            rows[axis_index(task_axes, ax, f"signals.applied.{ax}", robot)] = \
                signal_from_dict(spec).row()
    fr = env["friction"]
    arrays = environment_arrays(kind, axis, env["side"], fr["enabled"], env["position"],
                                env["stiffness"], fr["c0"], fr["c1"], rows, m)
    return arrays, compliance(kind, env["stiffness"])


def controller_gains(scenario: Scenario, n: int, m: int, n_phi: int, n_force: int,
                     joint_reference: bool) -> dict[str, np.ndarray]:
    """The gains of (7)–(11), one entry per axis, joint or parameter: Λ (per task axis,
    per joint with the joint reference), K_V, K_p, Γ_φ, Γ_F, K_F, Γ_Ξ.

    ``n_phi`` counts the adapted inertial parameters; Γ_φ then has one entry more per
    adapted friction coefficient (``gains.Gamma_friction``,
    :func:`friction_parameter_names`)."""
    g = scenario.get("gains")
    n_b = len(friction_parameter_names(scenario, n))
    return {
        "Lambda": expand(g["Lambda"], n if joint_reference else m, "gains.Lambda"),
        "K_V": expand(g["K_V"], n, "gains.K_V"),
        "K_p": expand(g["K_p"], m, "gains.K_p"),
        "Gamma_phi": np.concatenate([expand(g["Gamma_phi"], n_phi, "gains.Gamma_phi"),
                                     expand(g["Gamma_friction"], n_b,
                                            "gains.Gamma_friction")]),
        "Gamma_F": expand(g["Gamma_F"], m, "gains.Gamma_F"),
        "K_F": expand(g["K_F"], n_force, "gains.K_F"),
        "Gamma_Xi": expand(g["Gamma_Xi"], n_force, "gains.Gamma_Xi"),
    }


def controller_arrays_from(scenario: Scenario, model: RobotModel, task_axes: Sequence[str],
                           force_axes: Sequence[int], estimate_axes: Sequence[int],
                           joint_reference: bool, p0: np.ndarray,
                           gains: dict[str, np.ndarray]) -> ControllerArrays:
    """What the controller knows: ``gains`` (:func:`controller_gains`), the desired
    signals (a position axis without one holds p(0) = ``p0``), and the nominal ``model``."""
    n, m = model.n, model.m
    robot = model.definition.name
    force_specs = scenario.get("signals.force")
    for axis in force_specs:  # a desired force on a position axis is not used
        axis_index(task_axes, axis, f"signals.force.{axis}", robot)
    fsig = np.zeros((len(force_axes), ROW_WIDTH))
    for k, a in enumerate(force_axes):
        spec = force_specs.get(task_axes[a])
        fsig[k] = signal_from_dict(spec).row() if spec is not None else Constant(0.0).row()
    psig = []
    for a, axis in enumerate(task_axes):
        spec = scenario.get("signals.position").get(axis)
        if a in force_axes:  # its p_d comes from the force loop (8)
            spec = None
        psig.append(signal_from_dict(spec).row() if spec is not None
                    else Constant(float(p0[a])).row())
    jsig = np.zeros((n, ROW_WIDTH))
    if joint_reference:
        specs = scenario.get("signals.joints")
        if len(specs) != n:
            raise ConfigError("signals.joints", f"needs {n} signals (one per joint), "
                              f"got {len(specs)}")
        jsig = np.array([signal_from_dict(s).row() for s in specs])
    c = scenario.get("controller")
    n_phi = len(model.adapted_names)
    known = joint_friction_of(scenario, n, "controller.friction")
    friction_known = c["friction"]["model"] == "known"
    return ControllerArrays(
        reference=REFERENCE_JOINT if joint_reference else REFERENCE_TASK,
        force_sign=int(c["force_estimate_sign"]),
        update_sign=1.0 if c["force_update"] == "derived" else -1.0,
        force_axes=np.array(force_axes, dtype=np.int64),
        estimate_mask=np.array([1.0 if a in estimate_axes else 0.0 for a in range(m)]),
        Lambda=gains["Lambda"], K_V=gains["K_V"], K_p=gains["K_p"],
        Gamma_phi=gains["Gamma_phi"], Gamma_F=gains["Gamma_F"], K_F=gains["K_F"],
        Gamma_Xi=gains["Gamma_Xi"], filter_cutoff=float(c["velocity_filter"]),
        pinv_damping=PINV_DAMPING, force_signals=fsig, position_signals=np.array(psig),
        joint_signals=jsig,
        slotine_li_parameters=np.vstack([model.pi_known,
                                         model.D.reshape(-1, n_phi).T]).copy(),
        friction_known=friction_known,
        friction_viscous=known["viscous"] if friction_known else np.zeros(n),
        friction_coulomb=known["coulomb"] if friction_known else np.zeros(n),
        friction_columns=friction_columns(friction_parameter_names(scenario, n)),
    )


def initial_phi_hat(scenario: Scenario, model: RobotModel) -> np.ndarray:
    """φ̂(0) of the adapted inertial parameters: the URDF's values, overridden by
    ``initial.phi_hat``."""
    phi0 = model.phi_urdf.copy()
    for name, value in scenario.get("initial.phi_hat").items():
        phi0[model.adapted_names.index(name)] = value
    return phi0


def observer_arrays_from(scenario: Scenario, definition: Any, true_model: RobotModel,
                         nominal_model: RobotModel, q0: np.ndarray) -> ObserverArrays:
    """The comparison observers: with the true parameters (``model = "exact"``) or the
    controller's initial estimate φ̂(0) (``"estimate"``)."""
    obs = scenario.get("observers")
    n = nominal_model.n
    phi0 = initial_phi_hat(scenario, nominal_model)

    def parameters(which: str) -> np.ndarray:
        if obs[which]["model"] == "exact":
            return true_model.inertial_parameters()
        return nominal_model.pi_known + nominal_model.D @ phi0

    momentum, disturbance = bool(obs["momentum"]["enabled"]), bool(obs["disturbance"]["enabled"])
    m_bar = true_model.mass_matrix(q0) if disturbance else np.eye(n)
    if disturbance and obs["disturbance"]["model"] == "estimate":
        probe = RobotModel(definition, phi=dict(zip(nominal_model.adapted_names, phi0,
                                                    strict=True)))
        m_bar = probe.mass_matrix(q0)
    return ObserverArrays(momentum, disturbance, float(obs["momentum"]["gain"]),
                          float(obs["disturbance"]["gain"]), parameters("momentum"),
                          parameters("disturbance"), m_bar)


def initial_joint_state(scenario: Scenario, model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """(q(0), q̇(0)): ``initial.q``, or inverse kinematics of ``initial.tool_position``
    from the robot's home, or the home; q̇(0) = ``initial.qd`` or 0."""
    ini = scenario.get("initial")
    n, m = model.n, model.m
    if ini["q"] is not None:
        q0 = expand(ini["q"], n, "initial.q")
    elif ini["tool_position"] is not None:
        target = expand(ini["tool_position"], m, "initial.tool_position")
        q0 = inverse_kinematics(model, target)
        if q0 is None:
            raise ConfigError("initial.tool_position",
                              f"{target.tolist()} m is not reachable from the robot's home")
    else:
        q0 = model.home.copy()
    qd0 = expand(ini["qd"], n, "initial.qd") if ini["qd"] is not None else np.zeros(n)
    return q0, qd0


def inverse_kinematics(model: RobotModel, target: np.ndarray, q_start: np.ndarray | None = None,
                       iterations: int = 200, tol: float = 1e-10) -> np.ndarray | None:
    """q with p(q) = target by damped Newton from the robot's home (keeps its elbow branch)."""
    q = (model.home if q_start is None else q_start).astype(float).copy()
    for _ in range(iterations):
        p, jac = model.kinematics(q)
        err = target - p
        if float(err @ err) < tol * tol:
            return q
        step = jac.T @ np.linalg.solve(jac @ jac.T + 1e-8 * np.eye(len(err)), err)
        scale = min(1.0, 0.5 / max(float(np.abs(step).max()), 1e-12))
        q = q + scale * step
    return None
