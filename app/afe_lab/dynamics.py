"""Compiled rigid-body dynamics of a pinocchio model, for the inner loop.

:func:`robot_arrays` reads a :class:`~afe_lab.robot.RobotModel`'s pinocchio model —
joint tree, joint placements, joint axes, tool frame, coupling, gravity — into plain
arrays; the functions below compute with them inside compiled loops.  They are the
textbook recursive Newton–Euler algorithm and the geometric Jacobian, nothing
per robot; the tests check each against pinocchio at random states (kinematics,
Jacobian, J̇, M, C q̇, g, the Slotine–Li torque).

Conventions.  Joint j rotates about the unit axis a_j of its own frame; its frame sits
at placement (R_pj, t_pj) in its parent's frame, so parent_R_j = R_pj · Rot(a_j, q_j).
Inertial parameters per body are pinocchio's [m, m c, I about the joint frame origin]
(``INERTIAL_PARAMETER_NAMES``); the tool point is the tool frame's origin.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .jit import njit

RobotArrays = tuple[Any, ...]


def robot_arrays(model: Any) -> RobotArrays:
    """The arrays of a RobotModel for the compiled functions (see module docstring)."""
    import pinocchio as pin

    pm = model.model
    nj = pm.njoints - 1
    parent = np.array([pm.parents[j] - 1 for j in range(1, nj + 1)], dtype=np.int64)
    data = pm.createData()
    pin.forwardKinematics(pm, data, pin.neutral(pm))
    axis = np.zeros((nj, 3))
    rp = np.zeros((nj, 3, 3))
    tp = np.zeros((nj, 3))
    for j in range(1, nj + 1):
        s = np.array(data.joints[j].S).reshape(6, -1)[:, 0]
        if np.linalg.norm(s[:3]) > 1e-12 or abs(np.linalg.norm(s[3:]) - 1.0) > 1e-9:
            raise ValueError(f"joint {pm.names[j]!r}: only revolute joints are supported")
        axis[j - 1] = s[3:]
        rp[j - 1] = pm.jointPlacements[j].rotation
        tp[j - 1] = pm.jointPlacements[j].translation
    ancestor = np.zeros((nj, nj), dtype=np.bool_)
    for j in range(nj):
        k = j
        while k >= 0:
            ancestor[j, k] = True
            k = parent[k]
    frame = pm.frames[model.tool_frame_id]
    tool_joint = np.array([frame.parentJoint - 1], dtype=np.int64)
    g = np.array(pm.gravity.linear, dtype=float)
    return (
        parent, axis, rp, tp, ancestor, tool_joint,
        np.array(frame.placement.rotation), np.array(frame.placement.translation),
        np.array(model.task_rows, dtype=np.int64), np.array(model.coupling, dtype=float), g,
    )


@njit
def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: rotation by ``angle`` [rad] about the unit vector ``axis``."""
    x, y, z = axis[0], axis[1], axis[2]
    c, s = math.cos(angle), math.sin(angle)
    v = 1.0 - c
    r = np.empty((3, 3))
    r[0, 0] = c + x * x * v
    r[0, 1] = x * y * v - z * s
    r[0, 2] = x * z * v + y * s
    r[1, 0] = y * x * v + z * s
    r[1, 1] = c + y * y * v
    r[1, 2] = y * z * v - x * s
    r[2, 0] = z * x * v - y * s
    r[2, 1] = z * y * v + x * s
    r[2, 2] = c + z * z * v
    return r


@njit
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit
def relative_rotations(rb: RobotArrays, qu: np.ndarray) -> np.ndarray:
    """parent_R_j(q_j) for every joint (nj × 3 × 3)."""
    axis, rp = rb[1], rb[2]
    nj = axis.shape[0]
    out = np.empty((nj, 3, 3))
    for j in range(nj):
        out[j] = rp[j] @ rotation(axis[j], qu[j])
    return out


