"""Live markers (visualization_msgs/MarkerArray) for RViz and Foxglove, free of ROS imports.

Geometry is computed here from plain values; :func:`fill_marker` fills message objects by field
name (rclpy's and rosbags' messages alike; callers pass the classes), like
:mod:`aicon_ros.messages`. Markers of one array keep fixed ``(ns, id)`` pairs, so each message
replaces the previous one (action ADD, lifetime 0).

* **aicon_node** (:func:`belief_markers`, frame = the command frame, ``base_link``: the beliefs
  are robot-relative): namespace ``estimate``: the target at its estimated position
  ``(d cos θ, d sin θ)`` (cylinder of the estimated radius), its **2-σ covariance ellipse**
  (flat cylinder: the (θ, d) covariance mapped to x/y with the Jacobian of that position),
  the **d* circle** around the estimate (line strip at the estimate's position, its points
  relative to it: where the robot should be), and the
  **commanded velocity** (arrow from the robot along ``(vx, vy)`` × 1 s).
* **sim_node** (:func:`truth_markers`, frame = ``world``, the frame of ``ground_truth/*``):
  namespace ``ground_truth``: the robot (disc of its collision radius, arrow along its heading),
  the target and every obstacle (discs of their true radii).
"""

from __future__ import annotations

import math

import numpy as np

from aicon_ros.messages import set_header, set_yaw

# visualization_msgs/Marker constants (the message's own values)
ARROW, CYLINDER, LINE_STRIP = 0, 3, 4
ADD = 0

N_SIGMA = 2.0  # the ellipse is the 2-sigma contour
CIRCLE_POINTS = 64
DISC_HEIGHT = 0.2  # m, thickness of the flat discs


def target_position(theta: float, d: float) -> tuple[float, float]:
    """The target centre in the robot body frame from bearing and distance."""
    return d * math.cos(theta), d * math.sin(theta)


def position_covariance(theta: float, d: float, cov_theta_d) -> np.ndarray:
    """2x2 covariance of ``(x, y) = d (cos θ, sin θ)`` from the (θ, d) covariance (first-order:
    J Σ Jᵀ with J = ∂(x, y)/∂(θ, d))."""
    c, s = math.cos(theta), math.sin(theta)
    jac = np.array([[-d * s, c], [d * c, s]])
    cov = jac @ np.asarray(cov_theta_d, dtype=np.float64) @ jac.T
    return 0.5 * (cov + cov.T)


def ellipse_axes(cov_xy, n_sigma: float = N_SIGMA) -> tuple[float, float, float]:
    """(full length along the major axis, along the minor axis, yaw of the major axis) of the
    ``n_sigma`` contour of a 2x2 covariance."""
    w, v = np.linalg.eigh(np.asarray(cov_xy, dtype=np.float64))
    w = np.clip(w, 0.0, None)
    yaw = math.atan2(v[1, 1], v[0, 1])
    return 2 * n_sigma * math.sqrt(w[1]), 2 * n_sigma * math.sqrt(w[0]), yaw


def circle(cx: float, cy: float, radius: float, n: int = CIRCLE_POINTS):
    """Closed polyline (n + 1 points) of a circle."""
    a = np.linspace(0.0, 2 * math.pi, n + 1)
    return list(zip(cx + radius * np.cos(a), cy + radius * np.sin(a)))


def fill_marker(m, point_cls, stamp_ns: int, frame: str, ns: str, mid: int, mtype: int,
                xy=(0.0, 0.0), yaw: float = 0.0, scale=(1.0, 1.0, 1.0),
                rgba=(1.0, 1.0, 1.0, 1.0), points=(), point_objs=None) -> None:
    """One Marker, planar (z = 0): pose at ``xy`` turned by ``yaw``, ``points`` (x, y) in the
    marker's frame, or ``point_objs``: ready point messages, used as they are."""
    set_header(m.header, stamp_ns, frame)
    m.ns, m.id, m.type, m.action = ns, int(mid), int(mtype), ADD
    p = m.pose
    p.position.x, p.position.y, p.position.z = float(xy[0]), float(xy[1]), 0.0
    set_yaw(p.orientation, yaw)
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in scale)
    m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in rgba)
    if point_objs is not None:
        m.points = point_objs
        return
    m.points = make_points(point_cls, points)


def make_points(point_cls, points) -> list:
    """Point messages (z = 0) of (x, y) pairs."""
    pts = []
    for x, y in points:
        pt = point_cls()
        pt.x, pt.y, pt.z = float(x), float(y), 0.0
        pts.append(pt)
    return pts


