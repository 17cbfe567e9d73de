"""ROS messages <-> plain values, in one place: the project's message adapter.

aicon_node's intake, sim_node's publishing, the offline re-filter and the analysis convert
through here, so a tick re-filtered from a bag sees exactly what the node saw. Functions read
and fill message objects by field name only: rclpy's messages and those rosbags deserializes
work alike, and this module imports no ROS package (callers pass the message classes).

* **Stamps** are integer nanoseconds (:func:`stamp_ns`, :func:`header_ns`, :func:`set_stamp`);
  a zero stamp means "unstamped".
* **Measurement topics** (relative names, docs/design.md): :data:`VELOCITY`, :data:`VISUAL`,
  :data:`CAMERA`, :data:`TARGET_VELOCITY`. :func:`measurement_values` gives the plain values
  :class:`aicon_ros.nodes.inputs.MeasurementAssembler` takes for one message of a topic.
* **Objects** of visual and camera arrays: :data:`OBJECT_CHANNELS` maps each core channel
  ``<object>/<name>`` to the item fields holding its value and its reported noise variance
  (the core reads that under ``<channel>:var``; 0 or NaN: not reported). A pair (camera edges)
  has one variance field: the writer puts the larger of the two, the reader applies it to both.
  An invisible object carries NaN values and zero variances. The target is kind
  :data:`KIND_TARGET` with id 0, obstacle i is kind :data:`KIND_OBSTACLE` with id i.
* **Velocity** comes as TwistStamped or as nav_msgs/Odometry (twist in the child frame, its
  covariance diagonal as the reported variance of ``vel``: :func:`odometry_velocity`).
* **Commands**: :data:`COMMANDS` maps an actuation (a scenario's ``actuation``) to its topic and
  type; :func:`actuation_for` finds it from a model's action labels.
* **Beliefs**: :func:`belief_entry` reads one state's mean and std from an EstimatorBeliefArray.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, make_dataclass

import numpy as np

NS_PER_S = 1_000_000_000
VAR_SUFFIX = ":var"  # key suffix of a channel's reported variance (core and world alike)

VELOCITY = "velocity"
VISUAL = "visual_measurements"
CAMERA = "camera_measurements"
TARGET_VELOCITY = "target/velocity"
TOPICS = (VELOCITY, VISUAL, CAMERA, TARGET_VELOCITY)

KIND_TARGET = 0
KIND_OBSTACLE = 1


# ---- stamps ------------------------------------------------------------------------------

def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def header_ns(msg) -> int:
    return stamp_ns(msg.header.stamp)


def set_stamp(stamp, ns: int) -> None:
    """Fill a builtin_interfaces/Time in place from integer nanoseconds."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def set_header(header, ns: int, frame_id: str) -> None:
    set_stamp(header.stamp, ns)
    header.frame_id = frame_id


# ---- twists, odometry --------------------------------------------------------------------

def twist_values(msg) -> tuple[float, float, float]:
    """(vx, vy, wz) of a Twist or TwistStamped."""
    t = getattr(msg, "twist", msg)
    return float(t.linear.x), float(t.linear.y), float(t.angular.z)


def set_twist(msg, vx: float, vy: float, wz: float = 0.0) -> None:
    t = getattr(msg, "twist", msg)
    t.linear.x, t.linear.y, t.angular.z = float(vx), float(vy), float(wz)


def set_yaw(q, yaw: float) -> None:
    """A geometry_msgs/Quaternion for a rotation by ``yaw`` about z."""
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def twist_covariance_variances(cov) -> tuple[float, float, float]:
    """Variances of (vx, vy, wz) on the diagonal of a 6x6 row-major twist covariance (x, y, z,
    rot x, rot y, rot z); an entry that is not positive and finite (0: unknown, as ROS drivers
    leave it; -1: not provided) is NaN, i.e. not reported."""
    out = []
    for i in (0, 7, 35):
        v = float(cov[i]) if len(cov) == 36 else math.nan
        out.append(v if math.isfinite(v) and v > 0.0 else math.nan)
    return tuple(out)


def odometry_velocity(msg) -> tuple[float, float, float, tuple[float, float, float]]:
    """(vx, vy, wz, their variances) of a nav_msgs/Odometry: its twist, which is expressed in
    the child frame (the robot body), and the twist covariance's diagonal
    (:func:`twist_covariance_variances`)."""
    vx, vy, wz = twist_values(msg.twist)
    return vx, vy, wz, twist_covariance_variances(msg.twist.covariance)


def odometry_xy(msg) -> tuple[float, float]:
    p = msg.pose.pose.position
    return float(p.x), float(p.y)


def odometry_yaw(msg) -> float:
    """Rotation about z of an Odometry pose (the planar heading; NaN for a zero quaternion)."""
    q = msg.pose.pose.orientation
    x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
    if x == y == z == w == 0.0:
        return math.nan
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def fill_odometry(odo, ns: int, frame_id: str, child_frame_id: str, pose, twist) -> None:
    """nav_msgs/Odometry: ``pose`` (x, y, yaw) in ``frame_id``, ``twist`` (vx, vy, wz) in the
    child frame."""
    set_header(odo.header, ns, frame_id)
    odo.child_frame_id = child_frame_id
    x, y, yaw = (float(v) for v in pose)
    odo.pose.pose.position.x, odo.pose.pose.position.y = x, y
    set_yaw(odo.pose.pose.orientation, yaw)
    set_twist(odo.twist, *twist)


