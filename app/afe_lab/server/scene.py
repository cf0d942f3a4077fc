"""The 3D scene of one view: the robot from its URDF, the wall, force arrows, trails,
and a camera that frames the workspace.

The robot's geometry comes from viser's URDF helper (``viser.extras.ViserUrdf``, URDF
primitives, no mesh files).  Posing it with ``ViserUrdf.update_cfg`` costs 1.4 ms
(SCARA) to 3 ms (PHANToM) per call here, mostly yourdfpy's scene graph; 30 clients at
30 Hz would need a core for that alone.  :class:`UrdfPoser` poses the same frames from
the joint origins and axes directly: a revolute joint only turns its child frame, so a
frame update is one quaternion product (about 20 µs for the whole arm).  The URDF
joint angles are ``coupling @ q`` (the PHANToM's five URDF joints are driven by two).
"""

from __future__ import annotations

import contextlib
import math
import threading
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..colours import ESTIMATE, REAL, REFERENCE, rgb
from ._viser_compat import assign, set_orientation, urdf_joint_frames
from .session import Frame

CAMERA_ZOOM = 0.7  # camera distance relative to the robot's [view]
WALL_FREE = (120, 150, 200)
WALL_CONTACT = (235, 95, 55)
#: the arrows at the tool, in this order: real F, F̂, F_d (:mod:`afe_lab.colours`)
ARROW_COLOURS = np.array([rgb(REAL), rgb(ESTIMATE), rgb(REFERENCE)], dtype=np.uint8)
_AXES = {"x": 0, "y": 1, "z": 2}
_urdf_lock = threading.Lock()  # yourdfpy/trimesh scene graphs are not thread-safe to build


def _quat_mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Hamilton product of two (w, x, y, z) quaternions, in plain floats (a numpy version
    costs ~10× more for four numbers)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def _quat_from_matrix(r: np.ndarray) -> np.ndarray:
    from viser import transforms as tf

    return np.asarray(tf.SO3.from_matrix(r).wxyz, dtype=float)


_parsed: dict[str, Any] = {}


def parsed_urdf(path: Any) -> Any:
    """One parsed yourdfpy URDF per file, shared by every view (parsing and building the
    trimesh scene takes 0.1–0.2 s; 30 students connecting at once would stall the lab).
    Sharing is safe because :class:`UrdfPoser` never calls ``update_cfg`` on it (the
    fallback path, for another viser version, parses a private copy)."""
    import yourdfpy

    key = str(path)
    if key not in _parsed:
        _parsed[key] = yourdfpy.URDF.load(
            key, build_scene_graph=True, load_meshes=True, build_collision_scene_graph=False,
            load_collision_meshes=False,
            filename_handler=partial(yourdfpy.filename_handler_magic, dir=Path(key).parent))
    return _parsed[key]


class UrdfPoser:
    """Poses a :class:`viser.extras.ViserUrdf` from joint angles without yourdfpy.

    Falls back to ``update_cfg`` if the helper's frame list is not what it expects
    (:func:`~._viser_compat.urdf_joint_frames`, another viser version).
    """

    def __init__(self, urdf: Any, urdf_joint_names: tuple[str, ...], coupling: np.ndarray):
        self.urdf = urdf
        self.coupling = np.asarray(coupling, dtype=float)
        self.names = list(urdf_joint_names)
        self.last: list[float] | None = None
        pairs = urdf_joint_frames(urdf)
        self.fast = pairs is not None
        self.items: list[tuple[Any, int, str, np.ndarray, np.ndarray, tuple[float, ...],
                               tuple[float, float, float]]] = []
        for joint, handle in pairs or ():
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)
            axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis,
                                                                                  float)
            axis = axis / (np.linalg.norm(axis) or 1.0)
            k = self.names.index(joint.name) if joint.name in self.names else -1
            kind = joint.type if k >= 0 else "fixed"
            q0 = _quat_from_matrix(origin[:3, :3])
            self.items.append((handle, k, kind, origin[:3, 3].copy(), origin[:3, :3].copy(),
                               tuple(float(v) for v in q0),
                               (float(axis[0]), float(axis[1]), float(axis[2]))))
            handle.position = origin[:3, 3]
            handle.wxyz = q0

    def pose(self, q: np.ndarray) -> None:
        """Turn every joint frame to the URDF angles ``coupling @ q`` [rad]; a frame whose
        angle has not changed sends nothing."""
        angles = (self.coupling @ np.asarray(q, dtype=float)).tolist()
        last = self.last
        if last == angles:
            return
        self.last = angles
        if not self.fast:
            self.urdf.update_cfg(np.array(angles))
            return
        for handle, k, kind, pos, rot, q0, axis in self.items:
            if k < 0:
                continue
            v = angles[k]
            if last is not None and last[k] == v:
                continue
            if kind in ("revolute", "continuous"):
                h = 0.5 * v
                s = math.sin(h)
                set_orientation(handle, _quat_mul(q0, (math.cos(h), s * axis[0], s * axis[1],
                                                       s * axis[2])))
            elif kind == "prismatic":
                handle.position = pos + rot @ (np.array(axis) * v)


