"""Camera detections -> visual measurements, free of ROS: the rules of ``aicon-vision``.

A detector reports the target as a box (``sensor_msgs/RegionOfInterest``) in the image of a
camera described by ``sensor_msgs/CameraInfo``; the core wants bearing θ, visual angle φ and
their rates (docs/design.md, channels). Everything here works on plain values and on message
objects read by field name (rclpy's or rosbags').

* **Camera** (:class:`Pinhole`): the pinhole model of CameraInfo. The camera sits at the
  robot's origin, optical axis along the body x axis, level (no pitch or roll); its optical
  frame is x right, y down, z forward (REP-103 camera convention). Pixel centres are at integer
  coordinates, so pixel ``i`` spans ``[i - 0.5, i + 0.5]``.
* **Distortion**: boxes on the raw image (``rectified: false``, the default) are undistorted
  with K and D for ``plumb_bob`` / ``rational_polynomial`` (OpenCV's radial-tangential model,
  inverted by fixed-point iteration like ``cv::undistortPoints``); boxes on a rectified image
  (``rectified: true``) use P and no distortion. Another distortion model (``equidistant``, ...)
  is not supported: the node then ignores D and says so once. Binning and CameraInfo's own
  ``roi`` (sub-window) are not applied: boxes are in full-resolution pixels.
* **Box -> angles** (:meth:`Pinhole.measure`): the box's left and right edges
  ``u0 = x_offset - 0.5``, ``u1 = x_offset + width - 0.5`` at the box's middle row are
  undistorted to normalised image x, their bearings are ``-atan(x)`` (left positive); for a
  round target the edge rays are its tangents, so ``θ = (θ_left + θ_right) / 2`` points at its
  centre and ``φ = θ_left - θ_right``, the same geometry as E5's edges. A box of zero width or
  height means "no detection"; one within ``border_margin`` pixels of the image border is
  truncated (θ and φ would be biased) and counts as not visible.
* **Noise**: each edge has ``pixel_noise`` px std plus the rounding of the box to whole pixels
  (variance 1/12 px²), mapped to an edge-bearing variance with the local slope dθ/du; the edges
  are independent, so ``var θ = (var_l + var_r) / 4`` and ``var φ = var_l + var_r``.
* **Rates** (:class:`RateFilter`): per angle a constant-velocity Kalman filter over the stamps
  (white-noise acceleration ``rate_process_noise``); the published rate is its rate estimate
  and the variance its posterior variance. A gap longer than ``max_gap`` restarts it. The
  published θ and φ are the raw box values (the controller filters them itself).
* **Frames and detections** (:class:`FramePairer`): RegionOfInterest has no header; a box
  belongs to the newest CameraInfo (one per image), whichever of the two arrives first. A frame
  whose box does not come before the next CameraInfo or within ``detection_timeout`` is
  published as not visible. A frame stamp equal to the last one published is a re-send: the
  same output again, not filtered twice. An older stamp is dropped (``out_of_order``), except
  that after ``reset_after_out_of_order`` older stamps in a row the camera counts as restarted
  (a new driver or simulator, a bag loop: its clock started again): the stamp is taken as the
  new time base and the rate filters restart (``time_reset``), as aicon_node does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from aicon_ros.messages import set_header
from aicon_ros.params import ParamSpec
from aicon_ros.stamps import StampGate

P = ParamSpec
VISION_PARAMS = (
    P("pixel_noise", 1.0, "px: std of each box edge (the detector's noise; rounding to whole "
      "pixels is added)", 0.0, 1000.0),
    P("rectified", False, "boxes are on the rectified image (use P, no distortion); false: on "
      "the raw image (undistorted with K and D)", read_only=True),
    P("border_margin", 0, "px: a box this close to the image border is truncated: not visible",
      0, 10000),
    P("min_box_width", 1, "px: narrower boxes are no detection", 1, 10000),
    P("rate_process_noise", 20.0, "rad/s^1.5: white-noise acceleration of the angles in the "
      "rate filter (higher follows turns faster, lower smooths more)", 1e-6, 1e6),
    P("rate_prior_std", 3.0, "rad/s: rate uncertainty when the rate filter (re)starts",
      1e-6, 1e6),
    P("max_gap", 0.5, "s between detections (by stamp) after which the rate filter restarts",
      1e-3, 3600.0),
    P("detection_timeout", 0.1, "s (wall): a frame without a box after this long is published "
      "as not visible", 1e-3, 60.0),
    P("frame_id", "base_link", "frame_id of the published measurements (the robot body frame)",
      read_only=True),
    P("qos_reliability", "best_effort", "input subscriptions: 'best_effort' (sensor data) or "
      "'reliable'", choices=("best_effort", "reliable"), read_only=True),
    P("qos_depth", 5, "input subscription queue depth", 1, 1000, read_only=True),
    P("reset_after_out_of_order", 5, "consecutive older frame stamps after which the camera "
      "counts as restarted (new time base, rate filters restart)", 1, 100000),
)
# aicon-vision reads them at start-up only: all read-only, so a runtime set is refused, not ignored
VISION_PARAMS = tuple(replace(p, read_only=True) for p in VISION_PARAMS)
QUANTISATION_VAR = 1.0 / 12.0  # px², rounding of a box edge to whole pixels
SUPPORTED_DISTORTION = ("plumb_bob", "rational_polynomial")


@dataclass(frozen=True)
class Pinhole:
    """A pinhole camera: image size, focal lengths and principal point in pixels, distortion
    coefficients ``d`` (k1, k2, p1, p2, k3[, k4, k5, k6]; empty: none)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    d: tuple = ()

    @classmethod
    def from_fov(cls, width: int, height: int, hfov: float) -> Pinhole:
        """A distortion-free camera with horizontal opening ``hfov`` (rad) across the image
        (from the left border of the first pixel to the right one of the last), square pixels,
        principal point in the middle."""
        fx = 0.5 * width / math.tan(0.5 * hfov)
        return cls(int(width), int(height), fx, fx, 0.5 * (width - 1), 0.5 * (height - 1))

    @classmethod
    def from_camera_info(cls, info, rectified: bool = False) -> tuple[Pinhole, str | None]:
        """(camera, warning or None) from a CameraInfo: K and D, or P with ``rectified``."""
        warning = None
        if rectified:
            p = [float(v) for v in info.p]
            fx, fy, cx, cy, d = p[0], p[5], p[2], p[6], ()
        else:
            k = [float(v) for v in info.k]
            fx, fy, cx, cy = k[0], k[4], k[2], k[5]
            d = tuple(float(v) for v in info.d)
            if any(d) and info.distortion_model not in SUPPORTED_DISTORTION:
                warning = (f"distortion model {info.distortion_model!r} not supported "
                           f"(only {', '.join(SUPPORTED_DISTORTION)}): D ignored")
                d = ()
            d = d if any(d) else ()
        if not (fx > 0 and fy > 0 and info.width > 0 and info.height > 0):
            raise ValueError("CameraInfo without a valid camera matrix or image size")
        return cls(int(info.width), int(info.height), fx, fy, cx, cy, d), warning

    def fill_camera_info(self, info, stamp_ns: int, frame_id: str) -> None:
        """A CameraInfo of this camera (distortion-free cameras only: plumb_bob, D = 0)."""
        set_header(info.header, stamp_ns, frame_id)
        info.width, info.height = self.width, self.height
        info.distortion_model = "plumb_bob"
        info.d = [float(v) for v in (self.d or (0.0,) * 5)]
        info.k = [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]
        info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        info.p = [self.fx, 0.0, self.cx, 0.0, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0]

    # ---- geometry ---------------------------------------------------------------------

    def _distort(self, x: float, y: float) -> tuple[float, float]:
        d = list(self.d) + [0.0] * (8 - len(self.d))
        k1, k2, p1, p2, k3, k4, k5, k6 = d[:8]
        r2 = x * x + y * y
        radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        return (x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)

    def normalise(self, u: float, v: float, iterations: int = 20) -> tuple[float, float]:
        """Pixel -> undistorted normalised image coordinates (x right, y down)."""
        xd, yd = (u - self.cx) / self.fx, (v - self.cy) / self.fy
        if not self.d:
            return xd, yd
        x, y = xd, yd
        for _ in range(iterations):  # x = xd - (distort(x) - x), as cv::undistortPoints
            dx, dy = self._distort(x, y)
            x, y = xd - (dx - x), yd - (dy - y)
        return x, y

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        """Normalised image coordinates -> pixel (distorted)."""
        if self.d:
            x, y = self._distort(x, y)
        return self.cx + self.fx * x, self.cy + self.fy * y

    def bearing(self, u: float, v: float) -> float:
        """Horizontal bearing (REP-103: left positive) of pixel (u, v)."""
        return -math.atan(self.normalise(u, v)[0])

    def half_fov(self) -> float:
        """Half the horizontal opening: the smaller angle from the optical axis to the left or
        right image border (at the principal point's row), what the E4 model's half_fov is."""
        left = self.bearing(-0.5, self.cy)
        right = -self.bearing(self.width - 0.5, self.cy)
        return min(left, right)

    # ---- box -> measurement -------------------------------------------------------------

    def edge_variance(self, u: float, v: float, pixel_var: float) -> float:
        """Variance of the bearing of an edge at (u, v) with ``pixel_var`` px²."""
        slope = self.bearing(u + 0.5, v) - self.bearing(u - 0.5, v)  # rad per px
        return pixel_var * slope * slope

    def measure(self, roi, pixel_noise: float, border_margin: int = 0,
                min_width: int = 1) -> tuple[float, float, float, float] | None:
        """(θ, φ, var θ, var φ) of a RegionOfInterest, or None: no detection (empty box),
        truncated by the border, or not in front of the camera."""
        x0, y0 = int(roi.x_offset), int(roi.y_offset)
        w, h = int(roi.width), int(roi.height)
        if w < max(1, min_width) or h < 1:
            return None
        m = int(border_margin)
        if x0 <= m or x0 + w >= self.width - m or x0 + w > self.width or y0 + h > self.height:
            return None  # touches the border: truncated
        u0, u1 = x0 - 0.5, x0 + w - 0.5
        v = y0 + 0.5 * (h - 1)
        left, right = self.bearing(u0, v), self.bearing(u1, v)
        if not left > right:
            return None
        pv = pixel_noise * pixel_noise + QUANTISATION_VAR
        var_l, var_r = self.edge_variance(u0, v, pv), self.edge_variance(u1, v, pv)
        return 0.5 * (left + right), left - right, 0.25 * (var_l + var_r), var_l + var_r

    # ---- geometry -> box (the simulator's virtual camera) -------------------------------

    def box(self, theta: float, phi: float, noise=(0.0, 0.0)) -> tuple[int, int, int, int] | None:
        """(x_offset, y_offset, width, height) of a round target at bearing θ with visual
        angle φ (centre at the camera's height), each horizontal edge moved by ``noise`` px and
        rounded to whole pixels; None when not entirely in the image (the detector's box would
        be truncated: :meth:`measure` rejects those too)."""
        left, right = theta + 0.5 * phi, theta - 0.5 * phi
        if not (-0.5 * math.pi < right < left < 0.5 * math.pi):
            return None
        u0 = self.pixel(-math.tan(left), 0.0)[0] + noise[0]
        u1 = self.pixel(-math.tan(right), 0.0)[0] + noise[1]
        x0, x1 = round(u0 + 0.5), round(u1 + 0.5)  # box = pixels x0 .. x1 - 1
        if x1 - x0 < 1 or x0 <= 0 or x1 >= self.width:
            return None
        half = self.fy * math.tan(0.5 * phi)
        y0 = max(0, round(self.cy - half + 0.5))
        y1 = min(self.height, round(self.cy + half + 0.5))
        if y1 - y0 < 1:
            y0, y1 = round(self.cy), round(self.cy) + 1
        return int(x0), int(y0), int(x1 - x0), int(y1 - y0)