# ---- objects of visual / camera arrays ------------------------------------------------------

@dataclass(frozen=True)
class ObjectChannel:
    """One core channel of an object (``<object>/<name>``) as an array item carries it."""

    name: str
    fields: tuple[str, ...]  # item fields of the value: one (scalar channel) or two (a pair)
    variance: str  # item field of its reported noise variance


OBJECT_CHANNELS = {
    VISUAL: (ObjectChannel("theta", ("bearing",), "bearing_variance"),
             ObjectChannel("phi", ("visual_angle",), "visual_angle_variance"),
             ObjectChannel("theta_dot", ("bearing_rate",), "bearing_rate_variance"),
             ObjectChannel("phi_dot", ("visual_angle_rate",), "visual_angle_rate_variance")),
    CAMERA: (ObjectChannel("edges", ("right_edge", "left_edge"), "edge_variance"),
             ObjectChannel("edges_dot", ("right_edge_rate", "left_edge_rate"),
                           "edge_rate_variance")),
}


def _plain_object(name: str, topic: str, doc: str):
    """A frozen dataclass mirroring one array item of ``topic``: object_id, kind, visible, the
    value fields of its channels in table order, then their variance fields (default NaN)."""
    chans = OBJECT_CHANNELS[topic]
    spec = [("object_id", int), ("kind", int), ("visible", bool)]
    spec += [(f, float) for ch in chans for f in ch.fields]
    spec += [(ch.variance, float, field(default=math.nan)) for ch in chans]
    cls = make_dataclass(name, spec, frozen=True, namespace={"__doc__": doc})
    cls.__module__ = __name__
    return cls


VisualObject = _plain_object("VisualObject", VISUAL, "One item of a VisualMeasurementArray as "
                             "plain values: bearing, visual_angle and their rates, variances.")
CameraObject = _plain_object("CameraObject", CAMERA, "One item of a CameraMeasurementArray "
                             "(E5) as plain values: both edges, their rates, two variances.")
PLAIN_OBJECT = {VISUAL: VisualObject, CAMERA: CameraObject}
# The float fields of each plain object, in its constructor's order.
_FLOAT_FIELDS = {topic: tuple(f.name for f in fields(cls))[3:]
                 for topic, cls in PLAIN_OBJECT.items()}
# ... which is also their order on the wire, after object_id, kind and visible (aicon_ros.cdr)
OBJECT_FLOAT_FIELDS = _FLOAT_FIELDS


def object_prefix(kind: int, object_id: int) -> str | None:
    """Channel prefix of an object: ``target`` (kind target, id 0) or ``obstacle{i}``."""
    if kind == KIND_TARGET:
        return "target" if object_id == 0 else None
    if kind == KIND_OBSTACLE:
        return f"obstacle{object_id}"
    return None


def object_key(prefix: str) -> tuple[int, int]:
    """(kind, object_id) of a channel prefix: the inverse of :func:`object_prefix`."""
    if prefix == "target":
        return KIND_TARGET, 0
    return KIND_OBSTACLE, int(prefix.removeprefix("obstacle"))


def objects_from_msg(topic: str, msg) -> list:
    """The items of a visual or camera array message as plain objects."""
    cls, fields = PLAIN_OBJECT[topic], _FLOAT_FIELDS[topic]
    return [cls(int(m.object_id), int(m.kind), bool(m.visible),
                *[float(getattr(m, f)) for f in fields]) for m in msg.measurements]


def visual_objects(msg) -> list[VisualObject]:
    return objects_from_msg(VISUAL, msg)


def camera_objects(msg) -> list[CameraObject]:
    return objects_from_msg(CAMERA, msg)


def fill_objects(arr, item_cls, topic: str, prefixes, values: dict, mask: dict) -> None:
    """Append one item of class ``item_cls`` per object prefix to ``arr.measurements`` (set
    ``arr.header`` first: items share it), from channel values, their ``:var`` entries and the
    mask (an object is visible when its first channel is valid)."""
    chans = OBJECT_CHANNELS[topic]
    for prefix in prefixes:
        m = item_cls()
        m.header = arr.header
        m.kind, m.object_id = object_key(prefix)
        m.visible = bool(mask[f"{prefix}/{chans[0].name}"])
        for ch in chans:
            key = f"{prefix}/{ch.name}"
            vals = np.ravel(values[key]) if m.visible else [math.nan] * len(ch.fields)
            for f, v in zip(ch.fields, vals, strict=True):
                setattr(m, f, float(v))
            setattr(m, ch.variance,
                    float(np.max(values[key + VAR_SUFFIX])) if m.visible else 0.0)
        arr.measurements.append(m)


# ---- measurement topics ------------------------------------------------------------------

