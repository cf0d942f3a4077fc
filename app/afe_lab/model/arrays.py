"""A pinocchio model read into plain arrays for the compiled loop: joint tree, joint
placements and axes, the tool frame, the coupling q_urdf = G q and gravity."""

from __future__ import annotations

from typing import Any

import numpy as np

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

