"""Running a student's controller (or observer) on the true plant: :class:`ExternalSimulation`.

It is a :class:`~afe_lab.simulation.Simulation` — the same scenario, plant, environment,
observers, noise, trace columns, divergence checks, live changes — whose controller is
a Python object instead of the compiled law, always in the sampled mode (a digital
controller at 1/dt Hz, zero-order hold).  Per step k, at t_k = k·dt:

1. the controller's reported estimates (F̂, Ξ̂_N, φ̂, p_dN) are read: the state τ_k is
   computed from, logged in the row of t_k;
2. ``tau_k = controller.step(t_k, q_k, qd_k)`` on the measurement at t_k (q at the
   encoders, q̇ + the held noise sample) — the controller then advances its own state;
3. one compiled step (:func:`~afe_lab.loop.external.external_step`) logs the row,
   integrates the plant and the built-in observers over [t_k, t_k + dt) with τ_k held
   (RK4) and measures the plant at t_k+1.

An :class:`~afe_lab.exercises.base.Observer` runs beside the built-in controller
(or beside a Python controller): it gets (t_k, q_k, q̇_k, τ_k) after the step, and its
F̂ — read before — goes into the momentum observer's columns ``f_<a>_hat_mob``.

A student's exception, a τ or an estimate of the wrong shape or not finite stops the
run with status ``"error"`` and a message naming the student's file and line
(``sim.error`` holds it as a :class:`~afe_lab.exercises.loader.StudentCodeError`, whose
``__cause__`` is the original exception).  A controller that makes the plant diverge
stops it with ``"diverged"``, as the built-in one does.

For the lab: two simulations on the same scenario — ``Simulation(sc)`` and
``ExternalSimulation(sc, controller=cls)`` — stepped by the same counts and given the
same :meth:`apply` stay in lockstep (:mod:`.pair`); :meth:`replace_classes` swaps in a
reloaded class and resets.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..config.scenario import Scenario, load_scenario
from ..loop.closed_loop import DIVERGENCE_CAUSES
from ..loop.external import EXTERNAL_CAUSES, external_scratch_size, external_step
from ..loop.plant import noise_index, noise_samples
from ..model.jit import compiled_entry
from ..model.robot import RobotModel
from ..simulation import Simulation, StepStatus
from .base import CONTROLLER_REPORTS, Controller, Observer
from .context import Context, DesiredSignals, Gains, InitialEstimates, NominalModel
from .law import Law
from .loader import StudentCodeError, describe

#: Rows of the log buffer between two flushes into the trace.
_CHUNK_ROWS = 2048
#: Positions in the compiled step's argument list that change from step to step.
_ARG_STEP, _ARG_ROW = 1, 22


class _ShapeError(Exception):
    """A value a student returned has the wrong shape (message says which)."""


def _into(buffer: np.ndarray, value: Any, what: str) -> None:
    """Copy a student's vector into a fixed buffer, refusing another shape."""
    shape = getattr(value, "shape", None)
    if shape != buffer.shape:
        try:
            shape = np.shape(value)
        except Exception:  # a ragged list, an object numpy cannot shape
            shape = None
        if shape != buffer.shape:
            raise _ShapeError(f"{what} has shape {shape}, expected {buffer.shape} "
                              f"(got {value!r:.80})")
    try:
        buffer[...] = value
    except (TypeError, ValueError) as exc:
        raise _ShapeError(f"{what} is not a vector of numbers ({exc})") from None


