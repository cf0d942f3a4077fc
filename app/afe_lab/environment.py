"""The environment the tool touches: what force F the robot exerts on it.

F is the force the robot exerts on the environment, in task coordinates, as in eq. (1)
(the environment pushes back on the robot with −F, which enters the plant as −Jᵀ F).

* :class:`Wall` — a unilateral spring, eq. (3): along task axis ``a``,
  F_a = K_e (p_a − x_e) while the tool penetrates (``side`` = +1: p_a > x_e), else 0;
  with optional Coulomb + viscous contact friction tangential to the wall while in
  contact, F_t = sgn(ṗ_t)(c0 + c1 |ṗ_t|) on every other task axis (the paper's
  Simulation 2: c0 = 1 N, c1 = 2 N·s/m).  The friction force on the robot opposes the
  sliding velocity, so the force the robot exerts on the surface points along it.
* :class:`AttachedSpring` — a bilateral spring fixed to the tool (the PHANToM
  experiment): F_a = K (p_a − p0_a) on its axis, in and out of "contact".
* :class:`AppliedForce` — a prescribed force F(t) per task axis (the AFE step test,
  the singular trajectory of Fig. 11).

``force(t, p, ṗ)`` takes and returns plain float lists: it runs in the inner loop.
"""

from __future__ import annotations

from dataclasses import dataclass

from .signals import ScalarSignal


@dataclass
class Wall:
    """Unilateral spring wall. stiffness K_e [N/m], position x_e [m], friction c0 [N], c1 [N·s/m]."""

    axis: int
    position: float
    stiffness: float
    side: int = 1
    friction: bool = False
    c0: float = 1.0
    c1: float = 2.0
    n_task: int = 2

    @property
    def compliance(self) -> float:
        """Ξ = 1/K_e [m/N] (0 for an infinitely... never: stiffness > 0 is validated)."""
        return 1.0 / self.stiffness

    def force(self, t: float, p: list[float], pd: list[float]) -> tuple[list[float], bool]:
        a = self.axis
        penetration = (p[a] - self.position) * self.side
        force = [0.0] * self.n_task
        if penetration <= 0.0:
            return force, False
        force[a] = self.side * self.stiffness * penetration
        if self.friction:
            for k in range(self.n_task):
                if k != a:
                    v = pd[k]
                    if v > 0.0:
                        force[k] = self.c0 + self.c1 * v
                    elif v < 0.0:
                        force[k] = -self.c0 + self.c1 * v
        return force, True


@dataclass
class AttachedSpring:
    """A bilateral spring on the tool: stiffness K [N/m] along ``axis``, rest position p0 [m]."""

    axis: int
    position: float
    stiffness: float
    n_task: int = 2

    @property
    def compliance(self) -> float:
        return 1.0 / self.stiffness

    def force(self, t: float, p: list[float], pd: list[float]) -> tuple[list[float], bool]:
        force = [0.0] * self.n_task
        force[self.axis] = self.stiffness * (p[self.axis] - self.position)
        return force, True


@dataclass
class AppliedForce:
    """A prescribed force the robot exerts on its surroundings, one signal per task axis [N]."""

    signals: tuple[ScalarSignal | None, ...]
    n_task: int = 2

    @property
    def compliance(self) -> float:
        return 0.0

    def force(self, t: float, p: list[float], pd: list[float]) -> tuple[list[float], bool]:
        force = [0.0 if s is None else s.eval(t)[0] for s in self.signals]
        return force, any(f != 0.0 for f in force)


@dataclass
class FreeSpace:
    """No environment: F = 0."""

    n_task: int = 2

    @property
    def compliance(self) -> float:
        return 0.0

    def force(self, t: float, p: list[float], pd: list[float]) -> tuple[list[float], bool]:
        return [0.0] * self.n_task, False


Environment = Wall | AttachedSpring | AppliedForce | FreeSpace
