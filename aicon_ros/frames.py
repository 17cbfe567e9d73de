"""Coordinate frames, free of ROS: what sim_node puts on /tf and what a reader of a bag does with
it (the test of issue 35 resolves markers through a recorded /tf with :class:`TfBuffer`).

* **Planar poses** ``(x, y, yaw)``: :func:`compose` ``a ∘ b`` (b given in a's frame),
  :func:`inverse`, :func:`apply` (a point of the child frame in the parent frame).
* **Odometry** (:class:`PlanarOdometry`): dead reckoning of a body velocity ``(vx, vy, wz)``
  over ``dt`` with the heading at the middle of the step (exact for a constant twist to second
  order); starts at the identity. sim_node integrates its velocity sensor's readings, so
  ``odom → base_link`` drifts as a robot's odometry does and ``world → odom`` takes up the
  difference to the ground truth (REP 105: one parent per frame).
* **Transforms** (:class:`TfBuffer`) as tf2 keeps them: per edge ``parent → child`` the
  child's pose in the parent (translation, unit quaternion x, y, z, w), static or stamped.
  :meth:`TfBuffer.lookup` ``(target, source, stamp)`` gives the transform taking points of
  ``source`` into ``target`` at ``stamp`` through the common ancestor; a stamped edge is read at
  an exact stamp or interpolated between its two neighbours (linear translation, slerp), never
  extrapolated (LookupError, as tf2's ExtrapolationException). Messages are read by field name
  only, so rclpy's and rosbags' TFMessages work alike.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np


# ---- planar poses ------------------------------------------------------------------------------

def compose(a, b) -> tuple[float, float, float]:
    """``a ∘ b``: pose ``b`` (given in a's frame) in a's parent frame."""
    ax, ay, ath = a
    bx, by, bth = b
    c, s = math.cos(ath), math.sin(ath)
    return ax + c * bx - s * by, ay + s * bx + c * by, _wrap(ath + bth)


def inverse(a) -> tuple[float, float, float]:
    """The pose of a's parent in a's frame."""
    ax, ay, ath = a
    c, s = math.cos(ath), math.sin(ath)
    return -c * ax - s * ay, s * ax - c * ay, _wrap(-ath)


def apply(a, point) -> tuple[float, float]:
    """A point of a's frame in a's parent frame."""
    x, y, _ = compose(a, (point[0], point[1], 0.0))
    return x, y


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class PlanarOdometry:
    """Dead reckoning of body velocities; the pose of the body in the odometry frame."""

    def __init__(self):
        self.pose = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        self.pose = (0.0, 0.0, 0.0)

    def advance(self, velocity, dt: float) -> tuple[float, float, float]:
        """Move by the body velocity ``(vx, vy, wz)`` held for ``dt`` s; returns the new pose.
        A non-finite velocity leaves the pose where it is."""
        vx, vy, wz = (float(v) for v in velocity)
        if not all(math.isfinite(v) for v in (vx, vy, wz)):
            return self.pose
        x, y, th = self.pose
        mid = th + 0.5 * wz * dt
        c, s = math.cos(mid), math.sin(mid)
        self.pose = (x + (c * vx - s * vy) * dt, y + (s * vx + c * vy) * dt, _wrap(th + wz * dt))
        return self.pose


# ---- quaternions ---------------------------------------------------------------------------------

def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def quaternion_matrix(q) -> np.ndarray:
    """3x3 rotation matrix of a quaternion (x, y, z, w), normalised first."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def slerp(q0, q1, w: float) -> np.ndarray:
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    dot = float(np.dot(q0, q1))
    if dot < 0.0:  # the shorter way round
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + w * (q1 - q0)
    else:
        theta = math.acos(dot)
        q = (math.sin((1 - w) * theta) * q0 + math.sin(w * theta) * q1) / math.sin(theta)
    return q / np.linalg.norm(q)


def _matrix(translation, rotation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quaternion_matrix(rotation)
    m[:3, 3] = translation
    return m


# ---- a transform buffer --------------------------------------------------------------------------

@dataclass
class _Edge:
    parent: str
    static: bool
    stamps: list[int] = field(default_factory=list)  # sorted
    values: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)  # (t, q)


class TfBuffer:
    """Transforms of /tf and /tf_static (see the module docstring)."""

    def __init__(self):
        self.edges: dict[str, _Edge] = {}  # child frame -> its edge to the parent

    def add(self, parent: str, child: str, stamp_ns: int, translation, rotation,
            static: bool = False) -> None:
        """One transform: ``child``'s pose in ``parent``; a frame has one parent (ValueError)."""
        parent, child = parent.lstrip("/"), child.lstrip("/")
        edge = self.edges.get(child)
        if edge is None:
            edge = self.edges[child] = _Edge(parent, static)
        elif edge.parent != parent:
            raise ValueError(f"frame {child!r} has two parents: {edge.parent!r} and {parent!r}")
        value = (np.asarray(translation, dtype=float), np.asarray(rotation, dtype=float))
        if edge.static:
            edge.stamps, edge.values = [stamp_ns], [value]
            return
        i = bisect.bisect_left(edge.stamps, stamp_ns)
        if i < len(edge.stamps) and edge.stamps[i] == stamp_ns:
            edge.values[i] = value
        else:
            edge.stamps.insert(i, stamp_ns)
            edge.values.insert(i, value)

    def add_message(self, msg, static: bool = False) -> int:
        """Every transform of a tf2_msgs/TFMessage; returns how many."""
        for tf in msg.transforms:
            st = tf.header.stamp
            tr, rot = tf.transform.translation, tf.transform.rotation
            self.add(tf.header.frame_id, tf.child_frame_id,
                     int(st.sec) * 1_000_000_000 + int(st.nanosec), (tr.x, tr.y, tr.z),
                     (rot.x, rot.y, rot.z, rot.w), static)
        return len(msg.transforms)

    def _edge_at(self, child: str, stamp_ns: int) -> np.ndarray:
        edge = self.edges[child]
        if edge.static:
            return _matrix(*edge.values[0])
        i = bisect.bisect_left(edge.stamps, stamp_ns)
        if i < len(edge.stamps) and edge.stamps[i] == stamp_ns:
            return _matrix(*edge.values[i])
        if i == 0 or i == len(edge.stamps):
            span = f"[{edge.stamps[0]}, {edge.stamps[-1]}] ns" if edge.stamps else "empty"
            raise LookupError(f"{edge.parent} -> {child} at {stamp_ns} ns: would extrapolate "
                              f"(known {span})")
        (s0, s1), ((t0, q0), (t1, q1)) = edge.stamps[i - 1:i + 1], edge.values[i - 1:i + 1]
        w = (stamp_ns - s0) / (s1 - s0)
        return _matrix(t0 + w * (t1 - t0), slerp(q0, q1, w))

    def _to_root(self, frame: str, stamp_ns: int) -> tuple[list[str], np.ndarray]:
        """(frame's ancestors, frame first; the pose of ``frame`` in the root)."""
        chain, m = [frame], np.eye(4)
        while chain[-1] in self.edges:
            child = chain[-1]
            m = self._edge_at(child, stamp_ns) @ m
            chain.append(self.edges[child].parent)
            if len(chain) > 1000:
                raise LookupError(f"a loop in the frames above {frame!r}")
        return chain, m

    def lookup(self, target: str, source: str, stamp_ns: int) -> np.ndarray:
        """4x4 transform taking points of ``source`` into ``target`` at ``stamp_ns``."""
        target, source = target.lstrip("/"), source.lstrip("/")
        chain_s, root_s = self._to_root(source, stamp_ns)
        chain_t, root_t = self._to_root(target, stamp_ns)
        if chain_s[-1] != chain_t[-1]:
            raise LookupError(f"{source!r} (root {chain_s[-1]!r}) and {target!r} (root "
                              f"{chain_t[-1]!r}) are not connected")
        return np.linalg.inv(root_t) @ root_s

    def transform_point(self, target: str, source: str, stamp_ns: int, point) -> np.ndarray:
        p = np.ones(4)
        p[:3] = np.asarray(point, dtype=float)
        return (self.lookup(target, source, stamp_ns) @ p)[:3]
