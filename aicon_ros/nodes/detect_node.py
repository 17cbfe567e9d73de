"""aicon_detect: camera images -> the coloured target's box (console script ``aicon-detect``).

Subscribes ``image`` (sensor_msgs/Image: rgb8, bgr8, rgba8, bgra8 or mono8) and publishes
``detection`` (sensor_msgs/RegionOfInterest) once per image: the target's box, or an empty one
(all zero) when it is not found or cut by the image border; an image it cannot read gives an
empty box too (logged), so aicon-vision never waits for a frame. The rules (colour range,
largest blob, border) are :mod:`aicon_ros.detect`; parameters its ``DETECT_PARAMS``. In the
MuJoCo chain ``image`` is remapped to ``camera/image_raw`` and ``detection`` to
``camera/detection`` (aicon-vision's input).
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, RegionOfInterest

from aicon_ros.detect import DETECT_PARAMS, detect, image_array
from aicon_ros.params import declare_params


class DetectNode(Node):
    """The colour detector node; ValueError on invalid start-up parameters."""

    def __init__(self, **node_kwargs):
        node_kwargs.setdefault("node_name", "aicon_detect")
        super().__init__(**node_kwargs)
        self.p = declare_params(self, DETECT_PARAMS)
        rel = (ReliabilityPolicy.RELIABLE if self.p["qos_reliability"] == "reliable"
               else ReliabilityPolicy.BEST_EFFORT)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.p["qos_depth"],
                         reliability=rel)
        self.pub = self.create_publisher(RegionOfInterest, "detection", 10)
        self.create_subscription(Image, "image", self._on_image, qos)
        self.counts = {"found": 0, "none": 0, "bad_image": 0}
        self.get_logger().info(
            f"image -> detection: hue {self.p['hue']:g} +- {self.p['hue_tolerance']:g} deg, "
            f"saturation >= {self.p['min_saturation']:g}, value >= {self.p['min_value']:g}")

    def _on_image(self, msg):
        roi = RegionOfInterest()  # all zero: no detection
        try:
            rgb = image_array(msg.height, msg.width, msg.encoding, msg.step, msg.data)
        except ValueError as exc:
            self.counts["bad_image"] += 1
            self.get_logger().error(f"image ignored: {exc}", throttle_duration_sec=5.0)
            self.pub.publish(roi)
            return
        box = detect(rgb, self.p)
        if box is None:
            self.counts["none"] += 1
        else:
            self.counts["found"] += 1
            roi.x_offset, roi.y_offset, roi.width, roi.height = box
        self.pub.publish(roi)


def detect_help() -> str:
    from aicon_ros.params import format_help, format_params

    return format_help("aicon-detect", __doc__, [("parameters", format_params(DETECT_PARAMS))])


def main(args: list[str] | None = None) -> int:
    from aicon_ros.params import help_requested
    from aicon_ros.rosutil import run_node

    argv = sys.argv if args is None else args
    if help_requested(argv):
        print(detect_help())
        return 0
    return run_node(DetectNode, argv)


if __name__ == "__main__":
    sys.exit(main())
