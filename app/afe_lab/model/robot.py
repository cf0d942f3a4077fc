"""Robot definitions (``robots/<name>/robot.toml`` + URDF) and the pinocchio model.

A :class:`RobotModel` gives, for the n actuated joints q ∈ Rⁿ and the m task
coordinates p ∈ Rᵐ of the tool frame:

* forward kinematics p(q), the task Jacobian J(q) = ∂p/∂q and its time derivative J̇(q, q̇);
* M(q), the Coriolis matrix C(q, q̇) in Christoffel form (so Ṁ − 2C is skew-symmetric), g(q);
* the Slotine–Li regressor of eq. (5),
  ``Y(q, q̇, q̇_r, q̈_r) π = M(q) q̈_r + C(q, q̇) q̇_r + g(q)``, over all inertial
  parameters π of the URDF, and its split into the adapted parameters φ and a known part.

Nothing here is written per robot: everything comes from pinocchio and the URDF.

Adapted parameters.  Each adapted parameter φ_k is a linear function of the URDF's
inertial parameters, φ = L π, with a right inverse D (L D = I) that says how π moves
when φ does.  The controller's model is π̂ = (I − D L) π_nominal + D φ̂, so

    Y π̂ = Y (I − D L) π_nominal  +  (Y D) φ̂  =  τ_known + Y_φ φ̂ .

Two kinds are declared in ``robot.toml``:

* ``point_mass``: a point mass at ``position`` in ``link``'s frame; L picks that link's
  mass and D is the inertial-parameter vector of a unit point mass there.
* ``lumped``: φ_k = Σ_j c_kj π_j with coefficients named ``"<link>.<param>"``
  (param ∈ m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz, about the joint frame that
  moves the link); D = L⁺.

Coupled joints.  A robot whose URDF has more joints than actuators (a parallelogram,
a locked joint) declares a constant coupling q_urdf = G q; then M = Gᵀ M_u G,
C = Gᵀ C_u G, g = Gᵀ g_u, J = J_u G and Y = Gᵀ Y_u.

The Slotine–Li regressor.  pinocchio's ``computeJointTorqueRegressor(q, v, a)`` is
the regressor of M a + C(q, v) v + g, not of M q̈_r + C(q, q̇) q̇_r + g.  Because the
Christoffel symbols Γ_ijk are symmetric in j, k, B(v, w) = C(q, v) w is a symmetric
bilinear form with B(v, v) = C(q, v) v, so with u = (q̇ + q̇_r)/2, w = (q̇ − q̇_r)/2
(u + w = q̇, u − w = q̇_r):

    B(q̇, q̇_r) = B(u, u) − B(w, w)
    Y_SL = R_g(q, u, q̈_r) − R_0(q, w, 0)

where R_g is the torque regressor of the model with gravity and R_0 of the same model
with gravity switched off.  Two pinocchio calls, exact, for any URDF.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..resources import robots_dir

#: pinocchio's order of the 10 inertial parameters of a body (about the joint frame).
INERTIAL_PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
_AXES = {"x": 0, "y": 1, "z": 2}
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class AdaptedParameter:
    """One unknown inertial parameter φ_k that the controller adapts.

    ``selector`` is the row of L (φ_k = selector · π); ``direction`` the column of D.
    """

    name: str
    unit: str
    description: str
    selector: np.ndarray
    direction: np.ndarray | None


@dataclass(frozen=True)
class RobotDefinition:
    """The contents of ``robots/<name>/robot.toml``, validated."""

    name: str
    title: str
    folder: Path
    urdf_path: Path
    tool_frame: str
    task_axes: tuple[str, ...]
    home: tuple[float, ...]
    gravity: tuple[float, float, float]
    joint_names: tuple[str, ...]
    adapted_specs: tuple[dict[str, Any], ...]
    coupling: dict[str, tuple[float, ...]] | None
    torque_limits: tuple[float, ...] | None
    view: dict[str, Any] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def n_task(self) -> int:
        return len(self.task_axes)


def available_robots() -> list[str]:
    """Names of the robots shipped in ``robots/``."""
    return sorted(p.parent.name for p in robots_dir().glob("*/robot.toml"))


def _number_list(value: Any, key: str, file: str, length: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise ConfigError(key, f"must be a list of numbers, got {value!r}", file)
    if not all(math.isfinite(v) for v in value):
        raise ConfigError(key, f"must be finite numbers, got {value!r}", file)
    if length is not None and len(value) != length:
        raise ConfigError(key, f"must have {length} entries, got {len(value)}", file)
    return tuple(float(v) for v in value)


def load_robot(name_or_path: str | Path) -> RobotDefinition:
    """Load a robot by name (``scara``, ``phantom``) or by the path of its ``robot.toml``."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        candidate = robots_dir() / str(name_or_path) / "robot.toml"
        if not candidate.is_file():
            raise ConfigError(
                "robot", f"unknown robot {str(name_or_path)!r}; available: {available_robots()}"
            )
        path = candidate
    file = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError("robot", "file not found", file) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("robot", f"malformed TOML: {exc}", file) from None
    known = {
        "name", "title", "urdf", "tool_frame", "task_axes", "home", "gravity", "joints",
        "adapted", "coupling", "torque_limits", "view", "defaults",
    }
    for key in raw:
        if key not in known:
            raise ConfigError(key, f"unknown key; valid keys: {sorted(known)}", file)
    for key in ("name", "urdf", "tool_frame", "task_axes"):
        if key not in raw:
            raise ConfigError(key, "missing", file)
    urdf_path = path.parent / str(raw["urdf"])
    if not urdf_path.is_file():
        raise ConfigError("urdf", f"URDF file {urdf_path} not found", file)
    axes = raw["task_axes"]
    if not isinstance(axes, list) or not axes or any(a not in _AXES for a in axes):
        raise ConfigError("task_axes", f"must be a list of 'x', 'y', 'z', got {axes!r}", file)
    if len(set(axes)) != len(axes):
        raise ConfigError("task_axes", f"repeated axis in {axes!r}", file)
    coupling = None
    if "coupling" in raw:
        if not isinstance(raw["coupling"], dict):
            raise ConfigError("coupling", "must be a table urdf_joint = [coefficients]", file)
        coupling = {
            str(k): _number_list(v, f"coupling.{k}", file) for k, v in raw["coupling"].items()
        }
    adapted = raw.get("adapted", [])
    if not isinstance(adapted, list) or not all(isinstance(a, dict) for a in adapted):
        raise ConfigError("adapted", "must be an array of tables [[adapted]]", file)
    gravity = _number_list(raw.get("gravity", [0.0, 0.0, -9.81]), "gravity", file, 3)
    home = raw.get("home")
    joints = raw.get("joints")
    limits = raw.get("torque_limits")
    definition = RobotDefinition(
        name=str(raw["name"]),
        title=str(raw.get("title", raw["name"])),
        folder=path.parent,
        urdf_path=urdf_path,
        tool_frame=str(raw["tool_frame"]),
        task_axes=tuple(axes),
        home=_number_list(home, "home", file) if home is not None else (),
        gravity=(gravity[0], gravity[1], gravity[2]),
        joint_names=tuple(str(j) for j in joints) if joints else (),
        adapted_specs=tuple(adapted),
        coupling=coupling,
        torque_limits=_number_list(limits, "torque_limits", file) if limits else None,
        view=dict(raw.get("view", {})),
        raw=raw,
    )
    RobotModel(definition)  # validate everything that needs the URDF now, with the file named
    return definition


