"""What a student's controller knows: the :class:`Context` it is built with.

The context holds the *nominal* model of the robot (:class:`NominalModel`, pinocchio:
p(q), J(q), J̇(q, q̇), M, C, g and the Slotine–Li regressor of the adapted parameters),
the scenario's gains expanded per axis (:class:`Gains`), the desired signals with
their derivatives (:class:`DesiredSignals`), the initial estimates
(:class:`InitialEstimates`), the axes, dt, and the paper's law piece by piece
(:class:`~afe_lab.exercises.law.Law`, less what an exercise asks you to write).

Nothing of the true plant: not its parameters (``plant.phi``), not the environment
(wall position, stiffness, friction), not the contact force, not the flexibility or the
noise.  Asking the context for anything else is an ``AttributeError`` that says so.

Units: q [rad], q̇ [rad/s], p [m], τ [N·m], F [N], t and dt [s].
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..loop.signals import SIGNAL_CODES, eval_signal
from ..model.robot import RobotModel

_SIGNAL_NAMES = {code: name for name, code in SIGNAL_CODES.items()}

#: What a controller may not read, named in the error when it asks.
_TRUE_PLANT = ("the true parameters (plant.phi), the environment (wall position, stiffness, "
               "friction), the contact force, the joint flexibility and the noise")


def _frozen(values: Any) -> np.ndarray:
    out = np.array(values, dtype=float)
    out.flags.writeable = False
    return out


def _refill(target: np.ndarray, values: Any) -> None:
    """Copy ``values`` into a read-only array in place (live changes keep the object)."""
    target.flags.writeable = True
    target[...] = values
    target.flags.writeable = False


class _Strict:
    """Attribute access that names what there is, and says the true plant is not here."""

    __slots__ = ()

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        public = sorted(a for c in type(self).__mro__ for a in getattr(c, "__slots__", ())
                        if not a.startswith("_"))
        public += sorted(a for a in dir(type(self)) if not a.startswith("_")
                         and a not in public)
        raise AttributeError(
            f"{type(self).__name__} has no attribute {name!r}; it has {public}. A controller "
            f"sees the nominal model, the gains, the desired signals and dt, never {_TRUE_PLANT}")

    def __setattr__(self, name: str, value: Any) -> None:
        if name.startswith("_") or getattr(self, "_open", False):
            object.__setattr__(self, name, value)
            return
        raise AttributeError(f"{type(self).__name__}.{name} is read-only")


class Gains(_Strict):
    """The scenario's gains, one entry per axis, joint or parameter (read-only arrays;
    the lab's sliders change them in place while a run goes on — read them each step).

    ``Lambda`` Λ [1/s] per task axis (per joint with the joint reference); ``K_V``
    [N·m·s/rad] per joint; ``K_p`` [N·s/m] per task axis; ``Gamma_phi`` Γ_φ per adapted
    parameter; ``Gamma_F`` Γ_F [N/m] per task axis; ``K_F`` [m/(N·s)] and ``Gamma_Xi``
    Γ_Ξ per force axis; ``K_O`` [1/s] the momentum observer's gain and ``gamma`` [1/s] the
    disturbance observer's bandwidth (``observers.*.gain``), for an observer.
    """

    __slots__ = ("Gamma_F", "Gamma_Xi", "Gamma_phi", "K_F", "K_O", "K_V", "K_p", "Lambda",
                 "_open", "gamma")

    def __init__(self, values: dict[str, Any]) -> None:
        object.__setattr__(self, "_open", True)
        for name, value in values.items():
            setattr(self, name, _frozen(value) if np.ndim(value) else float(value))
        object.__setattr__(self, "_open", False)

    def refill(self, values: dict[str, Any]) -> None:
        """New values (a live change), into the same arrays where the sizes match."""
        object.__setattr__(self, "_open", True)
        for name, value in values.items():
            old = getattr(self, name, None)
            if isinstance(old, np.ndarray) and np.shape(value) == old.shape:
                _refill(old, value)
            else:
                setattr(self, name, _frozen(value) if np.ndim(value) else float(value))
        object.__setattr__(self, "_open", False)

    def __repr__(self) -> str:
        parts = ", ".join(f"{n}={getattr(self, n)!r}" for n in sorted(self.__slots__)
                          if not n.startswith("_"))
        return f"Gains({parts})"


class DesiredSignal:
    """One desired signal: ``eval(t) -> (value, d/dt, d²/dt²)`` (analytic derivatives)."""

    __slots__ = ("_row",)

    def __init__(self, row: np.ndarray) -> None:
        self._row = np.array(row, dtype=float)

    def eval(self, t: float) -> tuple[float, float, float]:
        """(value, d/dt, d²/dt²) at t [s]."""
        v, dv, ddv = eval_signal(self._row, float(t))
        return float(v), float(dv), float(ddv)

    def __repr__(self) -> str:
        return f"DesiredSignal({_SIGNAL_NAMES.get(int(self._row[0]), '?')}, {self._row[1:]})"


class DesiredSignals(_Strict):
    """The desired signals: ``force[k]`` F_d on force axis k (N); ``position[a]`` p_d on
    task axis a (m; ``None`` on a force axis, whose p_d comes from the force loop (8));
    ``joints[i]`` q_d of joint i (rad) with the joint reference.

    ``force_at(t)``, ``position_at(t)``, ``joints_at(t)`` evaluate all of a kind at once
    into three arrays (value, first and second derivative).
    """

    __slots__ = ("_force_axes", "_m", "_open", "force", "joints", "position")

    def __init__(self, force_rows: np.ndarray, position_rows: np.ndarray,
                 joint_rows: np.ndarray, force_axes: Sequence[int], joint_reference: bool
                 ) -> None:
        object.__setattr__(self, "_open", True)
        self.refill(force_rows, position_rows, joint_rows, force_axes, joint_reference)

    def refill(self, force_rows: np.ndarray, position_rows: np.ndarray,
               joint_rows: np.ndarray, force_axes: Sequence[int], joint_reference: bool
               ) -> None:
        """New signals (a live change)."""
        object.__setattr__(self, "_open", True)
        self._force_axes = tuple(force_axes)
        self._m = len(position_rows)
        self.force = tuple(DesiredSignal(r) for r in force_rows)
        self.position = tuple(None if (a in self._force_axes or joint_reference)
                              else DesiredSignal(r) for a, r in enumerate(position_rows))
        self.joints = tuple(DesiredSignal(r) for r in joint_rows) if joint_reference else ()
        object.__setattr__(self, "_open", False)

    @staticmethod
    def _stack(signals: Sequence[DesiredSignal | None], t: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows = [(0.0, 0.0, 0.0) if s is None else s.eval(t) for s in signals]
        if not rows:
            empty = np.zeros(0)
            return empty, empty.copy(), empty.copy()
        value, d1, d2 = np.array(rows).T
        return value.copy(), d1.copy(), d2.copy()

    def force_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F_dN, Ḟ_dN, F̈_dN) at t, one entry per force axis [N, N/s, N/s²]."""
        return self._stack(self.force, t)

    def position_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p_d, ṗ_d, p̈_d) at t per task axis [m, m/s, m/s²]; 0 on the force axes."""
        return self._stack(self.position, t)

    def joints_at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, q̇_d, q̈_d) at t per joint [rad, rad/s, rad/s²] (joint reference)."""
        return self._stack(self.joints, t)


