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

The ``*_into`` functions are the step's kernel: they write their results into arrays
the caller passes and take their temporaries from ``scratch`` (:func:`~afe_lab.jit.take`);
they allocate nothing.  The others (:func:`tool_frames`, :func:`tool_kinematics`,
:func:`rnea`, :func:`mass_and_bias`, ...) allocate and return their results, for
tests and code outside the step; they call the same kernels.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .jit import njit, njit_kernel, njit_leaf, take
from .smallmat import copy_into, mm_into, mmt_into, mtm_into, mtv_into, mv_into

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
        np.array([model.identity_coupling], dtype=np.bool_),
    )


@njit_leaf
def relative_rotations_into(rb: RobotArrays, qu: np.ndarray, out: np.ndarray) -> None:
    """out[j] = parent_R_j(q_j) = R_pj · Rot(a_j, q_j) for every joint (nj × 3 × 3)."""
    axis, rp = rb[1], rb[2]
    nj = axis.shape[0]
    for j in range(nj):
        x, y, z = axis[j, 0], axis[j, 1], axis[j, 2]
        c, s = math.cos(qu[j]), math.sin(qu[j])
        v = 1.0 - c
        r00 = c + x * x * v
        r01 = x * y * v - z * s
        r02 = x * z * v + y * s
        r10 = y * x * v + z * s
        r11 = c + y * y * v
        r12 = y * z * v - x * s
        r20 = z * x * v - y * s
        r21 = z * y * v + x * s
        r22 = c + z * z * v
        for i in range(3):
            a0, a1, a2 = rp[j, i, 0], rp[j, i, 1], rp[j, i, 2]
            out[j, i, 0] = a0 * r00 + a1 * r10 + a2 * r20
            out[j, i, 1] = a0 * r01 + a1 * r11 + a2 * r21
            out[j, i, 2] = a0 * r02 + a1 * r12 + a2 * r22


@njit_leaf
def world_frames_into(rb: RobotArrays, rrel: np.ndarray, o_r: np.ndarray,
                      o_p: np.ndarray) -> None:
    """(oR_j, o_j): orientation and origin of every joint frame in the world."""
    parent, tp = rb[0], rb[3]
    nj = parent.shape[0]
    for j in range(nj):
        k = parent[j]
        if k < 0:
            for i in range(3):
                for c in range(3):
                    o_r[j, i, c] = rrel[j, i, c]
                o_p[j, i] = tp[j, i]
        else:
            for i in range(3):
                for c in range(3):
                    o_r[j, i, c] = (o_r[k, i, 0] * rrel[j, 0, c] + o_r[k, i, 1] * rrel[j, 1, c]
                                    + o_r[k, i, 2] * rrel[j, 2, c])
                o_p[j, i] = o_p[k, i] + (o_r[k, i, 0] * tp[j, 0] + o_r[k, i, 1] * tp[j, 1]
                                         + o_r[k, i, 2] * tp[j, 2])


@njit_leaf
def take_frames(rb: RobotArrays, scratch: np.ndarray, used: int) -> tuple:  # type: ignore[type-arg]
    """Room for :func:`tool_frames_into`'s output, from scratch: (frames, used)."""
    nj = rb[1].shape[0]
    n = rb[9].shape[1]
    m = rb[8].shape[0]
    p, used = take(scratch, used, m)
    jac, used = take(scratch, used, m * n)
    rrel, used = take(scratch, used, 9 * nj)
    o_p, used = take(scratch, used, 3 * nj)
    z, used = take(scratch, used, 3 * nj)
    ju, used = take(scratch, used, 3 * nj)
    pw, used = take(scratch, used, 3)
    o_r, used = take(scratch, used, 9 * nj)
    frames = (p, jac.reshape((m, n)), rrel.reshape((nj, 3, 3)), o_p.reshape((nj, 3)),
              z.reshape((nj, 3)), ju.reshape((3, nj)), pw, o_r.reshape((nj, 3, 3)))
    return frames, used


