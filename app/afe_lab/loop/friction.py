"""Joint friction B(q̇) of eqs. (1), (2), (5) and (36): viscous + Coulomb, per joint,

    B_i(q̇) = B_v,i q̇_i + B_c,i sgn(q̇_i),   sgn(0) = 0,

linear in its coefficients, so it enters the regressor Y of (5) as two columns per joint
— [0 … q̇_i … 0]ᵀ (viscous) and [0 … sgn(q̇_i) … 0]ᵀ (Coulomb) — at the measured q̇.
No smoothing: the sign is exact, and a joint at rest has no Coulomb friction (the same
convention as the contact friction of :mod:`.environment`).

The form is shared: the plant (:mod:`.plant`) evaluates it with the true coefficients,
the controller (:mod:`.controller`) with its known or adapted ones.
"""

from __future__ import annotations

from ..model.jit import njit_leaf

#: The kinds of friction coefficient, in the order of their regressor columns.
FRICTION_VISCOUS = 0
FRICTION_COULOMB = 1
FRICTION_KINDS = ("viscous", "coulomb")


@njit_leaf
def sign_of(v: float) -> float:
    """sgn(v) with sgn(0) = 0."""
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit_leaf
def friction_regressor(kind: int, qd: float) -> float:
    """The entry of B's regressor column of one coefficient at the joint velocity q̇_i
    [rad/s]: q̇_i (viscous) or sgn(q̇_i) (Coulomb)."""
    return qd if kind == FRICTION_VISCOUS else sign_of(qd)


@njit_leaf
def joint_friction(viscous: float, coulomb: float, qd: float) -> float:
    """B_i(q̇) = B_v,i q̇_i + B_c,i sgn(q̇_i) [N·m]."""
    return viscous * qd + coulomb * sign_of(qd)