def measurement_values(topic: str, msg):
    """Plain values of one message on a measurement topic: (vx, vy, wz) for ``velocity``
    (TwistStamped) or (vx, vy, wz, variances) when it carries a nav_msgs/Odometry, (vx, vy) for
    ``target/velocity``, a list of plain objects for visual and camera arrays."""
    if topic == VELOCITY:
        return odometry_velocity(msg) if hasattr(msg, "child_frame_id") else twist_values(msg)
    if topic == TARGET_VELOCITY:
        return twist_values(msg)[:2]
    return objects_from_msg(topic, msg)


# ---- commands ----------------------------------------------------------------------------

# actuation -> (command topic, message type); velocity also as plain Twist (stamped: false)
COMMANDS = {
    "velocity": ("cmd_vel", "geometry_msgs/msg/TwistStamped"),
    "acceleration": ("cmd_accel", "geometry_msgs/msg/AccelStamped"),
    "diffdrive": ("wheel_cmd", "aicon_msgs/msg/WheelCommandStamped"),
}
_ACTUATION_OF_LABELS = {
    ("vx", "vy", "wz"): "velocity",
    ("ax", "ay", "alpha"): "acceleration",
    ("v_left", "v_right"): "diffdrive",
}


def actuation_for(labels) -> str:
    """The actuation (command message) a model's action labels map to."""
    labels = tuple(labels)
    if labels in _ACTUATION_OF_LABELS:
        return _ACTUATION_OF_LABELS[labels]
    if len(labels) == 2 and "left" in labels[0] and "right" in labels[1]:
        return "diffdrive"
    if len(labels) == 3 and all(lbl.startswith(("a", "d")) for lbl in labels):
        return "acceleration"
    raise ValueError(f"no command message for action labels {labels}")


def command_values(msg) -> tuple[int, list[float]]:
    """(stamp ns, values) of any command message; a plain Twist is unstamped (0)."""
    if hasattr(msg, "accel"):
        a = msg.accel
        return header_ns(msg), [a.linear.x, a.linear.y, a.angular.z]
    if hasattr(msg, "left_velocity"):
        return header_ns(msg), [msg.left_velocity, msg.right_velocity]
    stamp = header_ns(msg) if hasattr(msg, "header") else 0
    return stamp, list(twist_values(msg))


def fill_command(msg, actuation: str, values, ns: int, frame_id: str) -> None:
    """A command message of ``actuation`` (header too, where the type has one)."""
    x = [float(v) for v in values]
    if hasattr(msg, "header"):
        set_header(msg.header, ns, frame_id)
    if actuation == "velocity":
        set_twist(msg, *x)
    elif actuation == "diffdrive":
        msg.left_velocity, msg.right_velocity = x
    else:
        a = msg.accel
        a.linear.x, a.linear.y, a.angular.z = x


# ---- beliefs and status ------------------------------------------------------------------

def belief_entry(msg, estimator: str = "target", label: str = "d") -> tuple[float, float] | None:
    """(mean, std) of state ``label`` of ``estimator`` in an EstimatorBeliefArray; None if the
    message has no such state. std is NaN where the covariance is malformed or negative."""
    for b in msg.beliefs:
        if b.name != estimator:
            continue
        labels = list(b.labels)
        if label not in labels:
            return None
        i, n = labels.index(label), len(labels)
        cov = np.asarray(b.covariance, dtype=float)
        var = float(cov[i * n + i]) if cov.size == n * n else math.nan
        return float(b.mean[i]), math.sqrt(var) if var >= 0 else math.nan
    return None


def fill_beliefs(arr, item_cls, ns: int, frame_id: str, labels: dict, beliefs: dict) -> None:
    """EstimatorBeliefArray from {estimator: (mean, cov)} in the order of ``labels``
    ({estimator: state labels})."""
    set_header(arr.header, ns, frame_id)
    for name, lbl in labels.items():
        mean, cov = beliefs[name]
        eb = item_cls()
        eb.header = arr.header
        eb.name = name
        eb.labels = list(lbl)
        eb.mean = np.asarray(mean).tolist()
        eb.covariance = np.asarray(cov).ravel().tolist()
        arr.beliefs.append(eb)


def fill_status(msg, ns: int, model, action, info, step_time: float,
                name: str | None = None) -> None:
    """AiconStatus of one tick: goal and its terms, action, its gradient, contributions.
    ``info`` without a goal (a baseline controller, ``name``): goal NaN, no terms, no
    gradient."""
    set_stamp(msg.header.stamp, ns)
    msg.model = name or model.name
    msg.action_labels = list(model.action_labels)
    msg.action = np.asarray(action).tolist()
    msg.step_time = float(step_time)
    if "goal" not in info:
        msg.goal = math.nan
        return
    msg.goal = float(info["goal"])
    msg.goal_term_names = list(model.goal_names)
    terms = info["goal_terms"]
    msg.goal_terms = [float(terms[g]) for g in model.goal_names]
    msg.action_gradient = np.ravel(info["action_gradient"]).tolist()
    if "contributions" in info:
        msg.contribution_names = list(model.interconnection_names)
        msg.contributions = np.asarray(info["contributions"]).ravel().tolist()