def belief_markers(arr, marker_cls, point_cls, stamp_ns: int, frame: str, target, d_star: float,
                   command, reuse: dict | None = None) -> None:
    """aicon_node's markers into ``arr.markers``. ``target``: (mean, cov, labels) of the target
    estimator (labels with ``theta``, ``d`` and optionally ``r``) or None (no estimator: only
    the arrow); ``command``: the published [vx, vy, wz] or None (other actuations).

    ``reuse``: a dict the caller keeps between calls; the marker messages and the d* circle's
    points are made once and refilled (building them was most of a node tick's Python time).
    Only for publishers that serialise at once (rclpy's publish), since the messages change."""
    out = []

    def add(mid, *args, **kw):
        m = marker_cls() if reuse is None else reuse.get(mid)
        if m is None:
            m = reuse[mid] = marker_cls()
        fill_marker(m, point_cls, stamp_ns, frame, "estimate", mid, *args, **kw)
        out.append(m)

    def circle_points():
        # around the marker's own origin: the pose moves it, so it changes only with d*
        cached = None if reuse is None else reuse.get("circle")
        if cached is None or cached[0] != d_star:
            cached = (d_star, make_points(point_cls, circle(0.0, 0.0, d_star)))
            if reuse is not None:
                reuse["circle"] = cached
        return cached[1]

    if target is not None:
        mean, cov, labels = target
        it, idd = labels.index("theta"), labels.index("d")
        theta, d = float(mean[it]), float(mean[idd])
        cov = np.asarray(cov, dtype=np.float64)
        if np.all(np.isfinite(mean)) and np.all(np.isfinite(cov)):
            x, y = target_position(theta, d)
            r = float(mean[labels.index("r")]) if "r" in labels else 0.5
            sub = cov[np.ix_([it, idd], [it, idd])]
            major, minor, yaw = ellipse_axes(position_covariance(theta, d, sub))
            diam = 2 * max(r, 0.05)
            add(0, CYLINDER, (x, y), scale=(diam, diam, DISC_HEIGHT), rgba=(0.2, 0.5, 1.0, 0.8))
            add(1, CYLINDER, (x, y), yaw, scale=(max(major, 1e-3), max(minor, 1e-3), 0.02),
                rgba=(0.2, 0.5, 1.0, 0.35))
            add(2, LINE_STRIP, (x, y), scale=(0.05, 0.0, 0.0), rgba=(0.1, 0.8, 0.3, 1.0),
                point_objs=circle_points())
    if command is not None and len(command) >= 2:
        vx, vy = float(command[0]), float(command[1])
        add(3, ARROW, scale=(0.1, 0.2, 0.3), rgba=(1.0, 0.6, 0.0, 1.0),
            points=[(0.0, 0.0), (vx, vy)])
    arr.markers = out


def truth_markers(arr, marker_cls, point_cls, stamp_ns: int, frame: str, robot_pose,
                  robot_radius: float, target_xy, target_radius: float, obstacles=()) -> None:
    """sim_node's ground-truth markers into ``arr.markers``: ``robot_pose`` (x, y, yaw) and
    objects (x, y) with radii, all in ``frame``; ``obstacles`` [(x, y, radius)]."""
    out = []

    def add(*args, **kw):
        m = marker_cls()
        fill_marker(m, point_cls, stamp_ns, frame, "ground_truth", *args, **kw)
        out.append(m)

    x, y, yaw = (float(v) for v in robot_pose)
    rd = 2 * max(float(robot_radius), 0.05)
    add(0, CYLINDER, (x, y), yaw, scale=(rd, rd, DISC_HEIGHT), rgba=(0.9, 0.9, 0.9, 0.9))
    add(1, ARROW, (x, y), yaw, scale=(1.0, 0.15, 0.15), rgba=(0.9, 0.9, 0.9, 1.0))
    td = 2 * float(target_radius)
    add(2, CYLINDER, tuple(target_xy), scale=(td, td, DISC_HEIGHT), rgba=(1.0, 0.2, 0.2, 0.9))
    for i, (ox, oy, orad) in enumerate(obstacles):
        od = 2 * float(orad)
        add(3 + i, CYLINDER, (ox, oy), scale=(od, od, DISC_HEIGHT), rgba=(0.5, 0.5, 0.5, 0.9))
    arr.markers = out