class RateFilter:
    """Constant-velocity Kalman filter of one angle over stamped measurements: its rate and
    the rate's variance (see the module docstring)."""

    def __init__(self, process_noise: float, prior_std: float, max_gap: float):
        self.q, self.prior_var, self.max_gap = process_noise ** 2, prior_std ** 2, max_gap
        self.t = None
        self.x = np.zeros(2)
        self.p = np.zeros((2, 2))

    def reset(self) -> None:
        self.t = None

    def update(self, t: float, z: float, var: float) -> tuple[float, float]:
        """Measurement ``z`` with variance ``var`` at time ``t`` (s); (rate, rate variance)."""
        dt = None if self.t is None else t - self.t
        if dt is None or not (0.0 < dt <= self.max_gap):
            self.x = np.array([z, 0.0])
            self.p = np.diag([var, self.prior_var])
        else:
            f = np.array([[1.0, dt], [0.0, 1.0]])
            qm = self.q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
            x, p = f @ self.x, f @ self.p @ f.T + qm
            s = p[0, 0] + var
            k = p[:, 0] / s
            self.x = x + k * (z - x[0])
            self.p = p - np.outer(k, p[0, :])
            self.p = 0.5 * (self.p + self.p.T)
        self.t = t
        return float(self.x[1]), float(self.p[1, 1])