class ExternalSimulation(Simulation):
    """A :class:`Simulation` with a student's ``controller`` class (in place of the
    built-in law) and/or ``observer`` class (beside it); see the module docstring.

    ``exercise`` names the exercise it runs under and ``withheld`` the pieces of
    ``ctx.law`` that exercise asks for.
    """

    def __init__(self, scenario: Scenario | str | Path,
                 overrides: Mapping[str, Any] | None = None, *,
                 controller: type | None = None, observer: type | None = None,
                 exercise: str = "", withheld: tuple[str, ...] = (),
                 ring_capacity: int | None = None) -> None:
        if controller is None and observer is None:
            raise ValueError("ExternalSimulation needs a controller or an observer class")
        for cls, base in ((controller, Controller), (observer, Observer)):
            if cls is not None and not (isinstance(cls, type) and issubclass(cls, base)):
                raise StudentCodeError(f"{getattr(cls, '__name__', cls)!r} must be a subclass "
                                       f"of afe_lab.exercises.{base.__name__}")
        self.controller_class = controller
        self.observer_class = observer
        self.exercise = exercise
        self.withheld = tuple(withheld)
        self.controller: Controller | None = None
        self.observer: Observer | None = None
        self.error: StudentCodeError | None = None
        self._ctx: Context | None = None
        forced: dict[str, Any] = {"sim.control": "sampled"}
        if observer is not None:
            forced["observers.momentum.enabled"] = True
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario, overrides or {})
        elif overrides:
            scenario = scenario.with_overrides(overrides)
        super().__init__(scenario.with_overrides(forced), None, ring_capacity)

    # ------------------------------------------------------------ the context
    def _build(self) -> None:
        self._ctx = None  # a rebuild (structural change): a new context at the reset
        super()._build()
        self._scratch = np.empty(external_scratch_size(
            self.rb, self.layout, self.ct.slotine_li_parameters.shape[0]))
        self._context_model = NominalModel(RobotModel(self.definition))

    def _build_controller(self) -> None:
        super()._build_controller()
        if self._ctx is not None:  # a live change: the same context, new values
            self._ctx.gains.refill(self._gain_values())
            self._ctx.signals.refill(self.ct.force_signals, self.ct.position_signals,
                                     self.ct.joint_signals, self.force_axes,
                                     self.joint_reference)

    def _gain_values(self) -> dict[str, Any]:
        obs = self.scenario.get("observers")
        return {**self.gains, "K_O": float(obs["momentum"]["gain"]),
                "gamma": float(obs["disturbance"]["gain"])}

    def _make_context(self) -> Context:
        lay = self.layout
        z = self.x[lay.n_plant : lay.n_plant + lay.n_ctrl]
        c = self.scenario.get("controller")
        ctx = Context(
            dt=self.dt, n=self.n, m=self.m, n_phi=self.n_phi, n_force=len(self.force_axes),
            task_axes=tuple(self.task_axes), force_axes=tuple(self.force_axes),
            position_axes=tuple(a for a in range(self.m) if a not in self.force_axes),
            estimate_axes=tuple(self.estimate_axes),
            estimate_mask=self.ct.estimate_mask.copy(),
            reference="joint" if self.joint_reference else "task",
            force_estimate_sign=int(c["force_estimate_sign"]),
            velocity_filter=float(c["velocity_filter"]),
            pinv_damping=float(self.ct.pinv_damping),
            adapted_names=tuple(self.adapted_names), model=self._context_model,
            gains=Gains(self._gain_values()),
            signals=DesiredSignals(self.ct.force_signals, self.ct.position_signals,
                                   self.ct.joint_signals, self.force_axes,
                                   self.joint_reference),
            initial=InitialEstimates(
                phi_hat=z[lay.phi_hat : lay.phi_hat + lay.n_phi],
                f_hat=z[lay.f_hat : lay.f_hat + lay.m],
                xi_hat=z[lay.xi_hat : lay.xi_hat + lay.n_force],
                p_dN=z[lay.p_dn : lay.p_dn + lay.n_force], q=self.q0, qd=self.qd0),
            exercise=self.exercise, law=None)
        ctx.replace(law=Law(ctx, self.withheld, self.exercise))
        return ctx

    @property
    def context(self) -> Context | None:
        """The context of the current run (None before a reset)."""
        return self._ctx

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to t = 0: the plant's initial state and a new instance of each class."""
        self._ctx = None
        super().reset()
        lay = self.layout
        self.error = None
        self._tau = np.zeros(self.n)
        sizes = {"m": lay.m, "n_force": lay.n_force, "n_phi": lay.n_phi}
        self._reports = {name: np.zeros(sizes[size]) for name, size in CONTROLLER_REPORTS}
        self._obs_f = np.zeros(self.m if self.observer_class else 0)
        self._obs_cols = (np.asarray(self._log_columns.f_mob, dtype=np.int64).copy()
                          if self.observer_class else np.zeros(0, dtype=np.int64))
        self._q_meas, self._qd_meas = self._first_measurement()
        self._rows = 0
        self._ctx = self._make_context()
        self.controller = self.observer = None
        for role, cls in (("controller", self.controller_class),
                          ("observer", self.observer_class)):
            if cls is not None:
                self.trace.meta[role] = f"{cls.__module__}.{cls.__qualname__}"
        try:
            if self.controller_class is not None:
                self.controller = self.controller_class(self._ctx)
            if self.observer_class is not None:
                self.observer = self.observer_class(self._ctx)
        except Exception as exc:
            cls = self.controller_class if self.controller is None else self.observer_class
            self._fail(describe(exc, f"{getattr(cls, '__name__', cls)}(ctx)"), exc)

    def _first_measurement(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.n
        lay = self.layout
        if lay.flexible and self.pl.motor_side:
            q, qd = self.x[2 * n : 3 * n].copy(), self.x[3 * n : 4 * n].copy()
        else:
            q, qd = self.x[:n].copy(), self.x[n : 2 * n].copy()
        if self.noise_on:
            sigma, rate, seed = self.noise_spec
            qd += noise_samples(sigma, seed, noise_index(self.t, rate), 1, n)[0]
        return q, qd

    def replace_classes(self, controller: type | None = None,
                        observer: type | None = None) -> None:
        """Swap in new classes (a reloaded file) and reset."""
        if controller is not None:
            self.controller_class = controller
        if observer is not None:
            self.observer_class = observer
        self.reset()

    @property
    def finished(self) -> bool:
        return self.state.status in ("completed", "diverged", "error")

    def _fail(self, error: StudentCodeError, cause: BaseException | None = None) -> None:
        if cause is not None:
            error.__cause__ = cause
        self.error = error
        self.state = StepStatus("error", str(error), self.t, "controller")

    # ------------------------------------------------------------------ step
    def _kernel_args(self, n_steps: int, builtin: bool, integrate: bool) -> list[Any]:
        noise, k0, rate = self._noise_block(n_steps)
        r = self._reports
        return [self.x, int(self.steps), float(self.dt), bool(builtin), bool(integrate),
                self._tau, r["f_hat"], r["xi_hat"], r["phi_hat"], r["p_dN"], self._obs_cols,
                self._obs_f, self.rb, self.pl, self.env, self.ct, self.ob, self.layout,
                self._settings, noise, int(k0), float(rate), self._log[0], self._log_columns,
                self._truth, self.peak_torque, self._scratch, self._q_meas, self._qd_meas]

    def _entry(self, args: list[Any]) -> Any:
        """The compiled step's entry point for this build's argument types: a call
        through it skips numba's type dispatch (about 25 µs of the 35 µs a dispatched
        call costs).  Resolved once per build or reset (working the types out costs
        about 1 ms, which it did at every chunk: a quarter of a live exercise's
        stepping); the arguments keep their types in between."""
        entry = self._external_entry
        if entry is None:
            entry = self._external_entry = compiled_entry(external_step, args) or external_step
        return entry

    def _forget_entry(self) -> None:
        super()._forget_entry()
        self._external_entry: Any = None

    def _report(self) -> None:
        """Read the controller's (and observer's) estimates into the step's buffers."""
        ctrl = self.controller
        if ctrl is not None:
            name = type(ctrl).__name__
            for attr, buffer in self._reports.items():
                _into(buffer, getattr(ctrl, attr), f"{name}.{attr}")
        if self.observer is not None:
            _into(self._obs_f, self.observer.f_hat, f"{type(self.observer).__name__}.f_hat")

    def _sample(self, t: float, q: np.ndarray, qd: np.ndarray) -> bool:
        """Steps 1–2 for the sample at t; False (and status "error") on a student fault."""
        ctrl = self.controller
        doing = f"reading the estimates at t = {t:.3f} s"
        try:
            self._report()
            if ctrl is not None:
                doing = f"{type(ctrl).__name__}.step at t = {t:.3f} s"
                tau = ctrl.step(t, q, qd)
                _into(self._tau, tau, f"the torque {type(ctrl).__name__}.step returned")
        except _ShapeError as exc:
            self._fail(StudentCodeError(f"{exc} ({doing})", *self._class_file(ctrl)))
            return False
        except Exception as exc:
            self._fail(describe(exc, doing), exc)
            return False
        return True

    def _observe(self, t: float, q: np.ndarray, qd: np.ndarray) -> bool:
        obs = self.observer
        if obs is None:
            return True
        try:
            obs.step(t, q, qd, self._tau.copy())
        except Exception as exc:
            self._fail(describe(exc, f"{type(obs).__name__}.step at t = {t:.3f} s"), exc)
            return False
        return True

    def _class_file(self, obj: Any) -> tuple[str, int]:
        import inspect

        try:
            cls = type(obj) if obj is not None else self.observer_class
            return inspect.getsourcefile(cls) or "", inspect.getsourcelines(cls)[1]
        except (TypeError, OSError):
            return "", 0

    def step(self, n_steps: int = 1) -> str:
        """Advance up to ``n_steps`` steps (to the end time, a divergence or an error)."""
        if self.finished:
            return self.state.status
        self.state.status = "running"
        builtin = self.controller_class is None
        done_total = 0
        while done_total < n_steps and not self.finished:
            chunk = min(n_steps - done_total, _CHUNK_ROWS * self._settings.log_every)
            done_total += self._run_chunk(chunk, builtin)
        self._flush()
        return self.state.status

    def _run_chunk(self, n_steps: int, builtin: bool) -> int:
        args = self._kernel_args(n_steps, builtin, True)
        entry = self._entry(args)
        dt, t_end, log = self.dt, self.duration, self._log
        q_meas, qd_meas = self._q_meas, self._qd_meas
        for s in range(n_steps):
            k = self.steps
            t = k * dt
            if t >= t_end - 1e-9 * dt:
                self._finish()
                return s
            q, qd = q_meas.copy(), qd_meas.copy()
            if not self._sample(t, q, qd):
                return s
            if self._rows >= log.shape[0]:
                self._flush()
            args[_ARG_STEP] = k
            args[_ARG_ROW] = log[self._rows]
            status, rows, cause = entry(*args)
            self._rows += rows
            if status != 0:
                self._stop(cause, t)
                return s
            self.steps = k + 1
            if not self._observe(t, q, qd):
                return s + 1
        if self.t >= t_end - 1e-9 * dt:
            self._finish()
        return n_steps

    def _stop(self, cause: int, t: float) -> None:
        if cause in EXTERNAL_CAUSES:
            name = type(self.controller).__name__ if self.controller else "the observer"
            if cause == 5:
                what = f"{name}.step returned a non-finite torque {self._tau.tolist()}"
            else:
                bad = [f"{a} = {v.tolist()}" for a, v in
                       [*self._reports.items(), ("observer f_hat", self._obs_f)]
                       if not np.isfinite(v).all()]
                what = f"{name} reported a non-finite estimate: {', '.join(bad)}"
            self._fail(StudentCodeError(f"{what} at t = {t:.3f} s",
                                        *self._class_file(self.controller)))
            return
        late = cause >= 10
        self._diverge(DIVERGENCE_CAUSES[cause % 10], t + (self.dt if late else 0.0))

    def _flush(self) -> None:
        if self._rows:
            self.trace.extend(self._log[: self._rows])
            self._rows = 0

    def _finish(self) -> None:
        """The last row, at the end time: one more sample, logged, no step taken."""
        if not self._final_logged:
            self._final_logged = True
            t = self.t
            q, qd = self._q_meas.copy(), self._qd_meas.copy()
            if not self._sample(t, q, qd):
                self._flush()
                return
            args = self._kernel_args(1, self.controller_class is None, False)
            if self._rows >= self._log.shape[0]:
                self._flush()
            args[_ARG_ROW] = self._log[self._rows]
            x_saved = self.x.copy()
            status, rows, _ = self._entry(args)(*args)
            self.x[:] = x_saved  # the state stays that of the end time
            if status == 0:
                self._rows += rows
            self._flush()
        if self.state.status != "error":
            self.state = StepStatus("completed", f"completed at t = {self.t:.3f} s")

    # --------------------------------------------------------------- results
    def controller_state(self) -> dict[str, list[float]]:
        """The controller's reported estimates now: φ̂, F̂, Ξ̂_N, p_dN."""
        ctrl = self.controller
        if ctrl is None:
            return super().controller_state()
        out = {}
        for key, attr in (("phi_hat", "phi_hat"), ("f_hat", "f_hat"), ("xi_hat", "xi_hat"),
                          ("p_dN", "p_dN")):
            try:
                out[key] = np.asarray(getattr(ctrl, attr), dtype=float).ravel().tolist()
            except (TypeError, ValueError, AttributeError):
                out[key] = []
        return out


def simulation_with(scenario: Scenario | str | Path, controller: str | None = None,
                    observer: str | None = None) -> ExternalSimulation:
    """An :class:`ExternalSimulation` with the classes of ``FILE.py[:Class]`` specs (the
    command line's ``--controller`` and ``--observer``)."""
    from .loader import load_class

    return ExternalSimulation(
        scenario, controller=load_class(controller, Controller) if controller else None,
        observer=load_class(observer, Observer) if observer else None)


class _Still(Controller):
    """τ = 0: for compiling the step."""

    def step(self, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.zeros(self.ctx.n)


def warm_up() -> None:
    """Compile (or load from numba's cache) the external step: a few steps of paper-sim1.
    The first run after an install compiles for about a minute; a grading batch does it
    once here instead of in every worker at once."""
    ExternalSimulation("paper-sim1", {"sim.duration": 0.003}, controller=_Still).run()