@njit_kernel
def tool_frames_into(rb: RobotArrays, qu: np.ndarray, frames: tuple) -> None:  # type: ignore[type-arg]
    """Everything about the tool that depends on q alone, written into ``frames`` =
    (p, J, R_rel, o_j, z_j, J_world, p_world, oR_j) — task position (m), task Jacobian
    (m × n), joint rotations, joint origins and axes in the world, the 3 × nj world
    Jacobian of the tool point, the tool point and the joint orientations.

    Column k of the world Jacobian is z_k × (p − o_k) for every joint k between the
    root and the tool, zero for the others.
    """
    axis, ancestor = rb[1], rb[4]
    tj = rb[5][0]
    t_tool = rb[7]
    rows, g = rb[8], rb[9]
    p, jac, rrel, o_p, z, ju, pw, o_r = frames
    nj = axis.shape[0]
    n = g.shape[1]
    relative_rotations_into(rb, qu, rrel)
    world_frames_into(rb, rrel, o_r, o_p)
    for i in range(3):
        pw[i] = o_p[tj, i] + o_r[tj, i, 0] * t_tool[0] + o_r[tj, i, 1] * t_tool[1] \
            + o_r[tj, i, 2] * t_tool[2]
    for k in range(nj):
        for i in range(3):
            z[k, i] = o_r[k, i, 0] * axis[k, 0] + o_r[k, i, 1] * axis[k, 1] \
                + o_r[k, i, 2] * axis[k, 2]
        if ancestor[tj, k]:
            dx, dy, dz = pw[0] - o_p[k, 0], pw[1] - o_p[k, 1], pw[2] - o_p[k, 2]
            ju[0, k] = z[k, 1] * dz - z[k, 2] * dy
            ju[1, k] = z[k, 2] * dx - z[k, 0] * dz
            ju[2, k] = z[k, 0] * dy - z[k, 1] * dx
        else:
            ju[0, k] = ju[1, k] = ju[2, k] = 0.0
    m = rows.shape[0]
    for i in range(m):
        r = rows[i]
        p[i] = pw[r]
        for c in range(n):
            jac[i, c] = 0.0
        for k in range(nj):
            if ju[r, k] != 0.0:
                for c in range(n):
                    jac[i, c] += ju[r, k] * g[k, c]


@njit_kernel
def tool_jacobian_dot_into(rb: RobotArrays, frames: tuple, qdu: np.ndarray,  # type: ignore[type-arg]
                           scratch: np.ndarray, jdot: np.ndarray) -> None:
    """J̇(q, q̇) of the task Jacobian (m × n) into ``jdot``, from :func:`tool_frames_into`'s
    output.

    Column k of the world Jacobian changes at (ω_k × z_k) × (p − o_k) + z_k × (ṗ − ȯ_k),
    with ω_k, ȯ_k the angular velocity and origin velocity of joint frame k.
    """
    parent, ancestor = rb[0], rb[4]
    tj = rb[5][0]
    rows, g = rb[8], rb[9]
    o_p, z, ju, pw = frames[3], frames[4], frames[5], frames[6]
    nj = parent.shape[0]
    n = g.shape[1]
    m = rows.shape[0]
    omega, c = take(scratch, 0, 3 * nj)
    vel, c = take(scratch, c, 3 * nj)
    jdu, c = take(scratch, c, 3 * nj)
    omega = omega.reshape((nj, 3))
    vel = vel.reshape((nj, 3))
    jdu = jdu.reshape((3, nj))
    for k in range(nj):
        par = parent[k]
        if par >= 0:
            ox, oy, oz = omega[par, 0], omega[par, 1], omega[par, 2]
            dx, dy, dz = o_p[k, 0] - o_p[par, 0], o_p[k, 1] - o_p[par, 1], \
                o_p[k, 2] - o_p[par, 2]
            vel[k, 0] = vel[par, 0] + oy * dz - oz * dy
            vel[k, 1] = vel[par, 1] + oz * dx - ox * dz
            vel[k, 2] = vel[par, 2] + ox * dy - oy * dx
        else:
            ox = oy = oz = 0.0
            vel[k, 0] = vel[k, 1] = vel[k, 2] = 0.0
        omega[k, 0] = ox + z[k, 0] * qdu[k]
        omega[k, 1] = oy + z[k, 1] * qdu[k]
        omega[k, 2] = oz + z[k, 2] * qdu[k]
    pdx = pdy = pdz = 0.0
    for k in range(nj):
        pdx += ju[0, k] * qdu[k]
        pdy += ju[1, k] * qdu[k]
        pdz += ju[2, k] * qdu[k]
    for k in range(nj):
        if ancestor[tj, k]:
            zx, zy, zz = z[k, 0], z[k, 1], z[k, 2]
            ox, oy, oz = omega[k, 0], omega[k, 1], omega[k, 2]
            ax = oy * zz - oz * zy  # ż_k = ω_k × z_k
            ay = oz * zx - ox * zz
            az = ox * zy - oy * zx
            dx, dy, dz = pw[0] - o_p[k, 0], pw[1] - o_p[k, 1], pw[2] - o_p[k, 2]
            vx, vy, vz = pdx - vel[k, 0], pdy - vel[k, 1], pdz - vel[k, 2]
            jdu[0, k] = (ay * dz - az * dy) + (zy * vz - zz * vy)
            jdu[1, k] = (az * dx - ax * dz) + (zz * vx - zx * vz)
            jdu[2, k] = (ax * dy - ay * dx) + (zx * vy - zy * vx)
        else:
            jdu[0, k] = jdu[1, k] = jdu[2, k] = 0.0
    for i in range(m):
        r = rows[i]
        for cc in range(n):
            jdot[i, cc] = 0.0
        for k in range(nj):
            if jdu[r, k] != 0.0:
                for cc in range(n):
                    jdot[i, cc] += jdu[r, k] * g[k, cc]


