"""Forward kinematics of the tool: joint frames, the task position p(q), the task Jacobian
J(q) = ∂p/∂q and its time derivative J̇(q, q̇), from a pinocchio model's arrays
(:mod:`.arrays`), in compiled loops.

Conventions.  Joint j rotates about the unit axis a_j of its own frame; its frame sits
at placement (R_pj, t_pj) in its parent's frame, so parent_R_j = R_pj · Rot(a_j, q_j).
The tool point is the tool frame's origin.  Coupled robots (more URDF joints than
actuators, q_urdf = G q) map through :func:`to_urdf_into` and :func:`to_actuated_into`.

The ``*_into`` functions are the step's kernel (they allocate nothing; temporaries come
from ``scratch``); :func:`tool_frames`, :func:`tool_jacobian_dot` and
:func:`tool_kinematics` allocate their results, for tests and code outside the step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .arrays import RobotArrays
from .jit import c_view, njit, njit_kernel, njit_leaf, take
from .smallmat import copy_into, mtv_into, mv_into


class ToolFrames(NamedTuple):
    """Everything about the tool that depends on q alone (:func:`tool_frames_into`)."""

    p: np.ndarray
    """(m,) [m]: the task position p(q)."""
    jacobian: np.ndarray
    """(m, n): the task Jacobian J(q) = ∂p/∂q."""
    rotations: np.ndarray
    """(nj, 3, 3): parent_R_j(q_j) of every joint."""
    origins: np.ndarray
    """(nj, 3) [m]: the joint frames' origins in the world."""
    axes: np.ndarray
    """(nj, 3): the joint axes z_j in the world."""
    jacobian_world: np.ndarray
    """(3, nj): the world Jacobian of the tool point over the URDF joints."""
    tool_world: np.ndarray
    """(3,) [m]: the tool point in the world."""
    orientations: np.ndarray
    """(nj, 3, 3): the joint frames' orientations in the world."""


@njit_leaf
def relative_rotations_into(rb: RobotArrays, qu: np.ndarray, out: np.ndarray) -> None:
    """out[j] = parent_R_j(q_j) = R_pj · Rot(a_j, q_j) for every joint (nj × 3 × 3)."""
    axis, rp = rb.axis, rb.placement_rotation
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
    parent, tp = rb.parent, rb.placement_translation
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
def take_frames(rb: RobotArrays, scratch: np.ndarray, used: int) -> tuple[ToolFrames, int]:
    """Room for :func:`tool_frames_into`'s output, from scratch: (frames, used)."""
    nj = rb.n_joints
    n = rb.n
    m = rb.m
    p, used = take(scratch, used, m)
    jac, used = take(scratch, used, m * n)
    rrel, used = take(scratch, used, 9 * nj)
    o_p, used = take(scratch, used, 3 * nj)
    z, used = take(scratch, used, 3 * nj)
    ju, used = take(scratch, used, 3 * nj)
    pw, used = take(scratch, used, 3)
    o_r, used = take(scratch, used, 9 * nj)
    frames = ToolFrames(p, c_view(jac, (m, n)), c_view(rrel, (nj, 3, 3)), c_view(o_p, (nj, 3)),
                        c_view(z, (nj, 3)), c_view(ju, (3, nj)), pw, c_view(o_r, (nj, 3, 3)))
    return frames, used


@njit_kernel
def tool_frames_into(rb: RobotArrays, qu: np.ndarray, frames: ToolFrames) -> None:
    """Everything about the tool that depends on the URDF joint angles ``qu`` alone,
    written into ``frames`` (:class:`ToolFrames`).

    Column k of the world Jacobian is z_k × (p − o_k) for every joint k between the
    root and the tool, zero for the others.
    """
    axis, ancestor = rb.axis, rb.ancestor
    tj = rb.tool_joint
    t_tool = rb.tool_translation
    rows, g = rb.task_rows, rb.coupling
    p, jac, rrel, o_p = frames.p, frames.jacobian, frames.rotations, frames.origins
    z, ju, pw, o_r = frames.axes, frames.jacobian_world, frames.tool_world, frames.orientations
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
def tool_jacobian_dot_into(rb: RobotArrays, frames: ToolFrames, qdu: np.ndarray,
                           scratch: np.ndarray, jdot: np.ndarray) -> None:
    """J̇(q, q̇) of the task Jacobian (m × n) into ``jdot``, from :func:`tool_frames_into`'s
    output.

    Column k of the world Jacobian changes at (ω_k × z_k) × (p − o_k) + z_k × (ṗ − ȯ_k),
    with ω_k, ȯ_k the angular velocity and origin velocity of joint frame k.
    """
    parent, ancestor = rb.parent, rb.ancestor
    tj = rb.tool_joint
    rows, g = rb.task_rows, rb.coupling
    o_p, z, ju, pw = frames.origins, frames.axes, frames.jacobian_world, frames.tool_world
    nj = parent.shape[0]
    n = g.shape[1]
    m = rows.shape[0]
    omega, c = take(scratch, 0, 3 * nj)
    vel, c = take(scratch, c, 3 * nj)
    jdu, c = take(scratch, c, 3 * nj)
    omega = c_view(omega, (nj, 3))
    vel = c_view(vel, (nj, 3))
    jdu = c_view(jdu, (3, nj))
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
def tool_frames(rb: RobotArrays, qu: np.ndarray) -> ToolFrames:
    """:class:`ToolFrames` at the URDF joint angles ``qu``, in new arrays.

    Each array is its own allocation: :func:`take_frames` (compiled without reference
    counting) may hand out views of a scratch array only to code that counts no
    references either; views it returned here would be released with the scratch."""
    nj = rb.n_joints
    frames = ToolFrames(np.empty(rb.m), np.empty((rb.m, rb.n)), np.empty((nj, 3, 3)),
                        np.empty((nj, 3)), np.empty((nj, 3)), np.empty((3, nj)), np.empty(3),
                        np.empty((nj, 3, 3)))
    tool_frames_into(rb, qu, frames)
    return frames


@njit_leaf
def frames_size(rb: RobotArrays) -> int:
    """Floats taken by :func:`take_frames`."""
    nj = rb.n_joints
    return rb.m * (1 + rb.n) + 27 * nj + 3


@njit
def tool_jacobian_dot(rb: RobotArrays, frames: ToolFrames, qdu: np.ndarray) -> np.ndarray:
    """J̇(q, q̇) of the task Jacobian (m × n), in a new array."""
    jdot = np.empty((rb.m, rb.n))
    tool_jacobian_dot_into(rb, frames, qdu, np.empty(9 * rb.n_joints), jdot)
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
        jdot = np.zeros(frames.jacobian.shape)
    return frames.p, frames.jacobian, jdot, frames.rotations


@njit_leaf
def to_urdf_into(rb: RobotArrays, x: np.ndarray, out: np.ndarray) -> None:
    """out = q_urdf = G q."""
    if rb.identity_coupling:
        copy_into(x, out)
    else:
        mv_into(rb.coupling, x, out)


@njit_leaf
def to_actuated_into(rb: RobotArrays, tau_u: np.ndarray, out: np.ndarray) -> None:
    """out = τ = Gᵀ τ_urdf."""
    if rb.identity_coupling:
        copy_into(tau_u, out)
    else:
        mtv_into(rb.coupling, tau_u, out)

