"""A pinocchio model read into named arrays for the compiled loop: the joint tree, joint
placements and axes, the tool frame, the coupling q_urdf = G q and gravity.

:class:`RobotArrays` is a NamedTuple: numba compiles it as a tuple (a field is read by
a constant index, as fast as an index), and the code reads ``rb.coupling`` instead.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np


class RobotArrays(NamedTuple):
    """The robot for the compiled functions: ``n_joints`` URDF joints (all revolute, one
    degree of freedom each), ``n`` actuated joints, ``m`` task coordinates.

    Joint j rotates about its unit ``axis[j]`` (in its own frame); its frame sits at
    ``placement_rotation[j]``, ``placement_translation[j]`` in its parent's frame.
    """

    n_joints: int
    """URDF joints nj."""
    n: int
    """Actuated joints (columns of the coupling G)."""
    m: int
    """Task coordinates (rows of the task Jacobian)."""
    parent: np.ndarray
    """(nj,) int: the parent joint of each joint, −1 for a joint on the base."""
    axis: np.ndarray
    """(nj, 3): the unit axis of each joint in its own frame."""
    placement_rotation: np.ndarray
    """(nj, 3, 3): R_pj, the joint frame's orientation in its parent's frame at q = 0."""
    placement_translation: np.ndarray
    """(nj, 3): t_pj [m], the joint frame's origin in its parent's frame."""
    ancestor: np.ndarray
    """(nj, nj) bool: ``ancestor[j, k]`` when joint k moves joint j (k = j included)."""
    tool_joint: int
    """The joint whose frame carries the tool frame."""
    tool_rotation: np.ndarray
    """(3, 3): the tool frame's orientation in that joint's frame."""
    tool_translation: np.ndarray
    """(3,) [m]: the tool point in that joint's frame."""
    task_rows: np.ndarray
    """(m,) int: the world axis (0 x, 1 y, 2 z) of each task coordinate."""
    coupling: np.ndarray
    """(nj, n): G, with q_urdf = G q."""
    gravity: np.ndarray
    """(3,) [m/s²]: the world's gravity vector."""
    identity_coupling: bool
    """G = I: the URDF joints are the actuated joints."""


def robot_arrays(model: Any) -> RobotArrays:
    """The :class:`RobotArrays` of a :class:`~afe_lab.model.robot.RobotModel`."""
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
    coupling = np.array(model.coupling, dtype=float)
    return RobotArrays(
        n_joints=int(nj), n=int(coupling.shape[1]), m=len(model.task_rows),
        parent=parent, axis=axis, placement_rotation=rp, placement_translation=tp,
        ancestor=ancestor, tool_joint=int(frame.parentJoint - 1),
        tool_rotation=np.array(frame.placement.rotation),
        tool_translation=np.array(frame.placement.translation),
        task_rows=np.array(model.task_rows, dtype=np.int64), coupling=coupling,
        gravity=np.array(pm.gravity.linear, dtype=float),
        identity_coupling=bool(model.identity_coupling),
    )
