"""The recursive Newton–Euler algorithm (RNEA) in compiled loops: joint torques, the
mass matrix M(q), the bias C(q, q̇) q̇ + g(q) and the Slotine–Li torques
M q̈_r + C(q, q̇) q̇_r + g of eq. (5), from a pinocchio model's arrays (:mod:`.arrays`).
Nothing per robot; the tests check each against pinocchio at random states.

Inertial parameters per body are pinocchio's [m, m c, I about the joint frame origin]
(``INERTIAL_PARAMETER_NAMES`` of :mod:`.robot`).

The ``*_into`` functions are the step's kernel (they allocate nothing; temporaries come
from ``scratch``); the others allocate their results, for tests and code outside the step.
"""

from __future__ import annotations

import numpy as np

from .arrays import RobotArrays
from .jit import c_view, njit, njit_kernel, njit_leaf, take
from .kinematics import to_actuated_into
from .smallmat import mm_into, mtm_into


@njit_leaf
def rnea_motion(
    rb: RobotArrays, rrel: np.ndarray, qd: np.ndarray, qdd: np.ndarray, gravity: np.ndarray,
    w: np.ndarray, dw: np.ndarray, acc: np.ndarray,
) -> None:
    """The forward pass of Newton–Euler: writes (ω_j, ω̇_j, a_j) of every body, in its
    own frame, into w, dw, acc (nj × 3 each).

    ``gravity`` [m/s²] enters as an upward acceleration of the base (zeros: none).  The
    pass does not depend on the inertial parameters, so one pass serves any number of
    parameter sets (:func:`rnea_forces`).
    """
    parent, axis, tp = rb.parent, rb.axis, rb.placement_translation
    nj = parent.shape[0]
    for j in range(nj):
        k = parent[j]
        if k < 0:
            wx = wy = wz = 0.0
            dwx = dwy = dwz = 0.0
            ax, ay, az = -gravity[0], -gravity[1], -gravity[2]
        else:
            wx, wy, wz = w[k, 0], w[k, 1], w[k, 2]
            dwx, dwy, dwz = dw[k, 0], dw[k, 1], dw[k, 2]
            tx, ty, tz = tp[j, 0], tp[j, 1], tp[j, 2]
            # a_k + dω_k × t + ω_k × (ω_k × t)
            cx, cy, cz = wy * tz - wz * ty, wz * tx - wx * tz, wx * ty - wy * tx
            ax = acc[k, 0] + (dwy * tz - dwz * ty) + (wy * cz - wz * cy)
            ay = acc[k, 1] + (dwz * tx - dwx * tz) + (wz * cx - wx * cz)
            az = acc[k, 2] + (dwx * ty - dwy * tx) + (wx * cy - wy * cx)
        r = rrel[j]
        # express in frame j: Rᵀ v
        acc[j, 0] = r[0, 0] * ax + r[1, 0] * ay + r[2, 0] * az
        acc[j, 1] = r[0, 1] * ax + r[1, 1] * ay + r[2, 1] * az
        acc[j, 2] = r[0, 2] * ax + r[1, 2] * ay + r[2, 2] * az
        wix = r[0, 0] * wx + r[1, 0] * wy + r[2, 0] * wz
        wiy = r[0, 1] * wx + r[1, 1] * wy + r[2, 1] * wz
        wiz = r[0, 2] * wx + r[1, 2] * wy + r[2, 2] * wz
        sx, sy, sz = axis[j, 0] * qd[j], axis[j, 1] * qd[j], axis[j, 2] * qd[j]
        w[j, 0], w[j, 1], w[j, 2] = wix + sx, wiy + sy, wiz + sz
        dw[j, 0] = (r[0, 0] * dwx + r[1, 0] * dwy + r[2, 0] * dwz) + axis[j, 0] * qdd[j] \
            + (wiy * sz - wiz * sy)
        dw[j, 1] = (r[0, 1] * dwx + r[1, 1] * dwy + r[2, 1] * dwz) + axis[j, 1] * qdd[j] \
            + (wiz * sx - wix * sz)
        dw[j, 2] = (r[0, 2] * dwx + r[1, 2] * dwy + r[2, 2] * dwz) + axis[j, 2] * qdd[j] \
            + (wix * sy - wiy * sx)


