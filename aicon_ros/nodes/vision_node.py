"""aicon_vision: camera detections -> visual measurements (console script ``aicon-vision``).

Subscribes (relative names) ``camera/camera_info`` (sensor_msgs/CameraInfo, one per image) and
``camera/detection`` (sensor_msgs/RegionOfInterest: the target's box in that image; width or
height 0: no detection), and publishes ``visual_measurements`` (aicon_msgs/
VisualMeasurementArray, the target as kind 0, id 0) once per camera frame, stamped with the
CameraInfo's stamp: bearing and visual angle from the box, their rates from a small filter over
the stamps, variances from the pixel noise; a frame without a usable box gives
``visible: false``. The rules (camera model, distortion, noise, rates, pairing of the
header-less box with its frame) are :mod:`aicon_ros.vision`; parameters its ``VISION_PARAMS``.
"""

from __future__ import annotations

import sys
import time

from aicon_msgs.msg import VisualMeasurement, VisualMeasurementArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, RegionOfInterest

from aicon_ros import messages as msgs
from aicon_ros.params import declare_params
from aicon_ros.vision import (
    VISION_PARAMS,
    FramePairer,
    Pinhole,
    VisionFrontEnd,
    measurement_channels,
)


class VisionNode(Node):
    """The vision front-end node; ValueError on invalid start-up parameters."""

    def __init__(self, **node_kwargs):
        node_kwargs.setdefault("node_name", "aicon_vision")
        super().__init__(**node_kwargs)
        self.p = declare_params(self, VISION_PARAMS)
        rel = (ReliabilityPolicy.RELIABLE if self.p["qos_reliability"] == "reliable"
               else ReliabilityPolicy.BEST_EFFORT)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.p["qos_depth"],
                         reliability=rel)
        self.pub = self.create_publisher(VisualMeasurementArray, msgs.VISUAL, 10)
        self.create_subscription(CameraInfo, "camera/camera_info", self._on_info, qos)
        self.create_subscription(RegionOfInterest, "camera/detection", self._on_box, qos)
        self.pairer = FramePairer(self.p["detection_timeout"])
        self.front = None  # built from the first valid CameraInfo
        self._camera_key = None
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(min(0.02, 0.5 * self.p["detection_timeout"]), self._on_timer,
                          clock=self._steady)
        self.get_logger().info(
            f"camera/camera_info + camera/detection -> {msgs.VISUAL}; pixel noise "
            f"{self.p['pixel_noise']:g} px, {'rectified' if self.p['rectified'] else 'raw'} "
            "image")

    def _on_info(self, info):
        key = (info.width, info.height, tuple(info.k), tuple(info.p), tuple(info.d),
               info.distortion_model)
        if key != self._camera_key:
            try:
                camera, warning = Pinhole.from_camera_info(info, self.p["rectified"])
            except ValueError as exc:
                self.get_logger().error(f"camera_info ignored: {exc}",
                                        throttle_duration_sec=5.0)
                return
            if warning:
                self.get_logger().warning(warning)
            self._camera_key = key
            self.front = VisionFrontEnd(camera, self.p)  # a new camera restarts the rates
            self.get_logger().info(
                f"camera {camera.width}x{camera.height}, horizontal opening "
                f"{2 * camera.half_fov() * 57.29577951308232:.1f} deg")
        self._publish(self.pairer.on_info(msgs.header_ns(info), time.monotonic()))

    def _on_box(self, roi):
        if self.front is not None:
            self._publish(self.pairer.on_box(roi))

    def _on_timer(self):
        if self.front is not None:
            self._publish(self.pairer.on_timer(time.monotonic()))

    def _publish(self, frames):
        for stamp, box in frames:
            resets = self.front.counts["time_reset"]
            result = self.front.process(stamp, box)
            if result is None:  # older than the last frame
                self.get_logger().warning("camera frame out of order: dropped",
                                          throttle_duration_sec=5.0)
                continue
            if self.front.counts["time_reset"] != resets:
                self.get_logger().warning("camera stamps jumped back: source restarted its "
                                          "clock; rate filters restarted")
            values, mask = measurement_channels(result)
            arr = VisualMeasurementArray()
            msgs.set_header(arr.header, stamp, self.p["frame_id"])
            msgs.fill_objects(arr, VisualMeasurement, msgs.VISUAL, ["target"], values, mask)
            self.pub.publish(arr)


def vision_help() -> str:
    from aicon_ros.params import format_help, format_params

    return format_help("aicon-vision", __doc__, [("parameters", format_params(VISION_PARAMS))])


def main(args: list[str] | None = None) -> int:
    from aicon_ros.params import help_requested
    from aicon_ros.rosutil import run_node

    argv = sys.argv if args is None else args
    if help_requested(argv):
        print(vision_help())
        return 0
    return run_node(VisionNode, argv)


if __name__ == "__main__":
    sys.exit(main())