@njit
def tool_frames(rb: RobotArrays, qu: np.ndarray) -> tuple:  # type: ignore[type-arg]
    """(p, J, R_rel, o_j, z_j, J_world, p_world, oR_j) at q (see :func:`tool_frames_into`),
    in new arrays."""
    frames, _ = take_frames(rb, np.empty(frames_size(rb)), 0)
    tool_frames_into(rb, qu, frames)
    return frames


@njit_leaf
def frames_size(rb: RobotArrays) -> int:
    """Floats taken by :func:`take_frames`."""
    nj = rb[1].shape[0]
    return rb[8].shape[0] * (1 + rb[9].shape[1]) + 27 * nj + 3


@njit_leaf
def scratch_size(rb: RobotArrays, param_rows: int) -> int:
    """Floats of scratch enough for one evaluation of the closed loop's right-hand side
    (controller, plant, observers) of this robot with ``param_rows`` rows of Slotine–Li
    parameters; generous, the kernels need about a third of it.  :func:`~afe_lab.jit.take`
    raises if it is ever too small."""
    nj = rb[1].shape[0]
    n = rb[9].shape[1]
    m = rb[8].shape[0]
    big = nj + n + m + 3
    return 1024 + 4 * frames_size(rb) + 48 * big * big + 4 * param_rows * (nj + n)


@njit
def tool_jacobian_dot(rb: RobotArrays, frames: tuple, qdu: np.ndarray) -> np.ndarray:  # type: ignore[type-arg]
    """J̇(q, q̇) of the task Jacobian (m × n), in a new array."""
    jdot = np.empty((rb[8].shape[0], rb[9].shape[1]))
    tool_jacobian_dot_into(rb, frames, qdu, np.empty(9 * rb[1].shape[0]), jdot)
    return jdot