@njit_leaf
def rnea_forces(
    rb: RobotArrays, rrel: np.ndarray, w: np.ndarray, dw: np.ndarray, acc: np.ndarray,
    pi: np.ndarray, f: np.ndarray, tq: np.ndarray, tau: np.ndarray, sign: float,
) -> None:
    """The backward pass of Newton–Euler: adds ``sign`` × the joint torques for the
    inertial parameters ``pi`` to ``tau``; f, tq (nj × 3) are scratch space."""
    parent, axis, tp = rb.parent, rb.axis, rb.placement_translation
    nj = parent.shape[0]
    for j in range(nj):
        ox, oy, oz = w[j, 0], w[j, 1], w[j, 2]
        ex, ey, ez = dw[j, 0], dw[j, 1], dw[j, 2]
        alx, aly, alz = acc[j, 0], acc[j, 1], acc[j, 2]
        b = 10 * j
        mass = pi[b]
        hx, hy, hz = pi[b + 1], pi[b + 2], pi[b + 3]
        ixx, ixy, iyy, ixz, iyz, izz = pi[b + 4], pi[b + 5], pi[b + 6], pi[b + 7], pi[b + 8], \
            pi[b + 9]
        # f = m a + dω × h + ω × (ω × h)
        cx, cy, cz = oy * hz - oz * hy, oz * hx - ox * hz, ox * hy - oy * hx
        f[j, 0] = mass * alx + (ey * hz - ez * hy) + (oy * cz - oz * cy)
        f[j, 1] = mass * aly + (ez * hx - ex * hz) + (oz * cx - ox * cz)
        f[j, 2] = mass * alz + (ex * hy - ey * hx) + (ox * cy - oy * cx)
        # n = I dω + ω × (I ω) + h × a
        iwx = ixx * ox + ixy * oy + ixz * oz
        iwy = ixy * ox + iyy * oy + iyz * oz
        iwz = ixz * ox + iyz * oy + izz * oz
        tq[j, 0] = (ixx * ex + ixy * ey + ixz * ez) + (oy * iwz - oz * iwy) + (hy * alz - hz * aly)
        tq[j, 1] = (ixy * ex + iyy * ey + iyz * ez) + (oz * iwx - ox * iwz) + (hz * alx - hx * alz)
        tq[j, 2] = (ixz * ex + iyz * ey + izz * ez) + (ox * iwy - oy * iwx) + (hx * aly - hy * alx)
    for j in range(nj - 1, -1, -1):
        tau[j] += sign * (axis[j, 0] * tq[j, 0] + axis[j, 1] * tq[j, 1] + axis[j, 2] * tq[j, 2])
        k = parent[j]
        if k >= 0:
            r = rrel[j]
            frx = r[0, 0] * f[j, 0] + r[0, 1] * f[j, 1] + r[0, 2] * f[j, 2]
            fry = r[1, 0] * f[j, 0] + r[1, 1] * f[j, 1] + r[1, 2] * f[j, 2]
            frz = r[2, 0] * f[j, 0] + r[2, 1] * f[j, 1] + r[2, 2] * f[j, 2]
            nrx = r[0, 0] * tq[j, 0] + r[0, 1] * tq[j, 1] + r[0, 2] * tq[j, 2]
            nry = r[1, 0] * tq[j, 0] + r[1, 1] * tq[j, 1] + r[1, 2] * tq[j, 2]
            nrz = r[2, 0] * tq[j, 0] + r[2, 1] * tq[j, 1] + r[2, 2] * tq[j, 2]
            tx, ty, tz = tp[j, 0], tp[j, 1], tp[j, 2]
            f[k, 0] += frx
            f[k, 1] += fry
            f[k, 2] += frz
            tq[k, 0] += nrx + (ty * frz - tz * fry)
            tq[k, 1] += nry + (tz * frx - tx * frz)
            tq[k, 2] += nrz + (tx * fry - ty * frx)