class InitialEstimates(_Strict):
    """The scenario's initial estimates and state (read-only arrays): ``phi_hat`` φ̂(0),
    ``f_hat`` F̂(0) per task axis [N], ``xi_hat`` Ξ̂_N(0) [m/N] and ``p_dN`` p_dN(0) = p(q(0))
    [m] per force axis, ``q`` q(0) [rad] and ``qd`` q̇(0) [rad/s]."""

    __slots__ = ("_open", "f_hat", "p_dN", "phi_hat", "q", "qd", "xi_hat")

    def __init__(self, **values: Any) -> None:
        object.__setattr__(self, "_open", True)
        for name, value in values.items():
            setattr(self, name, _frozen(value))
        object.__setattr__(self, "_open", False)


class NominalModel(_Strict):
    """The robot as the controller knows it: pinocchio, with the URDF's values of the
    adapted parameters (φ_nominal) — the plant's may differ, which is what φ̂ adapts.

    Every method takes actuated joint vectors and returns new arrays.
    """

    __slots__ = ("_open", "_robot", "adapted_names", "joint_names", "m", "n", "phi_nominal",
                 "task_axes")

    def __init__(self, robot: RobotModel) -> None:
        object.__setattr__(self, "_open", True)
        self._robot = robot
        self.n = robot.n
        self.m = robot.m
        self.adapted_names = tuple(robot.adapted_names)
        self.joint_names = tuple(robot.joint_names)
        self.task_axes = tuple(robot.definition.task_axes)
        self.phi_nominal = _frozen(robot.phi_urdf)
        object.__setattr__(self, "_open", False)

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """p(q) [m]: the tool's task coordinates."""
        return self._robot.tool_position(q)

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p(q) [m], J(q) = ∂p/∂q (m × n)), one pinocchio call."""
        return self._robot.kinematics(np.asarray(q, dtype=float))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J(q) (m × n)."""
        return self._robot.jacobian(q)

    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """J̇(q, q̇) = dJ/dt along q̇ (m × n)."""
        return self._robot.jacobian_dot(np.asarray(q, dtype=float), np.asarray(qd, dtype=float))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (n × n), symmetric positive definite."""
        return self._robot.mass_matrix(q)

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) (n × n), Christoffel form: Ṁ − 2C is skew-symmetric."""
        return self._robot.coriolis_matrix(np.asarray(q, dtype=float),
                                           np.asarray(qd, dtype=float))

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """g(q) [N·m]."""
        return self._robot.gravity_torque(q)

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ + g(q) [N·m]."""
        return self._robot.nonlinear_effects(np.asarray(q, dtype=float),
                                             np.asarray(qd, dtype=float))

    def adapted_regressor(self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                          qdd_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(τ_known (n,), Y_φ (n × n_φ)): the Slotine–Li torques
        M(q) q̈_r + C(q, q̇) q̇_r + g(q) = τ_known + Y_φ φ, split into the part the
        controller knows and the regressor of the adapted parameters φ, eq. (5)."""
        return self._robot.adapted_regressor(np.asarray(q, dtype=float),
                                             np.asarray(qd, dtype=float),
                                             np.asarray(qd_r, dtype=float),
                                             np.asarray(qdd_r, dtype=float))

    def __repr__(self) -> str:
        return (f"NominalModel({self._robot.definition.name}: n = {self.n}, m = {self.m}, "
                f"adapted {list(self.adapted_names)} = {self.phi_nominal.tolist()})")


