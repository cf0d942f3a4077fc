"""The simulation: a scenario built into plant, controller and observers, stepped
by the compiled RK4 loop of :mod:`afe_lab.closed_loop` (the paper: RK4, 1 ms).

How the controller is sampled (``sim.control``):

* ``continuous`` (default, the paper's simulations): the closed loop is one ODE; the
  controller runs at each of the four RK4 stages on the measurement at that stage, and
  its adaptive states (φ̂, F̂, Ξ̂, p_dN) are integrated by the same RK4 step as the plant.
* ``sampled``: a digital controller at 1/dt Hz: it runs once at the start of each step;
  its torque is held over the step (zero-order hold) while RK4 integrates the plant,
  and its adaptive states advance by dt times their rate at the sample (Euler).

A row is logged every ``sim.log_every`` steps at the start of the step, and one last
row at the end time.  A step whose result is non-finite or runaway is not taken: the
run stops with status "diverged", the time and the cause, and the trace keeps only
good rows (never NaN).

Live changes (:meth:`Simulation.apply`): gains, environment, desired signals, noise,
the end time — applied at once, the state kept; initial conditions — at the next
reset; anything structural (robot, controller structure, flexibility, observers,
step) — rebuilds and resets.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config.gains import expand
from .config.scenario import Scenario, load_scenario, scenario_robot
from .errors import ConfigError
from .loop.closed_loop import DIVERGENCE_CAUSES, advance, advance_scratch_size
from .loop.controller import REFERENCE_JOINT, REFERENCE_TASK
from .loop.environment import compliance, environment_arrays
from .loop.plant import noise_index, noise_samples
from .loop.signals import ROW_WIDTH, Constant, signal_from_dict
from .model.arrays import robot_arrays
from .model.robot import RobotModel
from .trace import Trace

#: Keys whose change takes effect immediately, without losing the state.
LIVE_PREFIXES = ("gains.", "environment.", "signals.force", "signals.position",
                 "signals.applied", "disturbances.noise", "sim.duration", "sim.max_",
                 "metrics.", "checks", "title", "description", "lesson")
#: Keys that apply at the next reset (initial conditions and estimates).
RESET_PREFIXES = ("initial.",)
_CHUNK_ROWS = 2048


#: A divergence this many steps after the start or a live change suggests sim.dt.
_FAST_BLOWUP_STEPS = 50
_FAST_BLOWUP_MIN_DT = 2e-5


@dataclass
class StepStatus:
    status: str = "ready"  # ready | running | completed | diverged
    message: str = ""
    t_diverged: float | None = None
    cause: str = ""


class Simulation:
    """A runnable scenario: ``Simulation("paper-sim1", {"gains.K_F": 0.01}).run()``."""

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
    def _build(self) -> None:
        d = self.scenario.data
        self.definition = scenario_robot(self.scenario)
        self.true_model = RobotModel(self.definition, phi=d["plant"]["phi"] or None)
        self.nominal_model = RobotModel(self.definition)
        model = self.nominal_model
        self.n, self.m = model.n, model.m
        self.task_axes = list(self.definition.task_axes)
        self.adapted_names = list(model.adapted_names)
        for key in ("initial.phi_hat", "plant.phi"):
            for name in self.scenario.get(key):
                if name not in self.adapted_names:
                    raise ConfigError(f"{key}.{name}",
                                      f"unknown parameter; adapted: {self.adapted_names}")
        self.rb = robot_arrays(model)
        self._build_structure()
        self._build_live()
        # the compiled step's temporaries: one array, reused (the step allocates nothing)
        self._scratch = np.empty(advance_scratch_size(
            self.rb, self.sizes, self.n_plant + self.n_ctrl + self.n_obs,
            len(self.force_axes), self.ct[14].shape[0]))
        self._columns = self._column_names()

    def _axis_index(self, axis: str, key: str) -> int:
        if axis not in self.task_axes:
            raise ConfigError(key, f"axis {axis!r} is not a task axis of robot "
                              f"{self.definition.name!r} ({self.task_axes})")
        return self.task_axes.index(axis)

    def _build_structure(self) -> None:
        """What fixes the layout of the state: controller structure, flexibility, observers."""
        d = self.scenario.data
        c = d["controller"]
        self.joint_reference = c["reference"] == "joint"
        axes = list(self.task_axes) if c["force_axes"] == "all" else c["force_axes"]
        self.force_axes = [self._axis_index(a, "controller.force_axes") for a in axes]
        if self.joint_reference and self.force_axes:
            raise ConfigError("controller.force_axes", "must be [] with reference = \"joint\" "
                              "(a joint-space reference has no force loop)")
        est = list(self.task_axes) if c["estimate_axes"] == "all" else c["estimate_axes"]
        self.estimate_axes = [self._axis_index(a, "controller.estimate_axes") for a in est]
        self.n_phi = len(self.adapted_names)
        flex = d["disturbances"]["flexibility"]
        n = self.n
        if flex["enabled"]:
            flex_f = np.concatenate([
                expand(flex["stiffness"], n, "disturbances.flexibility.stiffness"),
                expand(flex["damping"], n, "disturbances.flexibility.damping"),
                expand(flex["motor_inertia"], n, "disturbances.flexibility.motor_inertia"),
            ])
            flex_i = np.array([1, 1 if flex["measured"] == "motor" else 0], dtype=np.int64)
        else:
            flex_f = np.zeros(3 * n)
            flex_i = np.zeros(2, dtype=np.int64)
        self.flex_enabled = bool(flex["enabled"])
        self.pl = (self.true_model.inertial_parameters(), flex_i, flex_f)
        self.filtered = c["velocity_filter"] > 0.0
        self.n_plant = 4 * n if self.flex_enabled else 2 * n
        self.n_ctrl = self.n_phi + self.m + 2 * len(self.force_axes) + (n if self.filtered else 0)
        obs = d["observers"]
        self.momentum_on = bool(obs["momentum"]["enabled"])
        self.disturbance_on = bool(obs["disturbance"]["enabled"])
        self.n_obs = n * (int(self.momentum_on) + int(self.disturbance_on))
        self.sizes = np.array([n, self.n_plant, self.n_ctrl, self.m, self.n_phi], dtype=np.int64)

    def _observer_parameters(self, which: str) -> np.ndarray:
        if self.scenario.get(f"observers.{which}.model") == "exact":
            return self.true_model.inertial_parameters()
        model = self.nominal_model
        return model.pi_known + model.D @ self._phi_hat0()

    def _phi_hat0(self) -> np.ndarray:
        phi0 = self.nominal_model.phi_urdf.copy()
        for name, value in self.scenario.get("initial.phi_hat").items():
            phi0[self.adapted_names.index(name)] = value
        return phi0

    def _build_live(self) -> None:
        """Everything that can change while running: gains, environment, signals, noise."""
        d = self.scenario.data
        env = d["environment"]
        kind = env["type"]
        m = self.m
        axis = self._axis_index(env["axis"], "environment.axis") if kind in ("wall", "spring") \
            else 0
        rows = None
        if kind == "force":
            rows = [Constant(0.0).row() for _ in range(m)]
            for ax, spec in d["signals"]["applied"].items():
                rows[self._axis_index(ax, f"signals.applied.{ax}")] = signal_from_dict(spec).row()
        fr = env["friction"]
        self.env = environment_arrays(kind, axis, env["side"], fr["enabled"], env["position"],
                                      env["stiffness"], fr["c0"], fr["c1"], rows, m)
        self.xi_true = compliance(kind, env["stiffness"])
        self.ct = self._controller_arrays()
        noise = d["disturbances"]["noise"]
        self.noise_on = bool(noise["enabled"] and noise["sigma"] > 0.0)
        self.noise_spec = (noise["sigma"], noise["rate"], noise["seed"])
        self._noise_cache: tuple[int, np.ndarray] | None = None
        # the step's fixed arguments (built here, not per call: a call is ~20 µs of steps)
        sim = d["sim"]
        self._step_arrays = (
            np.array([sim["max_joint_speed"], sim["max_force"]], dtype=float),
            np.array([1 if sim["control"] == "sampled" else 0, sim["log_every"],
                      1 if self.noise_on else 0], dtype=np.int64),
            np.array([self.xi_true] * len(self.force_axes) + self.true_model.phi.tolist(),
                     dtype=float),
        )
        self._no_noise = np.zeros((1, self.n))

    def _controller_arrays(self) -> tuple[Any, ...]:
        d = self.scenario.data
        g = d["gains"]
        c = d["controller"]
        n, m = self.n, self.m
        n_n = len(self.force_axes)
        force_specs = d["signals"]["force"]
        force_names = [self.task_axes[a] for a in self.force_axes]
        for axis in force_specs:  # a desired force on a position axis is not used
            self._axis_index(axis, f"signals.force.{axis}")
        fsig = np.zeros((n_n, ROW_WIDTH))
        for k, a in enumerate(force_names):
            fsig[k] = signal_from_dict(force_specs[a]).row() if a in force_specs \
                else Constant(0.0).row()
        psig_list = []
        for a, axis in enumerate(self.task_axes):
            spec = d["signals"]["position"].get(axis)
            if a in self.force_axes:  # its p_d comes from the force loop (8)
                spec = None
            psig_list.append(signal_from_dict(spec).row() if spec is not None
                             else Constant(float(self._p0[a])).row())
        psig = np.array(psig_list)
        jsig = np.zeros((n, ROW_WIDTH))
        if self.joint_reference:
            specs = d["signals"]["joints"]
            if len(specs) != n:
                raise ConfigError("signals.joints", f"needs {n} signals (one per joint), "
                                  f"got {len(specs)}")
            jsig = np.array([signal_from_dict(s).row() for s in specs])
        n_lam = n if self.joint_reference else m
        ints = np.array([REFERENCE_JOINT if self.joint_reference else REFERENCE_TASK, n_n,
                         c["force_estimate_sign"], 1 if c["force_update"] == "derived" else -1,
                         1 if self.filtered else 0, self.n_phi], dtype=np.int64)
        model = self.nominal_model
        self.gains = {
            "Lambda": expand(g["Lambda"], n_lam, "gains.Lambda"),
            "K_V": expand(g["K_V"], n, "gains.K_V"),
            "K_p": expand(g["K_p"], m, "gains.K_p"),
            "Gamma_phi": expand(g["Gamma_phi"], self.n_phi, "gains.Gamma_phi"),
            "Gamma_F": expand(g["Gamma_F"], m, "gains.Gamma_F"),
            "K_F": expand(g["K_F"], n_n, "gains.K_F"),
            "Gamma_Xi": expand(g["Gamma_Xi"], n_n, "gains.Gamma_Xi"),
        }
        gains = self.gains
        return (
            ints, np.array(self.force_axes, dtype=np.int64),
            np.array([1.0 if a in self.estimate_axes else 0.0 for a in range(m)]),
            gains["Lambda"], gains["K_V"], gains["K_p"], gains["Gamma_phi"], gains["Gamma_F"],
            gains["K_F"], gains["Gamma_Xi"], np.array([c["velocity_filter"], 1e-6]),
            fsig, psig, jsig,
            np.vstack([model.pi_known, model.D.reshape(-1, self.n_phi).T]).copy(),
        )

    def _observer_arrays(self) -> tuple[Any, ...]:
        obs = self.scenario.data["observers"]
        n = self.n
        m_bar = self.true_model.mass_matrix(self.q0) if self.disturbance_on else np.eye(n)
        if self.disturbance_on and obs["disturbance"]["model"] == "estimate":
            probe = RobotModel(self.definition, phi=dict(zip(self.adapted_names,
                                                            self._phi_hat0(), strict=True)))
            m_bar = probe.mass_matrix(self.q0)
        return (
            np.array([int(self.momentum_on), int(self.disturbance_on)], dtype=np.int64),
            np.array([obs["momentum"]["gain"], obs["disturbance"]["gain"]]),
            self._observer_parameters("momentum"), self._observer_parameters("disturbance"),
            m_bar,
        )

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
        if self.momentum_on:
            cols += [f"f_{a}_hat_mob" for a in self.task_axes]
        if self.disturbance_on:
            cols += [f"f_{a}_hat_dob" for a in self.task_axes]
        return cols

    @property
    def columns(self) -> list[str]:
        return list(self._columns)

    # ---------------------------------------------------------------- state
    def _initial_joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        ini = self.scenario.data["initial"]
        model = self.nominal_model
        if ini["q"] is not None:
            q0 = expand(ini["q"], self.n, "initial.q")
        elif ini["tool_position"] is not None:
            target = expand(ini["tool_position"], self.m, "initial.tool_position")
            q0 = inverse_kinematics(model, target)
            if q0 is None:
                raise ConfigError("initial.tool_position",
                                  f"{target.tolist()} m is not reachable from the robot's home")
        else:
            q0 = model.home.copy()
        qd0 = expand(ini["qd"], self.n, "initial.qd") if ini["qd"] is not None \
            else np.zeros(self.n)
        return q0, qd0

    @property
    def _p0(self) -> np.ndarray:
        if not hasattr(self, "_p0_cache"):
            self.q0, self.qd0 = self._initial_joint_state()
            self._p0_cache = self.nominal_model.tool_position(self.q0)
        return self._p0_cache

    def reset(self) -> None:
        """Back to t = 0 with the scenario's initial conditions and estimates."""
        d = self.scenario.data
        if hasattr(self, "_p0_cache"):
            del self._p0_cache
        self.q0, self.qd0 = self._initial_joint_state()
        self.ct = self._controller_arrays()  # the held position p_d(0) may have changed
        self.ob = self._observer_arrays()
        n, m = self.n, self.m
        xp = [*self.q0, *self.qd0]
        if self.flex_enabled:
            # start the joint springs at static equilibrium under gravity and contact
            k_m = self.pl[2][:n]
            jac = self.true_model.jacobian(self.q0)
            f0 = self._initial_contact_force()
            hold = self.true_model.gravity_torque(self.q0) + jac.T @ f0
            xp += [*(self.q0 + hold / k_m), *self.qd0]
        n_n = len(self.force_axes)
        zc = [*self._phi_hat0()]
        f0_hat = expand(d["initial"]["force_hat"], m, "initial.force_hat")
        zc += [f0_hat[a] if a in self.estimate_axes else 0.0 for a in range(m)]
        zc += list(expand(d["initial"]["xi_hat"], n_n, "initial.xi_hat"))
        zc += [float(self._p0[a]) for a in self.force_axes]
        if self.filtered:
            zc += list(self.qd0)
        zo: list[float] = []
        if self.momentum_on:
            pi = self.ob[2]
            probe = RobotModel(self.definition)
            probe.set_inertial_parameters(pi)
            zo += list(probe.mass_matrix(self.q0) @ self.qd0)
        if self.disturbance_on:
            zo += list(-self.ob[1][1] * (self.ob[4] @ self.qd0))
        self.x = np.array([*xp, *zc, *zo], dtype=float)
        self.steps = 0
        self._changed_at_step = 0
        self.state = StepStatus("ready")
        if self.ring_capacity:
            self.trace = Trace(self._columns, self.ring_capacity, ring=True)
        else:
            rows = int(self.duration / self.dt / d["sim"]["log_every"]) + 2
            self.trace = Trace(self._columns, rows)
        self.trace.meta.update(robot=self.definition.name, scenario=self.scenario.name)
        self._log = np.zeros((_CHUNK_ROWS, len(self._columns)))
        self.peak_torque = np.zeros(n)
        self._final_logged = False

    def _initial_contact_force(self) -> np.ndarray:
        from .loop.environment import environment_force

        p, jac = self.true_model.kinematics(self.q0)
        force, _ = environment_force(0.0, np.array(p), jac @ self.qd0, self.env)
        return np.asarray(force)

    @property
    def t(self) -> float:
        return self.steps * self.dt

    @property
    def dt(self) -> float:
        return float(self.scenario.data["sim"]["dt"])

    @property
    def duration(self) -> float:
        return float(self.scenario.data["sim"]["duration"])

    @property
    def finished(self) -> bool:
        return self.state.status in ("completed", "diverged")

    # ----------------------------------------------------------------- step
    def _noise_block(self, n_steps: int) -> tuple[np.ndarray, int, float]:
        if not self.noise_on:
            return self._no_noise, 0, 0.0
        sigma, rate, seed = self.noise_spec
        k0 = noise_index(self.t, rate)
        k1 = noise_index(self.t + (n_steps + 1) * self.dt, rate) + 2
        return noise_samples(sigma, seed, k0, k1 - k0, self.n), k0, rate

    def step(self, n_steps: int = 1) -> str:
        """Advance up to ``n_steps`` steps (stopping at the end time or on divergence)."""
        if self.finished:
            return self.state.status
        self.state.status = "running"
        limits, flags, truth = self._step_arrays
        remaining = n_steps
        while remaining > 0:
            chunk = min(remaining, _CHUNK_ROWS * int(flags[1]))
            noise, k0, rate = self._noise_block(chunk)
            status, done, rows, cause = advance(
                self.x, self.steps, chunk, self.dt, self.duration, self.rb, self.pl, self.env,
                self.ct, self.ob, self.sizes, flags, limits, noise, k0, rate, self._log, 0,
                truth, self.peak_torque, self._scratch,
            )
            self.trace.extend(self._log[:rows])
            self.steps += done
            remaining -= done
            if status == 1:
                self._finish()
                break
            if status == 2:
                late = cause >= 10
                self._diverge(DIVERGENCE_CAUSES[cause % 10], self.t + (self.dt if late else 0))
                break
            if status == 0 and self.t >= self.duration - 1e-9 * self.dt:
                self._finish()
                break
        return self.state.status

    def _finish(self) -> None:
        if not self._final_logged:
            # one more evaluation at t_end for the last row (no step is taken)
            saved = self.x.copy()
            limits = np.array([np.inf, np.inf])
            flags = np.array([0, 1, 1 if self.noise_on else 0], dtype=np.int64)
            noise, k0, rate = self._noise_block(1)
            truth = np.array([self.xi_true] * len(self.force_axes)
                             + self.true_model.phi.tolist(), dtype=float)
            _, _, rows, _ = advance(
                saved, self.steps, 1, self.dt, np.inf, self.rb, self.pl, self.env, self.ct,
                self.ob, self.sizes, flags, limits, noise, k0, rate, self._log, 0, truth,
                np.zeros(self.n), self._scratch,
            )
            if rows and np.isfinite(self._log[0]).all():
                self.trace.extend(self._log[:1])
            self._final_logged = True
        self.state = StepStatus("completed", f"completed at t = {self.t:.3f} s")

    def _diverge(self, cause: str, t_bad: float) -> None:
        message = f"diverged at t = {t_bad:.3f} s: {cause}"
        since = self.steps - self._changed_at_step
        if since <= _FAST_BLOWUP_STEPS and self.dt > _FAST_BLOWUP_MIN_DT:
            # A blow-up within a few steps is the signature of a step too coarse for the
            # gains (the discrete loop's eigenvalues leave the unit circle), not of (12).
            what = "the start" if self._changed_at_step == 0 else "the last change"
            message += (f" (within {since + 1} steps of {what}: gains this high may need "
                        f"a smaller step, e.g. sim.dt = {self.dt / 10:g})")
        self.state = StepStatus("diverged", message, t_bad, cause)

    def run(self, progress: Callable[[float], None] | None = None, chunk: int = 1000) -> Trace:
        """Run to the end time (or divergence); returns the trace."""
        while not self.finished:
            self.step(chunk)
            if progress is not None:
                progress(min(self.t / self.duration, 1.0))
        self.trace.meta.update(status=self.state.status, message=self.state.message,
                               t_end=self.t)
        return self.trace

    # ----------------------------------------------------------- live edits
    def apply(self, overrides: Mapping[str, Any]) -> str:
        """Change settings by dotted key.  Returns "live" (applied now, state kept),
        "next-reset" (initial conditions: applied at the next reset) or "reset" (a
        structural change: the simulation was rebuilt and reset)."""
        new = self.scenario.with_overrides(overrides)
        keys = list(overrides)
        old = self.scenario
        self.scenario = new
        try:
            if all(k.startswith(LIVE_PREFIXES) for k in keys):
                self._build_live()
                self._changed_at_step = self.steps
                if self.state.status == "completed" and self.t < self.duration - 1e-9:
                    self.state = StepStatus("running")
                    self._final_logged = False
                return "live"
            if all(k.startswith(LIVE_PREFIXES + RESET_PREFIXES) for k in keys):
                self._build_live()
                return "next-reset"
            self._build()
            self.reset()
            return "reset"
        except ConfigError:
            self.scenario = old
            self._build()
            raise

    # ------------------------------------------------------------- results
    def controller_state(self) -> dict[str, list[float]]:
        z = self.x[self.n_plant : self.n_plant + self.n_ctrl].tolist()
        i_f = self.n_phi
        i_xi = i_f + self.m
        n_n = len(self.force_axes)
        return {"phi_hat": z[:i_f], "f_hat": z[i_f:i_xi], "xi_hat": z[i_xi : i_xi + n_n],
                "p_dN": z[i_xi + n_n : i_xi + 2 * n_n]}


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
    trace.meta["simulation"] = sim
    return trace