@njit_leaf
def rnea_into(
    rb: RobotArrays, rrel: np.ndarray, qd: np.ndarray, qdd: np.ndarray, pi: np.ndarray,
    gravity: np.ndarray, scratch: np.ndarray, tau: np.ndarray,
) -> None:
    """Recursive Newton–Euler: tau = M(q) q̈ + C(q, q̇) q̇ + g(q) for the URDF joints.

    Bodies with inertial parameters ``pi`` (10 per body, about the joint frame);
    ``gravity`` the world gravity vector [m/s²] (zeros to leave it out).
    """
    nj = qd.shape[0]
    ws, _ = take(scratch, 0, 15 * nj)
    ws = c_view(ws, (5, nj, 3))
    for j in range(nj):
        tau[j] = 0.0
    rnea_motion(rb, rrel, qd, qdd, gravity, ws[0], ws[1], ws[2])
    rnea_forces(rb, rrel, ws[0], ws[1], ws[2], pi, ws[3], ws[4], tau, 1.0)


@njit
def rnea(
    rb: RobotArrays, rrel: np.ndarray, qd: np.ndarray, qdd: np.ndarray, pi: np.ndarray,
    gravity: np.ndarray,
) -> np.ndarray:
    """:func:`rnea_into`, in a new array."""
    tau = np.empty(qd.shape[0])
    rnea_into(rb, rrel, qd, qdd, pi, gravity, np.empty(15 * qd.shape[0]), tau)
    return tau


@njit_kernel
def slotine_li_torques_into(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, qdru: np.ndarray, qddru: np.ndarray,
    pis: np.ndarray, scratch: np.ndarray, out: np.ndarray,
) -> None:
    """out[c] = M q̈_r + C(q, q̇) q̇_r + g for each row c of ``pis`` (rows × URDF joints).

    By polarisation of RNEA: C(q, v) w is symmetric bilinear in (v, w) (the Christoffel
    symbols Γ_ijk are symmetric in j, k), so with u = (q̇ + q̇_r)/2, w = (q̇ − q̇_r)/2,
    C(q, q̇) q̇_r = C(q, u) u − C(q, w) w, and
    M q̈_r + C(q, q̇) q̇_r + g = RNEA(q, u, q̈_r; g) − RNEA(q, w, 0; no gravity).
    The two forward passes are shared by all parameter columns (the torque is linear
    in the inertial parameters).
    """
    nj = qdu.shape[0]
    u, c = take(scratch, 0, nj)
    w, c = take(scratch, c, nj)
    zero, c = take(scratch, c, nj + 3)
    ws, c = take(scratch, c, 24 * nj)
    ws = c_view(ws, (8, nj, 3))
    for i in range(nj):
        u[i] = 0.5 * (qdu[i] + qdru[i])
        w[i] = 0.5 * (qdu[i] - qdru[i])
    for i in range(nj + 3):
        zero[i] = 0.0
    rnea_motion(rb, rrel, u, qddru, rb.gravity, ws[0], ws[1], ws[2])
    rnea_motion(rb, rrel, w, zero[:nj], zero[nj:], ws[3], ws[4], ws[5])
    k = pis.shape[0]
    for r in range(k):
        row = out[r]
        for i in range(nj):
            row[i] = 0.0
        rnea_forces(rb, rrel, ws[0], ws[1], ws[2], pis[r], ws[6], ws[7], row, 1.0)
        rnea_forces(rb, rrel, ws[3], ws[4], ws[5], pis[r], ws[6], ws[7], row, -1.0)


@njit_leaf
def slotine_li_scratch(nj: int) -> int:
    """Floats of scratch :func:`slotine_li_torques_into` takes."""
    return 27 * nj + 3