class FramePairer:
    """Pairs headerless boxes with the camera frames (CameraInfo stamps) they belong to.

    :meth:`on_info` and :meth:`on_box` return the frames now complete as ``[(stamp_ns, box or
    None)]`` (None: no box for that frame); :meth:`on_timer` flushes a frame that waited longer
    than the timeout for its box. Times are wall seconds (any monotonic clock)."""

    def __init__(self, timeout: float):
        self.timeout = timeout
        self.pending = None  # (stamp_ns, since) of a frame waiting for its box
        self.held = None  # a box that arrived before its frame's CameraInfo

    def on_info(self, stamp_ns: int, now: float) -> list:
        out = []
        if self.pending is not None:
            if self.pending[0] == stamp_ns:
                return out  # the same CameraInfo again: still waiting for its box
            out.append((self.pending[0], None))  # its box never came
        self.pending = None
        if self.held is not None:
            out.append((stamp_ns, self.held))
            self.held = None
        else:
            self.pending = (stamp_ns, now)
        return out

    def on_box(self, box) -> list:
        if self.pending is not None:
            stamp = self.pending[0]
            self.pending = None
            return [(stamp, box)]
        self.held = box
        return []

    def on_timer(self, now: float) -> list:
        if self.pending is not None and now - self.pending[1] >= self.timeout:
            stamp = self.pending[0]
            self.pending = None
            return [(stamp, None)]
        return []