class Context(_Strict):
    """Everything a controller knows (see the module docstring); built by the runner,
    one per run.  Attributes:

    ``dt`` [s] the control period (1/dt Hz); ``n`` joints, ``m`` task axes, ``n_phi``
    adapted parameters, ``n_force`` force axes; ``task_axes`` their names (``("x",
    "y")``); ``force_axes`` the indices of N (force-controlled), ``position_axes`` of T,
    ``estimate_axes`` where F̂ is estimated (Remark 1) and ``estimate_mask`` (m,) 1 there;
    ``reference`` "task" or "joint"; ``force_estimate_sign`` +1 keeps F̂_N ≥ 0 (Section
    5), −1 ≤ 0, 0 free; ``velocity_filter`` ω_c [rad/s] (0: none) of the built-in
    de-noising filter; ``pinv_damping`` λ of the built-in J† at a singularity;
    ``adapted_names``; ``model`` (:class:`NominalModel`), ``gains`` (:class:`Gains`),
    ``signals`` (:class:`DesiredSignals`), ``initial`` (:class:`InitialEstimates`),
    ``law`` (:class:`~afe_lab.exercises.law.Law`); ``exercise`` the exercise's name
    ("" outside one).
    """

    __slots__ = ("_open", "adapted_names", "dt", "estimate_axes", "estimate_mask",
                 "exercise", "force_axes", "force_estimate_sign", "gains", "initial", "law",
                 "m", "model", "n", "n_force", "n_phi", "pinv_damping", "position_axes",
                 "reference", "signals", "task_axes", "velocity_filter")

    def __init__(self, **values: Any) -> None:
        object.__setattr__(self, "_open", True)
        for name, value in values.items():
            setattr(self, name, value)
        object.__setattr__(self, "_open", False)

    def replace(self, **values: Any) -> None:
        """Set attributes (the runner's, for a live change of the scenario)."""
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        return (f"Context(dt={self.dt}, task_axes={self.task_axes}, force_axes="
                f"{self.force_axes}, estimate_axes={self.estimate_axes}, reference="
                f"{self.reference!r}, model={self.model!r})")