@njit
def slotine_li_torques(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, qdru: np.ndarray, qddru: np.ndarray,
    pis: np.ndarray,
) -> np.ndarray:
    """:func:`slotine_li_torques_into`, in a new array."""
    out = np.empty((pis.shape[0], qdu.shape[0]))
    slotine_li_torques_into(rb, rrel, qdu, qdru, qddru, pis,
                            np.empty(slotine_li_scratch(qdu.shape[0])), out)
    return out


@njit
def slotine_li_torque(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, qdru: np.ndarray, qddru: np.ndarray,
    pi: np.ndarray,
) -> np.ndarray:
    """M q̈_r + C(q, q̇) q̇_r + g for one parameter vector (see :func:`slotine_li_torques`)."""
    return slotine_li_torques(rb, rrel, qdu, qdru, qddru, pi.reshape(1, -1))[0]


@njit_leaf
def mass_matrix_urdf_into(rb: RobotArrays, rrel: np.ndarray, pi: np.ndarray,
                          scratch: np.ndarray, out: np.ndarray) -> None:
    """out = M(q) of the URDF joints, column by column from RNEA with unit accelerations."""
    nj = rb.n_joints
    zero, c = take(scratch, 0, nj + 3)
    e, c = take(scratch, c, nj)
    col, c = take(scratch, c, nj)
    ws, c = take(scratch, c, 15 * nj)
    ws = c_view(ws, (5, nj, 3))
    for i in range(nj + 3):
        zero[i] = 0.0
    for j in range(nj):
        for i in range(nj):
            e[i] = 0.0
            col[i] = 0.0
        e[j] = 1.0
        rnea_motion(rb, rrel, zero[:nj], e, zero[nj:], ws[0], ws[1], ws[2])
        rnea_forces(rb, rrel, ws[0], ws[1], ws[2], pi, ws[3], ws[4], col, 1.0)
        for i in range(nj):
            out[i, j] = col[i]


@njit
def mass_matrix_urdf(rb: RobotArrays, rrel: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """:func:`mass_matrix_urdf_into`, in a new array."""
    nj = rb.n_joints
    out = np.empty((nj, nj))
    mass_matrix_urdf_into(rb, rrel, pi, np.empty(18 * nj + 3), out)
    return out


@njit_leaf
def actuated_mass_into(rb: RobotArrays, rrel: np.ndarray, pi: np.ndarray,
                       scratch: np.ndarray, mass: np.ndarray) -> None:
    """mass = M(q) of the actuated joints, Gᵀ M_u G (M_u itself for G = I)."""
    nj = rb.n_joints
    mu, c = take(scratch, 0, nj * nj)
    mu = c_view(mu, (nj, nj))
    mass_matrix_urdf_into(rb, rrel, pi, scratch[c:], mu)
    if rb.identity_coupling:
        for i in range(nj):
            for j in range(nj):
                mass[i, j] = mu[i, j]
        return
    g = rb.coupling
    mg, _ = take(scratch, c, nj * g.shape[1])
    mg = c_view(mg, (nj, g.shape[1]))
    mm_into(mu, g, mg)
    mtm_into(g, mg, mass)


@njit_leaf
def mass_and_bias_into(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, pi: np.ndarray, scratch: np.ndarray,
    mass: np.ndarray, bias: np.ndarray,
) -> None:
    """(M, C q̇ + g) of the actuated joints, Gᵀ M_u G and Gᵀ h_u, into mass and bias."""
    nj = rb.n_joints
    hu, c = take(scratch, 0, nj)
    zero, c = take(scratch, c, nj)
    rest = scratch[c:]
    for i in range(nj):
        zero[i] = 0.0
    actuated_mass_into(rb, rrel, pi, rest, mass)
    rnea_into(rb, rrel, qdu, zero, pi, rb.gravity, rest, hu)
    to_actuated_into(rb, hu, bias)


@njit
def mass_and_bias(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, pi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mass_and_bias_into`, in new arrays."""
    n = rb.n
    nj = rb.n_joints
    mass = np.empty((n, n))
    bias = np.empty(n)
    mass_and_bias_into(rb, rrel, qdu, pi, np.empty(nj * nj + 20 * nj + 3 + nj * n), mass, bias)
    return mass, bias