@njit
def world_frames(rb: RobotArrays, rrel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(oR_j, o_j): orientation and origin of every joint frame in the world."""
    parent, tp = rb[0], rb[3]
    nj = parent.shape[0]
    o_r = np.empty((nj, 3, 3))
    o_p = np.empty((nj, 3))
    for j in range(nj):
        k = parent[j]
        if k < 0:
            o_r[j] = rrel[j]
            o_p[j] = tp[j]
        else:
            o_r[j] = o_r[k] @ rrel[j]
            o_p[j] = o_p[k] + o_r[k] @ tp[j]
    return o_r, o_p


@njit
def tool_kinematics(
    rb: RobotArrays, qu: np.ndarray, qdu: np.ndarray, with_dot: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(p, J, J̇, R_rel): tool position (m task coordinates), task Jacobian (m × n),
    its time derivative along q̇ (zeros unless ``with_dot``), and the joint rotations."""
    parent, axis, ancestor = rb[0], rb[1], rb[4]
    tj = rb[5][0]
    t_tool = rb[7]
    rows, g = rb[8], rb[9]
    nj = axis.shape[0]
    rrel = relative_rotations(rb, qu)
    o_r, o_p = world_frames(rb, rrel)
    p_world = o_p[tj] + o_r[tj] @ t_tool
    ju = np.zeros((3, nj))
    z = np.empty((nj, 3))
    for k in range(nj):
        z[k] = o_r[k] @ axis[k]
        if ancestor[tj, k]:
            ju[:, k] = cross(z[k], p_world - o_p[k])
    m = rows.shape[0]
    jdu = np.zeros((3, nj))
    if with_dot:
        # world angular velocity ω_k and origin velocity ȯ_k of every joint frame
        omega = np.zeros((nj, 3))
        vel = np.zeros((nj, 3))
        for k in range(nj):
            par = parent[k]
            if par >= 0:
                omega[k] = omega[par]
                vel[k] = vel[par] + cross(omega[par], o_p[k] - o_p[par])
            omega[k] = omega[k] + z[k] * qdu[k]
        p_dot = ju @ qdu
        for k in range(nj):
            if ancestor[tj, k]:
                zdot = cross(omega[k], z[k])
                jdu[:, k] = cross(zdot, p_world - o_p[k]) + cross(z[k], p_dot - vel[k])
    p = np.empty(m)
    for i in range(m):
        p[i] = p_world[rows[i]]
    jac = np.empty((m, g.shape[1]))
    jdot = np.empty((m, g.shape[1]))
    for i in range(m):
        jac[i] = ju[rows[i]] @ g
        jdot[i] = jdu[rows[i]] @ g
    return p, jac, jdot, rrel


@njit
def rnea(
    rb: RobotArrays, rrel: np.ndarray, qd: np.ndarray, qdd: np.ndarray, pi: np.ndarray,
    gravity: np.ndarray,
) -> np.ndarray:
    """Recursive Newton–Euler: M(q) q̈ + C(q, q̇) q̇ + g(q) for the URDF joints.

    Bodies with inertial parameters ``pi`` (10 per body); ``gravity`` the world
    gravity vector [m/s²] (zeros to leave it out).
    """
    parent, axis, tp = rb[0], rb[1], rb[3]
    nj = parent.shape[0]
    w = np.empty((nj, 3))
    dw = np.empty((nj, 3))
    acc = np.empty((nj, 3))
    f = np.empty((nj, 3))
    tq = np.empty((nj, 3))
    for j in range(nj):
        rt = rrel[j].T
        k = parent[j]
        if k < 0:
            w_p = np.zeros(3)
            dw_p = np.zeros(3)
            a_p = -gravity  # base acceleration trick (gravity as a world frame in free fall)
            # gravity is in the world frame = the root's parent frame
            a_lin = rt @ a_p
        else:
            w_p = w[k]
            dw_p = dw[k]
            a_lin = rt @ (acc[k] + cross(dw_p, tp[j]) + cross(w_p, cross(w_p, tp[j])))
        w_in = rt @ w_p
        w[j] = w_in + axis[j] * qd[j]
        dw[j] = rt @ dw_p + axis[j] * qdd[j] + cross(w_in, axis[j] * qd[j])
        acc[j] = a_lin
        b = 10 * j
        mass = pi[b]
        h = pi[b + 1 : b + 4]
        inertia = np.empty((3, 3))
        inertia[0, 0] = pi[b + 4]
        inertia[0, 1] = pi[b + 5]
        inertia[1, 0] = pi[b + 5]
        inertia[1, 1] = pi[b + 6]
        inertia[0, 2] = pi[b + 7]
        inertia[2, 0] = pi[b + 7]
        inertia[1, 2] = pi[b + 8]
        inertia[2, 1] = pi[b + 8]
        inertia[2, 2] = pi[b + 9]
        f[j] = mass * a_lin + cross(dw[j], h) + cross(w[j], cross(w[j], h))
        tq[j] = inertia @ dw[j] + cross(w[j], inertia @ w[j]) + cross(h, a_lin)
    tau = np.empty(nj)
    for j in range(nj - 1, -1, -1):
        tau[j] = axis[j] @ tq[j]
        k = parent[j]
        if k >= 0:
            fr = rrel[j] @ f[j]
            f[k] = f[k] + fr
            tq[k] = tq[k] + rrel[j] @ tq[j] + cross(tp[j], fr)
    return tau


@njit
def slotine_li_torque(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, qdru: np.ndarray, qddru: np.ndarray,
    pi: np.ndarray,
) -> np.ndarray:
    """M q̈_r + C(q, q̇) q̇_r + g for the URDF joints, by polarisation of RNEA.

    C(q, v) w is symmetric bilinear in (v, w) (Christoffel symbols), so with
    u = (q̇ + q̇_r)/2 and w = (q̇ − q̇_r)/2, C(q, q̇) q̇_r = C(q, u) u − C(q, w) w.
    """
    u = 0.5 * (qdu + qdru)
    w = 0.5 * (qdu - qdru)
    zero = np.zeros(qdu.shape[0])
    return rnea(rb, rrel, u, qddru, pi, rb[10]) - rnea(rb, rrel, w, zero, pi, np.zeros(3))


@njit
def mass_matrix_urdf(rb: RobotArrays, rrel: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """M(q) of the URDF joints, column by column from RNEA with unit accelerations."""
    nj = rb[0].shape[0]
    out = np.empty((nj, nj))
    zero = np.zeros(nj)
    g0 = np.zeros(3)
    for j in range(nj):
        e = np.zeros(nj)
        e[j] = 1.0
        out[:, j] = rnea(rb, rrel, zero, e, pi, g0)
    return out


@njit
def actuated(rb: RobotArrays, x_act: np.ndarray) -> np.ndarray:
    """q_urdf = G q (the constant joint coupling)."""
    return rb[9] @ x_act


@njit
def mass_and_bias(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, pi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(M, C q̇ + g) of the actuated joints: Gᵀ M_u G, Gᵀ h_u."""
    g = rb[9]
    mu = mass_matrix_urdf(rb, rrel, pi)
    hu = rnea(rb, rrel, qdu, np.zeros(qdu.shape[0]), pi, rb[10])
    return g.T @ mu @ g, g.T @ hu


@njit
def solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x = b by Cholesky (a symmetric positive definite, small)."""
    n = b.shape[0]
    low = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            if i == j:
                low[i, i] = math.sqrt(s) if s > 0.0 else 1e-300
            else:
                low[i, j] = s / low[j, j]
    y = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= low[i, k] * y[k]
        y[i] = s / low[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= low[k, i] * x[k]
        x[i] = s / low[i, i]
    return x


@njit
def solve_general(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """a x = b by Gaussian elimination with partial pivoting; (x, False) if singular."""
    n = b.shape[0]
    m = np.empty((n, n + 1))
    m[:, :n] = a
    m[:, n] = b
    scale = np.abs(a).max()
    if scale == 0.0:
        return np.zeros(n), False
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(m[r, col]) > abs(m[piv, col]):
                piv = r
        if abs(m[piv, col]) <= 1e-12 * scale:
            return np.zeros(n), False
        if piv != col:
            tmp = m[col].copy()
            m[col] = m[piv]
            m[piv] = tmp
        for r in range(col + 1, n):
            fac = m[r, col] / m[col, col]
            if fac != 0.0:
                m[r, col:] -= fac * m[col, col:]
    x = np.empty(n)
    for r in range(n - 1, -1, -1):
        s = m[r, n]
        for c in range(r + 1, n):
            s -= m[r, c] * x[c]
        x[r] = s / m[r, r]
    return x, True


@njit
def pinv_solve(jac: np.ndarray, b: np.ndarray, damping: float) -> np.ndarray:
    """J† b: exact for a square, regular J; minimum-norm Jᵀ(JJᵀ)⁻¹ b for a wide J;
    damped least squares Jᵀ(JJᵀ + λ²I)⁻¹ b at an exact singularity."""
    m, n = jac.shape
    if m == n:
        x, ok = solve_general(jac, b)
        if ok:
            return x
    jjt = jac @ jac.T
    lam2 = damping * damping if m == n else 0.0
    for i in range(m):
        jjt[i, i] += lam2
    y, ok = solve_general(jjt, b)
    if not ok:
        for i in range(m):
            jjt[i, i] += max(damping * damping, 1e-12)
        y, ok = solve_general(jjt, b)
    return jac.T @ y
