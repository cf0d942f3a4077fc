"""The simulation: a scenario built into plant, controller and observers, stepped
by the compiled RK4 loop of :mod:`afe_lab.loop.closed_loop` (the paper: RK4, 1 ms).
The scenario becomes the loop's named arrays in :mod:`afe_lab.assembly`.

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

from .assembly import (
    axis_index,
    controller_arrays_from,
    controller_gains,
    environment_arrays_from,
    friction_parameter_names,
    friction_values,
    initial_joint_state,
    initial_phi_hat,
    inverse_kinematics,
    observer_arrays_from,
    plant_arrays_from,
)
from .config.gains import expand
from .config.scenario import Scenario, load_scenario, scenario_robot
from .config.validation import check_trace_size
from .errors import ConfigError
from .loop.closed_loop import (
    DIVERGENCE_CAUSES,
    StepSettings,
    Truth,
    advance,
    advance_scratch_size,
)
from .loop.environment import environment_force
from .loop.layout import StateLayout, log_columns, state_layout
from .loop.plant import noise_index, noise_samples
from .model.arrays import robot_arrays
from .model.jit import compiled_entry
from .model.robot import RobotModel
from .trace import Trace

__all__ = ["Simulation", "StepStatus", "inverse_kinematics", "run"]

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
        self.adapted_names = list(model.adapted_names)  # the inertial ones
        # adapted joint-friction coefficients (controller.friction.model = "adapted")
        self.friction_names = friction_parameter_names(self.scenario, self.n)
        for key in ("initial.phi_hat", "plant.phi"):
            for name in self.scenario.get(key):
                if name not in self.adapted_names:
                    raise ConfigError(f"{key}.{name}",
                                      f"unknown parameter; adapted: {self.adapted_names}")
        self.rb = robot_arrays(model)
        self._build_structure()
        self.q0, self.qd0 = initial_joint_state(self.scenario, model)
        self.p0 = model.tool_position(self.q0)
        self._build_live()
        # the compiled step's temporaries: one array, reused (the step allocates nothing)
        self._scratch = np.empty(advance_scratch_size(
            self.rb, self.layout, self.ct.slotine_li_parameters.shape[0]))

    def _axis_index(self, axis: str, key: str) -> int:
        return axis_index(self.task_axes, axis, key, self.definition.name)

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
        self.n_phi = len(self.adapted_names) + len(self.friction_names)
        self.pl = plant_arrays_from(self.scenario, self.true_model)
        obs = d["observers"]
        self.layout: StateLayout = state_layout(
            self.n, self.m, self.n_phi, len(self.force_axes), flexible=self.pl.flexible,
            filtered=c["velocity_filter"] > 0.0, momentum=bool(obs["momentum"]["enabled"]),
            disturbance=bool(obs["disturbance"]["enabled"]))
        self._columns, self._log_columns = log_columns(
            self.task_axes, self.force_axes, self.adapted_names + self.friction_names, self.n,
            self.layout.momentum, self.layout.disturbance)

    def _build_live(self) -> None:
        """Everything that can change while running: gains, environment, signals, noise."""
        d = self.scenario.data
        self.env, self.xi_true = environment_arrays_from(self.scenario, self.task_axes,
                                                         self.definition.name)
        self._build_controller()
        noise = d["disturbances"]["noise"]
        self.noise_on = bool(noise["enabled"] and noise["sigma"] > 0.0)
        self.noise_spec = (noise["sigma"], noise["rate"], noise["seed"])
        # the step's fixed arguments (built here, not per call: a call is ~20 µs of steps)
        sim = d["sim"]
        self._settings = StepSettings(sampled=sim["control"] == "sampled",
                                      log_every=int(sim["log_every"]), noise=self.noise_on,
                                      max_joint_speed=float(sim["max_joint_speed"]),
                                      max_force=float(sim["max_force"]))
        self._truth = Truth(np.full(len(self.force_axes), float(self.xi_true)),
                            np.concatenate([np.array(self.true_model.phi, dtype=float),
                                            friction_values(self.scenario, self.friction_names,
                                                            self.n, "plant.friction")]))
        self._no_noise = np.zeros((1, self.n))
        self._forget_entry()

    def _build_controller(self) -> None:
        """The controller's arrays: gains, desired signals (p_d(0) = p(q(0)) where held),
        nominal model."""
        self.gains = controller_gains(self.scenario, self.n, self.m, len(self.adapted_names),
                                      len(self.force_axes), self.joint_reference)
        self.ct = controller_arrays_from(self.scenario, self.nominal_model, self.task_axes,
                                         self.force_axes, self.estimate_axes,
                                         self.joint_reference, self.p0, self.gains)

    @property
    def columns(self) -> list[str]:
        return list(self._columns)

    @property
    def n_plant(self) -> int:
        return self.layout.n_plant

    @property
    def n_ctrl(self) -> int:
        return self.layout.n_ctrl

    @property
    def n_obs(self) -> int:
        return self.layout.n_obs

    @property
    def flex_enabled(self) -> bool:
        return self.layout.flexible

    @property
    def filtered(self) -> bool:
        return self.layout.filtered

    @property
    def momentum_on(self) -> bool:
        return self.layout.momentum

    @property
    def disturbance_on(self) -> bool:
        return self.layout.disturbance

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to t = 0 with the scenario's initial conditions and estimates."""
        d = self.scenario.data
        self.q0, self.qd0 = initial_joint_state(self.scenario, self.nominal_model)
        self.p0 = self.nominal_model.tool_position(self.q0)
        self._build_controller()  # the held position p_d(0) may have changed
        self.ob = observer_arrays_from(self.scenario, self.definition, self.true_model,
                                       self.nominal_model, self.q0)
        lay = self.layout
        n, m = self.n, self.m
        xp = [*self.q0, *self.qd0]
        if lay.flexible:
            # start the joint springs at static equilibrium under gravity and contact
            jac = self.true_model.jacobian(self.q0)
            f0 = self._initial_contact_force()
            hold = self.true_model.gravity_torque(self.q0) + jac.T @ f0
            xp += [*(self.q0 + hold / self.pl.K_m), *self.qd0]
        zc = [*initial_phi_hat(self.scenario, self.nominal_model),
              *friction_values(self.scenario, self.friction_names, n, "controller.friction")]
        f0_hat = expand(d["initial"]["force_hat"], m, "initial.force_hat")
        zc += [f0_hat[a] if a in self.estimate_axes else 0.0 for a in range(m)]
        zc += list(expand(d["initial"]["xi_hat"], lay.n_force, "initial.xi_hat"))
        zc += [float(self.p0[a]) for a in self.force_axes]
        if lay.filtered:
            zc += list(self.qd0)
        zo: list[float] = []
        if lay.momentum:
            probe = RobotModel(self.definition)
            probe.set_inertial_parameters(self.ob.pi_momentum)
            zo += list(probe.mass_matrix(self.q0) @ self.qd0)
        if lay.disturbance:
            zo += list(-self.ob.gamma * (self.ob.M_bar @ self.qd0))
        self.x = np.array([*xp, *zc, *zo], dtype=float)
        self.steps = 0
        self._changed_at_step = 0
        self.state = StepStatus("ready")
        if self.ring_capacity:
            self.trace = Trace(self._columns, self.ring_capacity, ring=True)
        else:  # preallocated: refused with its size, not a MemoryError, when too large
            rows = check_trace_size(self.duration, self.dt, d["sim"]["log_every"],
                                    len(self._columns))
            self.trace = Trace(self._columns, rows)
        self.trace.meta.update(robot=self.definition.name, scenario=self.scenario.name)
        self._log = np.zeros((_CHUNK_ROWS, len(self._columns)))
        self.peak_torque = np.zeros(n)
        self._forget_entry()
        self._final_logged = False

    def _initial_contact_force(self) -> np.ndarray:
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

    def _forget_entry(self) -> None:
        """After a build or a reset the step's arguments may have other types: the
        compiled step's entry (:func:`compiled_entry`) is resolved again at its next call."""
        self._step_entry: Callable[..., Any] | None = None

    def _advance(self, x: np.ndarray, n_steps: int, t_end: float, settings: StepSettings,
                 peak: np.ndarray) -> tuple[int, int, int, int]:
        noise, k0, rate = self._noise_block(n_steps)
        args = (x, self.steps, n_steps, self.dt, t_end, self.rb, self.pl, self.env, self.ct,
                self.ob, self.layout, settings, noise, k0, rate, self._log, 0,
                self._log_columns, self._truth, peak, self._scratch)
        entry = self._step_entry  # _finish's arguments have the same types as a step's
        if entry is None:  # the first call since a build or a reset compiles or loads
            entry = self._step_entry = compiled_entry(advance, args) or advance
        return entry(*args)

    def step(self, n_steps: int = 1) -> str:
        """Advance up to ``n_steps`` steps (stopping at the end time or on divergence)."""
        if self.finished:
            return self.state.status
        self.state.status = "running"
        remaining = n_steps
        while remaining > 0:
            chunk = min(remaining, _CHUNK_ROWS * self._settings.log_every)
            status, done, rows, cause = self._advance(self.x, chunk, self.duration,
                                                      self._settings, self.peak_torque)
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
            settings = self._settings._replace(sampled=False, log_every=1,
                                               max_joint_speed=np.inf, max_force=np.inf)
            _, _, rows, _ = self._advance(self.x.copy(), 1, np.inf, settings, np.zeros(self.n))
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
        """The controller's state now: φ̂, F̂, Ξ̂_N and p_dN."""
        lay = self.layout
        z = self.x[lay.n_plant : lay.n_plant + lay.n_ctrl].tolist()
        return {"phi_hat": z[lay.phi_hat : lay.phi_hat + lay.n_phi],
                "f_hat": z[lay.f_hat : lay.f_hat + lay.m],
                "xi_hat": z[lay.xi_hat : lay.xi_hat + lay.n_force],
                "p_dN": z[lay.p_dn : lay.p_dn + lay.n_force]}


def run(scenario: Scenario | str | Path, **overrides: Any) -> Trace:
    """Run a scenario to the end and return its trace.

    Overrides use the scenario's dotted keys: ``run("paper-sim1", **{"gains.K_F": 0.01})``.
    ``trace.meta`` holds the status, message, end time and the Simulation itself.
    """
    sim = Simulation(scenario, overrides)
    trace = sim.run()
    trace.meta["simulation"] = sim
    return trace