def point_mass_parameters(mass: float, position: np.ndarray) -> np.ndarray:
    """pinocchio's 10 inertial parameters of a point mass at ``position`` [m] of a body frame."""
    c = np.asarray(position, dtype=float)
    cc = float(c @ c)
    return mass * np.array(
        [1.0, c[0], c[1], c[2], cc - c[0] ** 2, -c[0] * c[1], cc - c[1] ** 2,
         -c[0] * c[2], -c[1] * c[2], cc - c[2] ** 2]
    )


class RobotModel:
    """pinocchio model of a robot definition, with the paper's dynamic quantities.

    ``phi`` overrides the values of adapted parameters in this model (for example the
    plant's true m2); without it the model has the URDF's inertial values.

    Units: q [rad], q̇ [rad/s], p [m], τ [N·m], F [N].
    """

    def __init__(self, definition: RobotDefinition, phi: dict[str, float] | None = None) -> None:
        self.definition = definition
        file = str(definition.folder / "robot.toml")
        try:
            model = pin.buildModelFromUrdf(str(definition.urdf_path))
        except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
            raise ConfigError("urdf", f"pinocchio cannot load the URDF: {exc}", file) from None
        model.gravity = pin.Motion(np.array(definition.gravity), np.zeros(3))
        self.model = model
        self.data = model.createData()
        self.model_no_gravity = model.copy()
        self.model_no_gravity.gravity = pin.Motion.Zero()
        self.data_no_gravity = self.model_no_gravity.createData()
        if not model.existFrame(definition.tool_frame):
            raise ConfigError("tool_frame", f"no frame {definition.tool_frame!r} in the URDF", file)
        self.tool_frame_id = model.getFrameId(definition.tool_frame)
        self.task_rows = [_AXES[a] for a in definition.task_axes]
        self.urdf_joint_names = tuple(model.names[1:])
        if any(model.joints[i].nq != 1 for i in range(1, model.njoints)):
            raise ConfigError("urdf", "only one-degree-of-freedom joints are supported", file)
        self.coupling = self._coupling_matrix(file)
        self.n = self.coupling.shape[1]
        self.m = len(self.task_rows)
        if self.m > self.n:
            raise ConfigError(
                "task_axes", f"{self.m} task axes for {self.n} actuated joints", file
            )
        self.joint_names = definition.joint_names or self.urdf_joint_names[: self.n]
        if len(self.joint_names) != self.n:
            raise ConfigError("joints", f"must name {self.n} actuated joints", file)
        self.identity_coupling = self.coupling.shape == (model.nq, model.nq) and np.array_equal(
            self.coupling, np.eye(model.nq)
        )
        self.home = np.array(definition.home if definition.home else np.zeros(self.n))
        if self.home.shape != (self.n,):
            raise ConfigError("home", f"must have {self.n} entries", file)
        self.n_params = 10 * (model.njoints - 1)
        adapted = [self._adapted_parameter(i, s, file)
                   for i, s in enumerate(definition.adapted_specs)]
        names = [a.name for a in adapted]
        if len(set(names)) != len(names):
            raise ConfigError("adapted", f"repeated parameter name in {names}", file)
        self.L = np.array([a.selector for a in adapted]).reshape(-1, self.n_params)
        if any(a.direction is None for a in adapted):
            right_inverse = np.linalg.pinv(self.L)
            adapted = [
                a if a.direction is not None
                else AdaptedParameter(a.name, a.unit, a.description, a.selector,
                                      right_inverse[:, k].copy())
                for k, a in enumerate(adapted)
            ]
        self.adapted = tuple(adapted)
        self.adapted_names = tuple(names)
        self.D = np.array([a.direction for a in self.adapted]).reshape(-1, self.n_params).T
        if self.adapted and not np.allclose(self.L @ self.D, np.eye(len(self.adapted)), atol=1e-9):
            raise ConfigError("adapted", "the adapted parameters are not independent", file)
        self.pi_urdf = self.inertial_parameters()
        #: π_known = (I − D L) π_nominal: the part of the model the controller knows.
        self.pi_known = self.pi_urdf - self.D @ (self.L @ self.pi_urdf)
        self.phi_urdf = self.L @ self.pi_urdf
        if phi:
            self.set_phi(phi)
        # [π_known | D]: one matmul gives τ_known and Y_φ from the full regressor.
        self._known_and_directions = np.column_stack([self.pi_known, self.D])
        self.tau_limits = (
            np.array(definition.torque_limits) if definition.torque_limits else None
        )

    # ------------------------------------------------------------------ set-up
    def _coupling_matrix(self, file: str) -> np.ndarray:
        nq = self.model.nq
        spec = self.definition.coupling
        if spec is None:
            return np.eye(nq)
        unknown = set(spec) - set(self.urdf_joint_names)
        if unknown:
            raise ConfigError(
                "coupling", f"unknown URDF joints {sorted(unknown)}; "
                f"URDF joints: {list(self.urdf_joint_names)}", file
            )
        missing = set(self.urdf_joint_names) - set(spec)
        if missing:
            raise ConfigError("coupling", f"no row for URDF joints {sorted(missing)}", file)
        widths = {len(v) for v in spec.values()}
        if len(widths) != 1:
            raise ConfigError("coupling", "all rows must have the same length", file)
        return np.array([spec[name] for name in self.urdf_joint_names], dtype=float)

    def _body_index(self, link: str, key: str, file: str) -> int:
        if not self.model.existFrame(link):
            raise ConfigError(key, f"no link {link!r} in the URDF", file)
        frame = self.model.frames[self.model.getFrameId(link)]
        joint = frame.parentJoint
        if joint == 0:
            raise ConfigError(key, f"link {link!r} does not move", file)
        return joint - 1

    def _adapted_parameter(self, i: int, spec: dict[str, Any], file: str) -> AdaptedParameter:
        key = f"adapted[{i}]"
        name = spec.get("name")
        if not isinstance(name, str) or not name.isidentifier():
            raise ConfigError(f"{key}.name", f"must be an identifier, got {name!r}", file)
        kind = spec.get("kind")
        selector = np.zeros(self.n_params)
        if kind == "point_mass":
            body = self._body_index(str(spec.get("link")), f"{key}.link", file)
            position = np.array(_number_list(spec.get("position"), f"{key}.position", file, 3))
            frame = self.model.frames[self.model.getFrameId(str(spec["link"]))]
            # position is given in the link frame; express it in the joint (body) frame
            position = frame.placement.act(position)
            selector[10 * body] = 1.0
            direction = np.zeros(self.n_params)
            direction[10 * body : 10 * body + 10] = point_mass_parameters(1.0, position)
        elif kind == "lumped":
            coefficients = spec.get("coefficients")
            if not isinstance(coefficients, dict) or not coefficients:
                raise ConfigError(f"{key}.coefficients", "must be a non-empty table", file)
            for pname, c in coefficients.items():
                link, _, par = str(pname).rpartition(".")
                if par not in INERTIAL_PARAMETER_NAMES:
                    raise ConfigError(
                        f"{key}.coefficients.{pname}",
                        f"parameter must be one of {INERTIAL_PARAMETER_NAMES}", file,
                    )
                if not isinstance(c, int | float) or isinstance(c, bool) or not math.isfinite(c):
                    raise ConfigError(f"{key}.coefficients.{pname}", "must be a number", file)
                body = self._body_index(link, f"{key}.coefficients.{pname}", file)
                selector[10 * body + INERTIAL_PARAMETER_NAMES.index(par)] += float(c)
            direction = None  # D = L⁺, set once all rows of L are known
        else:
            raise ConfigError(f"{key}.kind", f"must be 'point_mass' or 'lumped', got {kind!r}",
                              file)
        return AdaptedParameter(
            name=name, unit=str(spec.get("unit", "")),
            description=str(spec.get("description", "")),
            selector=selector, direction=direction,
        )

    # ------------------------------------------------------------ parameters
    def inertial_parameters(self) -> np.ndarray:
        """π: the 10 inertial parameters of every body, in pinocchio's order."""
        return np.concatenate(
            [self.model.inertias[j].toDynamicParameters() for j in range(1, self.model.njoints)]
        )

    def set_inertial_parameters(self, pi: np.ndarray) -> None:
        """Set every body's inertia from π (a massless body must have no inertia either)."""
        for j in range(1, self.model.njoints):
            block = np.asarray(pi[10 * (j - 1) : 10 * j], dtype=float)
            if block[0] == 0.0:
                if np.any(block != 0.0):
                    raise ConfigError(f"inertia.{self.model.names[j]}",
                                      "a body with zero mass must have zero inertia")
                inertia = pin.Inertia.Zero()
            else:
                inertia = pin.Inertia.FromDynamicParameters(block)
            self.model.inertias[j] = inertia
            self.model_no_gravity.inertias[j] = inertia

    @property
    def phi(self) -> np.ndarray:
        """φ = L π of this model (the true values, for a plant's model)."""
        return self.L @ self.inertial_parameters()

    def set_phi(self, values: dict[str, float]) -> None:
        """Set adapted parameters of this model by name: π ← π + D (φ_new − φ)."""
        phi = self.phi.copy()
        for name, value in values.items():
            if name not in self.adapted_names:
                raise ConfigError(
                    f"plant.phi.{name}", f"unknown parameter; adapted: {list(self.adapted_names)}"
                )
            phi[self.adapted_names.index(name)] = float(value)
        pi = self.inertial_parameters()
        self.set_inertial_parameters(pi + self.D @ (phi - self.L @ pi))

    # ------------------------------------------------------------ kinematics
    def _urdf(self, x: np.ndarray) -> np.ndarray:
        return x if self.identity_coupling else self.coupling @ x

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """p(q): the task coordinates of the tool frame [m]."""
        pin.framesForwardKinematics(self.model, self.data, self._urdf(np.asarray(q, float)))
        return self.data.oMf[self.tool_frame_id].translation[self.task_rows].copy()

    def tool_position_3d(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, self._urdf(np.asarray(q, float)))
        return self.data.oMf[self.tool_frame_id].translation.copy()

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p(q), J(q)): task position [m] and task Jacobian J = ∂p/∂q (m × n)."""
        j6 = pin.computeFrameJacobian(
            self.model, self.data, self._urdf(q), self.tool_frame_id, _LWA
        ).reshape(6, -1)  # pinocchio returns a 6-vector for a one-joint model
        p = self.data.oMf[self.tool_frame_id].translation[self.task_rows]
        jac = j6[self.task_rows]
        if not self.identity_coupling:
            jac = jac @ self.coupling
        return p, jac

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.kinematics(np.asarray(q, float))[1]

    def jacobian_dot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """J̇(q, q̇) = dJ/dt along q̇ (m × n)."""
        pin.computeJointJacobiansTimeVariation(self.model, self.data, self._urdf(q), self._urdf(qd))
        pin.updateFramePlacements(self.model, self.data)
        jd = pin.getFrameJacobianTimeVariation(self.model, self.data, self.tool_frame_id, _LWA)
        jd = jd.reshape(6, -1)[self.task_rows]  # (6,) for a one-joint model
        return jd if self.identity_coupling else jd @ self.coupling

    # -------------------------------------------------------------- dynamics
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), symmetric positive definite (n × n)."""
        mu = pin.crba(self.model, self.data, self._urdf(np.asarray(q, float)))
        mu = np.triu(mu) + np.triu(mu, 1).T
        g = self.coupling
        return mu if self.identity_coupling else g.T @ mu @ g

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) in Christoffel form: Ṁ − 2C is skew-symmetric."""
        cu = pin.computeCoriolisMatrix(self.model, self.data, self._urdf(q), self._urdf(qd))
        g = self.coupling
        return cu.copy() if self.identity_coupling else g.T @ cu @ g

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """g(q) [N·m]."""
        gu = pin.computeGeneralizedGravity(self.model, self.data, self._urdf(np.asarray(q, float)))
        return gu.copy() if self.identity_coupling else self.coupling.T @ gu

    def nonlinear_effects(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) q̇ + g(q) [N·m]."""
        hu = pin.nonLinearEffects(self.model, self.data, self._urdf(q), self._urdf(qd))
        return hu.copy() if self.identity_coupling else self.coupling.T @ hu

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹(τ − C q̇ − g) for the actuated joints."""
        if self.identity_coupling:
            return pin.aba(self.model, self.data, q, qd, tau)
        mass = self.mass_matrix(q)
        return np.linalg.solve(mass, tau - self.nonlinear_effects(q, qd))

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray) -> float:
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(self.model, self.data, self._urdf(q)))

    # ------------------------------------------------------------- regressor
    def slotine_li_regressor(
        self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray
    ) -> np.ndarray:
        """Y(q, q̇, q̇_r, q̈_r) over all inertial parameters π (n × 10·bodies), eq. (5).

        Y π = M(q) q̈_r + C(q, q̇) q̇_r + g(q) (see the module docstring for the derivation).
        """
        qu, qdu = self._urdf(q), self._urdf(qd)
        qdru, qddru = self._urdf(qd_r), self._urdf(qdd_r)
        u = 0.5 * (qdu + qdru)
        w = 0.5 * (qdu - qdru)
        y = pin.computeJointTorqueRegressor(self.model, self.data, qu, u, qddru)
        y = y - pin.computeJointTorqueRegressor(
            self.model_no_gravity, self.data_no_gravity, qu, w, np.zeros_like(qu)
        )
        y = y.reshape(len(qu), -1)  # pinocchio returns a vector for a one-joint model
        return y if self.identity_coupling else self.coupling.T @ y

    def adapted_regressor(
        self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(τ_known, Y_φ): the known part Y π_known (n,) and the regressor of φ (n × n_φ)."""
        both = self.slotine_li_regressor(q, qd, qd_r, qdd_r) @ self._known_and_directions
        return both[:, 0], both[:, 1:]