class VisionFrontEnd:
    """Frames -> the target's visual measurement: (visible, θ, φ, θ̇, φ̇, their variances).

    ``process(stamp_ns, box)`` with a RegionOfInterest-like ``box`` or None returns a dict of
    channel values (``target/theta`` ...) and their ``:var`` entries plus ``visible``; None
    for a stamp older than the last one (dropped), unless it is the
    ``reset_after_out_of_order``-th older one in a row (the camera restarted its clock: taken,
    ``time_reset`` counted). A stamp equal to the last returns the same result (re-send)."""

    def __init__(self, camera: Pinhole, cfg: dict):
        self.camera = camera
        self.cfg = dict(cfg)
        self._filters = {ch: RateFilter(cfg["rate_process_noise"], cfg["rate_prior_std"],
                                        cfg["max_gap"]) for ch in ("theta", "phi")}
        self.last = None  # (stamp_ns, result)
        self.counts = {"visible": 0, "lost": 0, "resent": 0, "out_of_order": 0,
                       "time_reset": 0}
        self._gate = StampGate(cfg["reset_after_out_of_order"])

    def process(self, stamp_ns: int, box):
        _, event = self._gate.check(stamp_ns, stamp_ns)  # the stamp rule, as aicon_node applies it
        if event == "duplicate":
            self.counts["resent"] += 1
            return self.last[1]
        if event == "out_of_order":
            self.counts["out_of_order"] += 1
            return None
        if event == "time_reset":
            # Dropping for ever would starve the controller until the new clock passes the
            # old one (seen with a restarted sim_node): start a new time base.
            self.counts["time_reset"] += 1
            for f in self._filters.values():
                f.reset()
        c = self.cfg
        m = None if box is None else self.camera.measure(
            box, c["pixel_noise"], c["border_margin"], c["min_box_width"])
        if m is None:
            self.counts["lost"] += 1
            out = {"visible": False}
        else:
            self.counts["visible"] += 1
            theta, phi, var_theta, var_phi = m
            t = stamp_ns * 1e-9
            theta_dot, var_theta_dot = self._filters["theta"].update(t, theta, var_theta)
            phi_dot, var_phi_dot = self._filters["phi"].update(t, phi, var_phi)
            out = {"visible": True, "target/theta": theta, "target/phi": phi,
                   "target/theta_dot": theta_dot, "target/phi_dot": phi_dot,
                   "target/theta:var": var_theta, "target/phi:var": var_phi,
                   "target/theta_dot:var": var_theta_dot, "target/phi_dot:var": var_phi_dot}
        self.last = (stamp_ns, out)
        return out


def measurement_channels(result: dict) -> tuple[dict, dict]:
    """(values, mask) of the target's four visual channels for
    :func:`aicon_ros.messages.fill_objects`, from a :meth:`VisionFrontEnd.process` result."""
    names = ("theta", "phi", "theta_dot", "phi_dot")
    visible = bool(result["visible"])
    values, mask = {}, {}
    for n in names:
        key = f"target/{n}"
        values[key] = result.get(key, math.nan)
        values[key + ":var"] = result.get(key + ":var", 0.0)
        mask[key] = visible
    return values, mask