def _to_world(values: dict[str, float], task_axes: list[str], base: np.ndarray) -> np.ndarray:
    p = np.array(base, dtype=float)
    for a in task_axes:
        if a in values:
            p[_AXES[a]] = values[a]
    return p


class LabScene:
    """Robot, wall, arrows and trails of one view (a client, or everyone when shared).

    Args:
        target: a viser ``ClientHandle`` (one student) or the ``ViserServer`` (shared).
        sim: the session's simulation (read once, for geometry and scales).
        prefix: root of this view's scene nodes.
    """

    def __init__(self, target: Any, sim: Any, prefix: str = "/lab") -> None:
        from viser.extras import ViserUrdf

        scene = target.scene
        self.scene = scene
        self.prefix = prefix
        # everything hangs below one frame: removing it removes the lot (removing the
        # URDF helper's frames one by one makes viser warn about already-removed children)
        self.root = scene.add_frame(prefix, show_axes=False)
        d = sim.definition
        self.task_axes = list(sim.task_axes)
        self.force_axes = [sim.task_axes[k] for k in sim.force_axes]
        view = d.view or {}
        cam = np.array(view.get("camera_position", [1.5, 1.5, 1.5]), dtype=float)
        look = np.array(view.get("camera_look_at", [0.0, 0.0, 0.0]), dtype=float)
        size = float(np.linalg.norm(cam - look)) or 1.0  # scale of the workspace
        # the canvas sits between two docked panels: come closer than the robot's view
        cam = look + CAMERA_ZOOM * (cam - look)
        self.camera = (cam, look, np.array(view.get("camera_up", [0.0, 0.0, 1.0]), float))
        self.size = size
        gravity = np.array(d.gravity, dtype=float)
        up = -gravity / (np.linalg.norm(gravity) or 1.0)
        self.up = up
        scene.set_up_direction(tuple(float(v) for v in up))
        # ---- a table grid under a z-up robot (the SCARA's plane); none for the PHANToM
        up_axis = int(np.argmax(np.abs(up)))
        plane = {0: "yz", 1: "xz", 2: "xy"}[up_axis]
        grid_pos = look.copy()
        grid_pos[up_axis] = look[up_axis] - 0.06 * size if up_axis != 2 else -0.05 * size
        self.grid = None if up_axis != 2 else scene.add_grid(
            f"{prefix}/grid", width=1.2 * size, height=1.2 * size, plane=plane,
            cell_size=size / 20, section_size=size / 4, position=tuple(grid_pos),
            cell_color=(220, 220, 225), section_color=(180, 180, 190))
        # ---- robot
        with _urdf_lock:
            self.urdf = ViserUrdf(target, parsed_urdf(d.urdf_path),
                                  root_node_name=f"{prefix}/robot")
        nm = sim.nominal_model
        self.poser = UrdfPoser(self.urdf, nm.urdf_joint_names, nm.coupling)
        if not self.poser.fast:  # update_cfg mutates the URDF: this view needs its own
            with contextlib.suppress(Exception):
                self.urdf.remove()
            self.urdf = ViserUrdf(target, d.urdf_path, root_node_name=f"{prefix}/robot")
            self.poser = UrdfPoser(self.urdf, nm.urdf_joint_names, nm.coupling)
        q = sim.x[: sim.n].copy()
        self.poser.pose(q)
        tool = np.asarray(nm.tool_position_3d(q), dtype=float)
        self.tool0 = tool
        # ---- wall (or spring anchor)
        sc = sim.scenario
        self.env_kind = sc.get("environment.type")
        self.env_axis = sc.get("environment.axis")
        self.side = int(sc.get("environment.side"))
        self.wall = None
        self.wall_contact = False
        self.wall_position = float(sc.get("environment.position"))
        if self.env_kind in ("wall", "spring"):
            self._add_wall(self.wall_position)
        # ---- arrows: real F, F̂, F_d
        f_ref = 5.0
        for a in self.force_axes:
            spec = sc.get("signals.force").get(a, {})
            f_ref = max(f_ref, abs(float(spec.get("offset", spec.get("value", 0.0))))
                        + abs(float(spec.get("amplitude", 0.0))))
        self.arrow_scale = 0.22 * size / f_ref  # m/N
        r = 0.006 * size
        self.arrows = scene.add_arrows(f"{prefix}/forces", points=np.zeros((3, 2, 3)),
                                       colors=ARROW_COLOURS, shaft_radius=r,
                                       head_radius=2.4 * r, head_length=6 * r)
        other = [a for a in self.task_axes if a not in self.force_axes]
        self.offset_axis = _AXES[other[0]] if other else (_AXES[self.force_axes[0]] + 1) % 3 \
            if self.force_axes else 1
        self.offsets = np.array([0.0, 1.0, -1.0]) * 3.2 * r
        # ---- trails: the tool and the desired path over the last seconds
        self.trail_seconds = 4.0
        # one node for both trails (one message per frame): tool in blue, p_d in black
        self.trail = scene.add_line_segments(f"{prefix}/trails", points=np.zeros((2, 2, 3)),
                                             colors=np.zeros((2, 2, 3), dtype=np.uint8),
                                             thickness=0.003 * size)
        self._trail_n = -1
        self._trail_colors: np.ndarray | None = None
        self._last_t = -1.0
        self._arrow_index: tuple[dict[str, int], list[tuple[int, int, int]]] | None = None

    def _add_wall(self, position: float) -> None:
        s = self.size
        axis = _AXES[self.env_axis]
        thick = 0.04 * s
        dims = np.full(3, 0.55 * s)
        dims[axis] = thick
        up_axis = int(np.argmax(np.abs(self.up)))
        if up_axis != axis:
            dims[up_axis] = 0.12 * s
        centre = self.tool0.copy()
        centre[axis] = position + self.side * thick / 2
        if self.env_kind == "spring":
            dims = np.full(3, 0.05 * s)
            centre[axis] = position
        self.wall_dims = dims
        self.wall = self.scene.add_box(f"{self.prefix}/wall", color=WALL_FREE,
                                       dimensions=tuple(dims), opacity=0.45,
                                       position=tuple(centre), cast_shadow=False,
                                       receive_shadow=False)

    def configure_camera(self, client: Any) -> None:
        cam, look, up = self.camera
        try:
            client.camera.up_direction = tuple(up)
            client.camera.position = tuple(cam)
            client.camera.look_at = tuple(look)
        except Exception:
            pass

    # --------------------------------------------------------------- update
    def update(self, frame: Frame, trails: bool = True) -> None:
        """Pose, wall colour and arrows; the trails too when ``trails``."""
        self.poser.pose(frame.q)
        tool = frame.tool
        if self.wall is not None:
            if frame.wall is not None and frame.wall != self.wall_position:
                self.wall_position = frame.wall
                axis = _AXES[self.env_axis]
                pos = np.array(self.wall.position, dtype=float)
                pos[axis] = frame.wall + (self.side * self.wall_dims[axis] / 2
                                          if self.env_kind == "wall" else 0.0)
                self.wall.position = tuple(pos)
            if frame.contact != self.wall_contact:
                self.wall_contact = frame.contact
                self.wall.color = WALL_CONTACT if frame.contact else WALL_FREE
        if frame.t == self._last_t:
            return
        self._last_t = frame.t
        idx = frame.columns
        last = frame.last
        # arrows k = real F, F̂, F_d: from the tool (side by side) along the force [N]
        if self._arrow_index is None or self._arrow_index[0] is not idx:
            self._arrow_index = (idx, [
                (k, _AXES[a], idx[col]) for k, suffix in enumerate(("", "_hat", "_des"))
                for a in self.task_axes if (col := f"f_{a}{suffix}") in idx])
        vec = np.zeros((3, 3))
        for k, axis, col in self._arrow_index[1]:
            vec[k, axis] = last[col]
        pts = np.empty((3, 2, 3), dtype=np.float32)
        pts[:, 0] = tool
        pts[:, 0, self.offset_axis] += self.offsets
        pts[:, 1] = pts[:, 0] + self.arrow_scale * vec
        assign(self.arrows, "points", pts)
        rows = frame.rows
        if trails and len(rows) >= 3:
            t = rows[:, idx["t"]]
            keep = rows[t >= t[-1] - self.trail_seconds]
            segs = np.concatenate([self._segments(keep, "", tool, idx),
                                   self._segments(keep, "_des", tool, idx)])
            n = len(segs)
            if n != self._trail_n:  # colours only change with the number of segments
                self._trail_n = n
                half = n // 2
                colors = np.empty((n, 2, 3), dtype=np.uint8)
                colors[:half] = rgb(REAL)
                colors[half:] = rgb(REFERENCE)
                self.trail.colors = colors
            assign(self.trail, "points", segs.astype(np.float32))

    def _segments(self, rows: np.ndarray, suffix: str, tool: np.ndarray,
                  idx: dict[str, int]) -> np.ndarray:
        p = np.repeat(tool[None, :], len(rows), axis=0)
        for a in self.task_axes:
            p[:, _AXES[a]] = rows[:, idx[f"{a}{suffix}"]]
        if len(p) < 2:
            return np.zeros((1, 2, 3))
        return np.stack([p[:-1], p[1:]], axis=1)

    def reset_trails(self) -> None:
        self._last_t = -1.0

    def remove(self) -> None:
        with contextlib.suppress(Exception):  # the client may be gone already
            self.root.remove()
