"""The simulation: a scenario built into plant + controller (+ observers), stepped
with a fixed-step classical Runge–Kutta method (the paper: RK4, 1 ms).

How the controller is sampled (``sim.control``):

* ``continuous`` (default, the paper's simulations): the closed loop is one ODE.  The
  controller is evaluated at each of the four RK4 stages from the measured state at
  that stage, and its adaptive states (φ̂, F̂, Ξ̂, p_dN) are integrated by the same
  RK4 step as the plant.  Velocity noise is sampled and held at its own rate.
* ``sampled``: a digital controller at 1/dt Hz.  It runs once at the start of each
  step on the measurement at that instant; the torque is held over the step (zero-
  order hold) while RK4 integrates the plant, and the adaptive states advance by
  dt · (their rate at the sample), i.e. forward Euler.

Each step logs one row (every ``sim.log_every`` steps) from the first-stage evaluation,
i.e. the state, the controller's outputs and the true force at the start of the step;
one final row is logged at the end time.  A step that produces a non-finite or runaway
state (|q̇| > ``sim.max_joint_speed``, |F| or |F̂| > ``sim.max_force``) is undone: the
run stops with status ``diverged``, the time and the cause, and the trace keeps only
the good rows.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .controller import AFEController, ControllerConfig, Gains
from .environment import AppliedForce, AttachedSpring, Environment, FreeSpace, Wall
from .errors import ConfigError
from .observers import build_observers
from .plant import Flexibility, Plant, VelocityNoise
from .robot import RobotModel, load_robot
from .scenario import AXES, Scenario, load_scenario
from .signals import Constant, ScalarSignal, signal_from_dict
from .trace import Trace

#: Keys whose change takes effect immediately, without losing the state.
LIVE_PREFIXES = ("gains.", "environment.", "signals.force.", "signals.position.",
                 "signals.applied.", "disturbances.noise.", "sim.duration", "sim.max_",
                 "metrics.", "checks", "title", "description", "lesson")
#: Keys that apply at the next reset (initial conditions and estimates).
RESET_PREFIXES = ("initial.",)


@dataclass
class StepStatus:
    status: str = "ready"  # ready | running | completed | diverged
    message: str = ""
    t_diverged: float | None = None
    cause: str = ""


def _expand(value: float | list[float], size: int, key: str) -> list[float]:
    if isinstance(value, list):
        if len(value) != size:
            raise ConfigError(key, f"must have {size} entries (or be one number), "
                              f"got {len(value)}")
        return [float(v) for v in value]
    return [float(value)] * size


class Simulation:
    """A runnable scenario.  ``Simulation("paper-sim1", **{"gains.K_F": 0.01})``."""

    def __init__(
        self,
        scenario: Scenario | str | Path,
        overrides: Mapping[str, Any] | None = None,
        ring_capacity: int | None = None,
    ) -> None:
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario, overrides or {})
        elif overrides:
            scenario = scenario.with_overrides(overrides)
        self.scenario = scenario
        self.ring_capacity = ring_capacity
        self._build()
        self.reset()

    # ---------------------------------------------------------------- build
    def _robot_definition(self) -> Any:
        name = self.scenario.get("robot")
        if str(name).endswith(".toml") and self.scenario.source and not Path(name).is_absolute():
            name = Path(self.scenario.source).parent / name
        try:
            return load_robot(name)
        except ConfigError as exc:
            if exc.key == "robot":
                raise ConfigError("robot", exc.problem, self.scenario.source) from None
            raise

    def _build(self) -> None:
        d = self.scenario.data
        self.definition = self._robot_definition()
        self.true_model = RobotModel(self.definition, phi=d["plant"]["phi"] or None)
        self.nominal_model = RobotModel(self.definition)
        model = self.nominal_model
        self.n, self.m = model.n, model.m
        self.task_axes = list(self.definition.task_axes)
        self.adapted_names = list(model.adapted_names)
        for name in d["initial"]["phi_hat"]:
            if name not in self.adapted_names:
                raise ConfigError(f"initial.phi_hat.{name}",
                                  f"unknown parameter; adapted: {self.adapted_names}")
        self._build_environment()
        self._build_controller()
        self._build_plant()
        self.observers = build_observers(self)
        self._columns = self._column_names()

    def _axis_index(self, axis: str, key: str) -> int:
        if axis not in self.task_axes:
            raise ConfigError(key, f"axis {axis!r} is not a task axis of robot "
                              f"{self.definition.name!r} ({self.task_axes})")
        return self.task_axes.index(axis)

    def _build_environment(self) -> None:
        env = self.scenario.data["environment"]
        kind = env["type"]
        m = self.m
        environment: Environment
        if kind == "wall":
            fr = env["friction"]
            environment = Wall(
                axis=self._axis_index(env["axis"], "environment.axis"),
                position=env["position"], stiffness=env["stiffness"], side=env["side"],
                friction=fr["enabled"], c0=fr["c0"], c1=fr["c1"], n_task=m,
            )
        elif kind == "spring":
            environment = AttachedSpring(
                axis=self._axis_index(env["axis"], "environment.axis"),
                position=env["position"], stiffness=env["stiffness"], n_task=m,
            )
        elif kind == "force":
            sigs: list[ScalarSignal | None] = [None] * m
            for axis, spec in self.scenario.data["signals"]["applied"].items():
                sigs[self._axis_index(axis, f"signals.applied.{axis}")] = signal_from_dict(spec)
            environment = AppliedForce(tuple(sigs), n_task=m)
        else:
            environment = FreeSpace(n_task=m)
        self.environment = environment

    def _gains(self) -> Gains:
        g = self.scenario.data["gains"]
        n_lam = self.n if self.scenario.get("controller.reference") == "joint" else self.m
        n_N = len(self.force_axes)
        return Gains(
            Lambda=_expand(g["Lambda"], n_lam, "gains.Lambda"),
            K_V=_expand(g["K_V"], self.n, "gains.K_V"),
            K_p=_expand(g["K_p"], self.m, "gains.K_p"),
            Gamma_phi=_expand(g["Gamma_phi"], len(self.adapted_names), "gains.Gamma_phi"),
            Gamma_F=_expand(g["Gamma_F"], self.m, "gains.Gamma_F"),
            K_F=_expand(g["K_F"], n_N, "gains.K_F") if n_N else [],
            Gamma_Xi=_expand(g["Gamma_Xi"], n_N, "gains.Gamma_Xi") if n_N else [],
        )

    def _signals(self) -> tuple[list[ScalarSignal], list[ScalarSignal | None]]:
        d = self.scenario.data
        force_specs = d["signals"]["force"]
        for axis in force_specs:
            if axis not in [self.task_axes[a] for a in self.force_axes]:
                raise ConfigError(f"signals.force.{axis}", "is not a force-controlled axis "
                                  f"(controller.force_axes = {d['controller']['force_axes']})")
        force = []
        for a in self.force_axes:
            axis = self.task_axes[a]
            spec = force_specs.get(axis)
            force.append(signal_from_dict(spec) if spec else Constant(0.0))
        position: list[ScalarSignal | None] = [None] * self.m
        for axis, spec in d["signals"]["position"].items():
            a = self._axis_index(axis, f"signals.position.{axis}")
            if a in self.force_axes:
                raise ConfigError(f"signals.position.{axis}", "is a force-controlled axis: "
                                  "its p_d comes from the force loop (8)")
            position[a] = signal_from_dict(spec)
        for a in range(self.m):
            if a not in self.force_axes and position[a] is None:
                position[a] = Constant(self._p0[a])  # hold the initial position
        return force, position

    def _build_controller(self) -> None:
        d = self.scenario.data
        c = d["controller"]
        joint_mode = c["reference"] == "joint"
        axes = c["force_axes"]
        if axes == "all":
            axes = list(self.task_axes)
        self.force_axes = [self._axis_index(a, "controller.force_axes") for a in axes]
        if joint_mode and self.force_axes:
            raise ConfigError("controller.force_axes", "must be [] with reference = \"joint\" "
                              "(a joint-space reference has no force loop)")
        est = c["estimate_axes"]
        est = list(self.task_axes) if est == "all" else est
        self.estimate_axes = [self._axis_index(a, "controller.estimate_axes") for a in est]
        self.q0, self.qd0 = self._initial_joint_state()
        self._p0 = self.nominal_model.tool_position(self.q0).tolist()
        force_sigs, pos_sigs = self._signals()
        joint_sigs = None
        if joint_mode:
            specs = d["signals"]["joints"]
            if len(specs) != self.n:
                raise ConfigError("signals.joints", f"needs {self.n} signals (one per joint), "
                                  f"got {len(specs)}")
            joint_sigs = [signal_from_dict(s) for s in specs]
        config = ControllerConfig(
            force_axes=self.force_axes, estimate_axes=self.estimate_axes,
            force_signals=force_sigs, position_signals=pos_sigs, joint_signals=joint_sigs,
            force_estimate_sign=c["force_estimate_sign"], force_update=c["force_update"],
            velocity_filter=c["velocity_filter"],
        )
        self.controller = AFEController(self.nominal_model, config, self._gains())

    def _build_plant(self) -> None:
        d = self.scenario.data["disturbances"]
        flex = None
        if d["flexibility"]["enabled"]:
            f = d["flexibility"]
            flex = Flexibility(
                stiffness=_expand(f["stiffness"], self.n, "disturbances.flexibility.stiffness"),
                damping=_expand(f["damping"], self.n, "disturbances.flexibility.damping"),
                motor_inertia=_expand(f["motor_inertia"], self.n,
                                      "disturbances.flexibility.motor_inertia"),
                measured=f["measured"],
            )
        noise = None
        nz = d["noise"]
        if nz["enabled"] and nz["sigma"] > 0:
            noise = VelocityNoise(nz["sigma"], nz["rate"], nz["seed"], self.n)
        self.plant = Plant(self.true_model, self.environment, flex, noise)

    def _initial_joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        ini = self.scenario.data["initial"]
        model = self.nominal_model
        if ini["q"] is not None:
            q0 = np.array(_expand(ini["q"], self.n, "initial.q"))
        elif ini["tool_position"] is not None:
            target = np.array(_expand(ini["tool_position"], self.m, "initial.tool_position"))
            q0 = inverse_kinematics(model, target)
            if q0 is None:
                raise ConfigError("initial.tool_position",
                                  f"{target.tolist()} m is not reachable from the robot's home")
        else:
            q0 = model.home.copy()
        qd0 = np.array(_expand(ini["qd"], self.n, "initial.qd")) if ini["qd"] is not None \
            else np.zeros(self.n)
        return q0, qd0

    def _column_names(self) -> list[str]:
        cols = ["t"]
        for a in self.task_axes:
            cols += [a, f"{a}_des", f"f_{a}", f"f_{a}_hat"]
        for k in self.force_axes:
            a = self.task_axes[k]
            cols += [f"f_{a}_des", f"xi_{a}_hat", f"xi_{a}_true"]
        for name in self.adapted_names:
            cols += [f"phi_{name}_hat", f"phi_{name}_true"]
        cols.append("contact")
        for i in range(1, self.n + 1):
            cols += [f"q_{i}", f"qd_{i}", f"tau_{i}"]
        for obs in self.observers:
            cols += obs.columns
        return cols

    @property
    def columns(self) -> list[str]:
        return list(self._columns)

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to t = 0 with the scenario's initial conditions and estimates."""
        d = self.scenario.data
        model = self.nominal_model
        phi0 = model.phi_urdf.copy()
        for name, value in d["initial"]["phi_hat"].items():
            phi0[self.adapted_names.index(name)] = value
        xi0 = _expand(d["initial"]["xi_hat"], len(self.force_axes), "initial.xi_hat") \
            if self.force_axes else []
        f0 = _expand(d["initial"]["force_hat"], self.m, "initial.force_hat")
        self.q0, self.qd0 = self._initial_joint_state()
        xp = self.plant.initial_state(self.q0, self.qd0)
        zc = self.controller.initial_state(self.q0, self.qd0, phi0.tolist(), f0, xi0)
        zo: list[float] = []
        for obs in self.observers:
            zo += obs.initial_state(self.q0, self.qd0)
        self.i_ctrl = self.plant.n_state
        self.i_obs = self.i_ctrl + self.controller.n_state
        self.x = np.array([*xp, *zc, *zo], dtype=float)
        self.t = 0.0
        self.steps = 0
        self.state = StepStatus("ready")
        dt = d["sim"]["dt"]
        if self.ring_capacity:
            self.trace = Trace(self._columns, self.ring_capacity, ring=True)
        else:
            rows = int(d["sim"]["duration"] / dt / d["sim"]["log_every"]) + 2
            self.trace = Trace(self._columns, rows)
        self._xi_true = [self.environment.compliance for _ in self.force_axes]
        self._phi_true = self.true_model.phi.tolist()
        self.peak_torque = np.zeros(self.n)
        self._final_logged = False

    @property
    def dt(self) -> float:
        return float(self.scenario.data["sim"]["dt"])

    @property
    def duration(self) -> float:
        return float(self.scenario.data["sim"]["duration"])

    @property
    def finished(self) -> bool:
        return self.state.status in ("completed", "diverged")

    # ---------------------------------------------------------- dynamics
    def _rhs(self, t: float, x: np.ndarray, held: tuple[list[float], list[float]] | None = None,
             log: bool = False) -> tuple[np.ndarray, Any]:
        plant, ctrl = self.plant, self.controller
        q_meas, qd_meas = plant.measure(t, x)
        i_c, i_o = self.i_ctrl, self.i_obs
        if held is None:
            z = x[i_c:i_o].tolist()
            tau, dz, out = ctrl.evaluate(t, q_meas, qd_meas, z, outputs=log)
        else:
            tau, dz = held
            out = None
        dxp, force, contact = plant.derivative(t, x[:i_c], tau)
        deriv = dxp + dz
        obs_out = []
        if self.observers:
            j = i_o
            for obs in self.observers:
                zo = x[j : j + obs.n_state]
                deriv += obs.derivative(t, q_meas, qd_meas, tau, zo)
                if log:
                    obs_out += obs.estimate(t, q_meas, qd_meas, tau, zo)
                j += obs.n_state
        extra = (tau, dz, out, force, contact, obs_out) if log or held is None else None
        return np.array(deriv), extra

    def _log_row(self, t: float, x: np.ndarray, extra: Any) -> None:
        tau, _dz, out, force, contact, obs_out = extra
        row = [t]
        p, p_des, f_hat = out["p"], out["p_des"], out["f_hat"]
        for a in range(self.m):
            row += [p[a], p_des[a], force[a], f_hat[a]]
        for k in range(len(self.force_axes)):
            row += [out["f_des"][k], out["xi_hat"][k], self._xi_true[k]]
        phi_hat = out["phi_hat"]
        for k in range(len(self.adapted_names)):
            row += [phi_hat[k], self._phi_true[k]]
        row.append(1.0 if contact else 0.0)
        n = self.n
        xs = x[: 2 * n].tolist()
        for i in range(n):
            row += [xs[i], xs[n + i], tau[i]]
        row += obs_out
        self.trace.append(row)

    def _divergence(self, x: np.ndarray, extra: Any) -> str:
        xs = x.tolist()
        total = sum(xs)
        if not math.isfinite(total):
            bad = [i for i, v in enumerate(xs) if not math.isfinite(v)]
            return f"non-finite state (entries {bad[:4]})"
        n = self.n
        vmax = self.scenario.data["sim"]["max_joint_speed"]
        for v in xs[n : 2 * n]:
            if abs(v) > vmax:
                return f"joint speed {abs(v):.3g} rad/s exceeds sim.max_joint_speed = {vmax:g}"
        fmax = self.scenario.data["sim"]["max_force"]
        i_f = self.i_ctrl + self.controller.i_F
        for v in xs[i_f : i_f + self.m]:
            if abs(v) > fmax:
                return f"force estimate {abs(v):.3g} N exceeds sim.max_force = {fmax:g}"
        if extra is not None:
            for v in extra[3]:
                if abs(v) > fmax:
                    return f"contact force {abs(v):.3g} N exceeds sim.max_force = {fmax:g}"
        return ""

    def step(self, n_steps: int = 1) -> str:
        """Advance up to ``n_steps`` steps (stops at the end time or on divergence)."""
        if self.finished:
            return self.state.status
        self.state.status = "running"
        h = self.dt
        sampled = self.scenario.data["sim"]["control"] == "sampled"
        log_every = self.scenario.data["sim"]["log_every"]
        t_end = self.duration
        rhs = self._rhs
        for _ in range(n_steps):
            if self.t >= t_end - 1e-9 * h:
                self._finish()
                break
            t, x = self.t, self.x
            log = self.steps % log_every == 0
            k1, extra = rhs(t, x, log=True)
            cause = self._divergence(x, extra)
            if cause:
                self._diverge(cause)
                break
            held = (extra[0], extra[1]) if sampled else None
            k2, _ = rhs(t + 0.5 * h, x + (0.5 * h) * k1, held)
            k3, _ = rhs(t + 0.5 * h, x + (0.5 * h) * k2, held)
            k4, _ = rhs(t + h, x + h * k3, held)
            x_new = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            if sampled:
                i_c, i_o = self.i_ctrl, self.i_obs
                x_new[i_c:i_o] = x[i_c:i_o] + h * k1[i_c:i_o]
            self.controller.clamp_state(x_new[self.i_ctrl : self.i_obs])
            if log:
                self._log_row(t, x, extra)
            tau = extra[0]
            for i in range(self.n):
                if abs(tau[i]) > self.peak_torque[i]:
                    self.peak_torque[i] = abs(tau[i])
            cause = self._divergence(x_new, None)
            if cause:
                self.t = t
                self._diverge(cause, t + h)
                break
            self.x = x_new
            self.steps += 1
            self.t = self.steps * h
        else:
            if self.t >= t_end - 1e-9 * h:
                self._finish()
        return self.state.status

    def _finish(self) -> None:
        if not self._final_logged:
            _, extra = self._rhs(self.t, self.x, log=True)
            if not self._divergence(self.x, extra):
                self._log_row(self.t, self.x, extra)
            self._final_logged = True
        self.state = StepStatus("completed", f"completed at t = {self.t:.3f} s")

    def _diverge(self, cause: str, t_bad: float | None = None) -> None:
        t_bad = self.t if t_bad is None else t_bad
        self.state = StepStatus(
            "diverged", f"diverged at t = {t_bad:.3f} s: {cause}", t_bad, cause
        )

    def run(self, progress: Callable[[float], None] | None = None, chunk: int = 500) -> Trace:
        """Run to the end time (or divergence); returns the trace."""
        while not self.finished:
            self.step(chunk)
            if progress is not None:
                progress(min(self.t / self.duration, 1.0))
        return self.trace

    # ----------------------------------------------------------- live edits
    def apply(self, overrides: Mapping[str, Any]) -> str:
        """Change settings by dotted key.  Returns "live" (applied now, state kept),
        "next-reset" (initial conditions: applied at the next reset) or "reset" (a
        structural change: the simulation was rebuilt and reset)."""
        new = self.scenario.with_overrides(overrides)
        keys = list(overrides)
        self.scenario = new
        if all(k.startswith(LIVE_PREFIXES) for k in keys):
            self._build_environment()
            self.plant.environment = self.environment
            self._build_plant_noise()
            force_sigs, pos_sigs = self._signals()
            self.controller.config.force_signals = force_sigs
            self.controller.config.position_signals = pos_sigs
            self.controller.set_gains(self._gains())
            self._xi_true = [self.environment.compliance for _ in self.force_axes]
            if self.finished and self.state.status == "completed" and self.t < self.duration:
                self.state = StepStatus("running")
                self._final_logged = False
            return "live"
        if all(k.startswith(LIVE_PREFIXES + RESET_PREFIXES) for k in keys):
            return "next-reset"
        self._build()
        self.reset()
        return "reset"

    def _build_plant_noise(self) -> None:
        nz = self.scenario.data["disturbances"]["noise"]
        self.plant.noise = VelocityNoise(nz["sigma"], nz["rate"], nz["seed"], self.n) \
            if nz["enabled"] and nz["sigma"] > 0 else None

    # ------------------------------------------------------------- results
    def controller_state(self) -> dict[str, list[float]]:
        c = self.controller
        z = self.x[self.i_ctrl : self.i_obs].tolist()
        return {
            "phi_hat": z[: c.n_phi], "f_hat": z[c.i_F : c.i_F + c.m],
            "xi_hat": z[c.i_Xi : c.i_Xi + c.n_N], "p_dN": z[c.i_pdN : c.i_pdN + c.n_N],
        }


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


def run(scenario: Scenario | str | Path, **overrides: Any) -> Trace:
    """Run a scenario to the end and return its trace.

    Overrides use the scenario's dotted keys: ``run("paper-sim1", **{"gains.K_F": 0.01})``.
    ``trace.meta`` holds the status, message, end time and the Simulation itself.
    """
    sim = Simulation(scenario, overrides)
    trace = sim.run()
    trace.meta.update(status=sim.state.status, message=sim.state.message,
                      t_end=sim.t, robot=sim.definition.name, scenario=sim.scenario.name)
    trace.meta["simulation"] = sim
    return trace


__all__ = ["AXES", "Simulation", "inverse_kinematics", "run"]