@njit
def tool_kinematics(
    rb: RobotArrays, qu: np.ndarray, qdu: np.ndarray, with_dot: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(p, J, J̇, R_rel): tool position (m task coordinates), task Jacobian (m × n), its
    time derivative along q̇ (zeros unless ``with_dot``), and the joint rotations."""
    frames = tool_frames(rb, qu)
    if with_dot:
        jdot = tool_jacobian_dot(rb, frames, qdu)
    else:
        jdot = np.zeros(frames[1].shape)
    return frames[0], frames[1], jdot, frames[2]


@njit_leaf
def to_urdf_into(rb: RobotArrays, x: np.ndarray, out: np.ndarray) -> None:
    """out = q_urdf = G q."""
    if rb[11][0]:
        copy_into(x, out)
    else:
        mv_into(rb[9], x, out)


@njit_leaf
def to_actuated_into(rb: RobotArrays, tau_u: np.ndarray, out: np.ndarray) -> None:
    """out = τ = Gᵀ τ_urdf."""
    if rb[11][0]:
        copy_into(tau_u, out)
    else:
        mtv_into(rb[9], tau_u, out)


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
    parent, axis, tp = rb[0], rb[1], rb[3]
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
    parent, axis, tp = rb[0], rb[1], rb[3]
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


@njit_kernel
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
    ws = ws.reshape((5, nj, 3))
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
    ws = ws.reshape((8, nj, 3))
    for i in range(nj):
        u[i] = 0.5 * (qdu[i] + qdru[i])
        w[i] = 0.5 * (qdu[i] - qdru[i])
    for i in range(nj + 3):
        zero[i] = 0.0
    rnea_motion(rb, rrel, u, qddru, rb[10], ws[0], ws[1], ws[2])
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


@njit_kernel
def mass_matrix_urdf_into(rb: RobotArrays, rrel: np.ndarray, pi: np.ndarray,
                          scratch: np.ndarray, out: np.ndarray) -> None:
    """out = M(q) of the URDF joints, column by column from RNEA with unit accelerations."""
    nj = rb[0].shape[0]
    zero, c = take(scratch, 0, nj + 3)
    e, c = take(scratch, c, nj)
    col, c = take(scratch, c, nj)
    ws, c = take(scratch, c, 15 * nj)
    ws = ws.reshape((5, nj, 3))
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
    nj = rb[0].shape[0]
    out = np.empty((nj, nj))
    mass_matrix_urdf_into(rb, rrel, pi, np.empty(18 * nj + 3), out)
    return out


@njit_kernel
def actuated_mass_into(rb: RobotArrays, rrel: np.ndarray, pi: np.ndarray,
                       scratch: np.ndarray, mass: np.ndarray) -> None:
    """mass = M(q) of the actuated joints, Gᵀ M_u G (M_u itself for G = I)."""
    nj = rb[0].shape[0]
    mu, c = take(scratch, 0, nj * nj)
    mu = mu.reshape((nj, nj))
    mass_matrix_urdf_into(rb, rrel, pi, scratch[c:], mu)
    if rb[11][0]:
        for i in range(nj):
            for j in range(nj):
                mass[i, j] = mu[i, j]
        return
    g = rb[9]
    mg, _ = take(scratch, c, nj * g.shape[1])
    mg = mg.reshape((nj, g.shape[1]))
    mm_into(mu, g, mg)
    mtm_into(g, mg, mass)


@njit_kernel
def mass_and_bias_into(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, pi: np.ndarray, scratch: np.ndarray,
    mass: np.ndarray, bias: np.ndarray,
) -> None:
    """(M, C q̇ + g) of the actuated joints, Gᵀ M_u G and Gᵀ h_u, into mass and bias."""
    nj = rb[0].shape[0]
    hu, c = take(scratch, 0, nj)
    zero, c = take(scratch, c, nj)
    rest = scratch[c:]
    for i in range(nj):
        zero[i] = 0.0
    actuated_mass_into(rb, rrel, pi, rest, mass)
    rnea_into(rb, rrel, qdu, zero, pi, rb[10], rest, hu)
    to_actuated_into(rb, hu, bias)


@njit
def mass_and_bias(
    rb: RobotArrays, rrel: np.ndarray, qdu: np.ndarray, pi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`mass_and_bias_into`, in new arrays."""
    n = rb[9].shape[1]
    nj = rb[0].shape[0]
    mass = np.empty((n, n))
    bias = np.empty(n)
    mass_and_bias_into(rb, rrel, qdu, pi, np.empty(nj * nj + 20 * nj + 3 + nj * n), mass, bias)
    return mass, bias


@njit_leaf
def solve_spd_into(a: np.ndarray, b: np.ndarray, scratch: np.ndarray, x: np.ndarray) -> None:
    """x = a⁻¹ b by Cholesky (a symmetric positive definite, small; x must not alias b)."""
    n = b.shape[0]
    low, c = take(scratch, 0, n * n)
    low = low.reshape((n, n))
    y, c = take(scratch, c, n)
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            if i == j:
                low[i, i] = math.sqrt(s) if s > 0.0 else 1e-300
            else:
                low[i, j] = s / low[j, j]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= low[i, k] * y[k]
        y[i] = s / low[i, i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= low[k, i] * x[k]
        x[i] = s / low[i, i]


@njit
def solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x = b by Cholesky, in a new array."""
    n = b.shape[0]
    x = np.empty(n)
    solve_spd_into(a, b, np.empty(n * n + n), x)
    return x


@njit_leaf
def solve_general_into(a: np.ndarray, b: np.ndarray, scratch: np.ndarray,
                       x: np.ndarray) -> bool:
    """x = a⁻¹ b by Gaussian elimination with partial pivoting; False (x = 0) if a is
    singular.  x must not alias b."""
    n = b.shape[0]
    aug, _ = take(scratch, 0, n * (n + 1))
    aug = aug.reshape((n, n + 1))
    scale = 0.0
    for r in range(n):
        for c in range(n):
            aug[r, c] = a[r, c]
            if abs(a[r, c]) > scale:
                scale = abs(a[r, c])
        aug[r, n] = b[r]
    if scale == 0.0:
        for r in range(n):
            x[r] = 0.0
        return False
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(aug[r, col]) > abs(aug[piv, col]):
                piv = r
        if abs(aug[piv, col]) <= 1e-12 * scale:
            for r in range(n):
                x[r] = 0.0
            return False
        if piv != col:
            for c in range(n + 1):
                tmp = aug[col, c]
                aug[col, c] = aug[piv, c]
                aug[piv, c] = tmp
        for r in range(col + 1, n):
            fac = aug[r, col] / aug[col, col]
            if fac != 0.0:
                for c in range(col, n + 1):
                    aug[r, c] -= fac * aug[col, c]
    for r in range(n - 1, -1, -1):
        s = aug[r, n]
        for c in range(r + 1, n):
            s -= aug[r, c] * x[c]
        x[r] = s / aug[r, r]
    return True


@njit
def solve_general(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """a x = b by Gaussian elimination, in a new array; (x, False) if singular."""
    n = b.shape[0]
    x = np.empty(n)
    ok = solve_general_into(a, b, np.empty(n * (n + 1)), x)
    return x, ok


@njit_kernel
def pinv_solve_into(jac: np.ndarray, b: np.ndarray, damping: float, scratch: np.ndarray,
                    x: np.ndarray) -> None:
    """x = J† b: exact for a square, regular J; minimum-norm Jᵀ(JJᵀ)⁻¹ b for a wide J;
    damped least squares Jᵀ(JJᵀ + λ²I)⁻¹ b at an exact singularity.  x must not alias b."""
    m, n = jac.shape
    if m == n and solve_general_into(jac, b, scratch, x):
        return
    jjt, c = take(scratch, 0, m * m)
    jjt = jjt.reshape((m, m))
    y, c = take(scratch, c, m)
    rest = scratch[c:]
    mmt_into(jac, jac, jjt)
    lam2 = damping * damping if m == n else 0.0
    for i in range(m):
        jjt[i, i] += lam2
    if not solve_general_into(jjt, b, rest, y):
        for i in range(m):
            jjt[i, i] += max(damping * damping, 1e-12)
        solve_general_into(jjt, b, rest, y)
    mtv_into(jac, y, x)


@njit
def pinv_solve(jac: np.ndarray, b: np.ndarray, damping: float) -> np.ndarray:
    """:func:`pinv_solve_into`, in a new array."""
    m, n = jac.shape
    x = np.empty(n)
    pinv_solve_into(jac, b, damping, np.empty(m * m + m + max(m, n) * (max(m, n) + 1)), x)
    return x
