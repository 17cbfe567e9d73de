"""Colour detector, free of ROS: an RGB image -> the box of the coloured target (the rules of
``aicon-detect``; its output is aicon-vision's input, sensor_msgs/RegionOfInterest).

* **Colour**: a pixel belongs to the target when its HSV colour is within ``hue_tolerance`` of
  ``hue`` (degrees on the colour circle: 0 red, 120 green, 240 blue) with saturation at least
  ``min_saturation`` and value at least ``min_value``. The MuJoCo target is self-lit red
  (aicon_ros/mujoco/scene.py), so shading does not move it out of the range.
* **Blob**: the largest 8-connected region of such pixels (``scipy.ndimage.label``); fewer than
  ``min_pixels`` pixels: no detection. Its box is the smallest rectangle holding it:
  ``(x_offset, y_offset, width, height)``, pixels ``x_offset .. x_offset + width - 1``.
* **Cut by the border**: a box within ``border_margin`` pixels of any image border (0: touching
  it) is no detection: the target may reach beyond the image, its visual angle would be wrong.
* **Image messages**: ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` and ``mono8`` (a grey image
  never holds a saturated colour: no detection); rows may be padded (``step``). Another
  encoding or a size that does not match the data: ValueError naming it.

Why numpy + scipy, not OpenCV: both are already pinned here, the work is a threshold and one
labelling (a few ms at 320 x 240: benchmarks/bench_mujoco.py), and opencv-python-headless would
add a large binary wheel for two calls.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from aicon_ros.params import ParamSpec

P = ParamSpec
DETECT_PARAMS = (
    P("hue", 0.0, "deg: hue of the target's colour (0 red, 120 green, 240 blue)", 0.0, 360.0),
    P("hue_tolerance", 20.0, "deg: largest hue distance of a target pixel from hue", 0.0, 180.0),
    P("min_saturation", 0.6, "smallest HSV saturation of a target pixel", 0.0, 1.0),
    P("min_value", 0.35, "smallest HSV value (brightness) of a target pixel", 0.0, 1.0),
    P("min_pixels", 3, "px: a smaller blob is no detection", 1, 10**8),
    P("border_margin", 0, "px: a box this close to the image border is cut: no detection",
      0, 10000),
    P("qos_reliability", "best_effort", "image subscription: 'best_effort' (sensor data) or "
      "'reliable'", choices=("best_effort", "reliable")),
    P("qos_depth", 2, "image subscription queue depth", 1, 1000),
)
DETECT_PARAMS = tuple(replace(p, read_only=True) for p in DETECT_PARAMS)  # start-up only
DEFAULTS = {p.name: p.default for p in DETECT_PARAMS}
CHANNELS = {"rgb8": (3, (0, 1, 2)), "bgr8": (3, (2, 1, 0)), "rgba8": (4, (0, 1, 2)),
            "bgra8": (4, (2, 1, 0)), "mono8": (1, (0, 0, 0))}
_EIGHT = np.ones((3, 3), dtype=bool)


def image_array(height: int, width: int, encoding: str, step: int, data) -> np.ndarray:
    """An (height, width, 3) uint8 RGB view of an image message's fields."""
    if encoding not in CHANNELS:
        raise ValueError(f"image encoding {encoding!r} not supported (supported: "
                         f"{', '.join(CHANNELS)})")
    n, order = CHANNELS[encoding]
    try:
        buf = np.frombuffer(data, dtype=np.uint8)  # bytes, array.array (rclpy), memoryview
    except TypeError:
        buf = np.asarray(data, dtype=np.uint8).ravel()  # a list of ints
    if height <= 0 or width <= 0 or step < width * n or buf.size < height * step:
        raise ValueError(f"image {width}x{height} {encoding}, step {step}: {buf.size} bytes "
                         "do not hold it")
    rows = buf[:height * step].reshape(height, step)[:, :width * n].reshape(height, width, n)
    return rows[:, :, list(order)]


def target_mask(rgb: np.ndarray, cfg: dict = DEFAULTS) -> np.ndarray:
    """(H, W) bool: pixels of the target's colour (see the module docstring). Value and
    saturation are tested on the whole image in uint8; the hue only where those pass."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    hi = np.maximum(np.maximum(r, g), b)
    chroma = hi - np.minimum(np.minimum(r, g), b)  # uint8: hi >= lo
    levels = np.arange(256)
    need = np.maximum(np.ceil(cfg["min_saturation"] * levels - 1e-9), 1).astype(np.uint8)
    ok = (hi >= math.ceil(cfg["min_value"] * 255.0 - 1e-9)) & (chroma >= need[hi])
    rows, cols = np.nonzero(ok)
    if rows.size == 0:
        return ok
    pr, pg, pb = (x[rows, cols].astype(np.float32) for x in (r, g, b))
    ph, c = hi[rows, cols], chroma[rows, cols].astype(np.float32)
    hue = np.where(ph == r[rows, cols], ((pg - pb) / c) % 6.0,
                   np.where(ph == g[rows, cols], (pb - pr) / c + 2.0, (pr - pg) / c + 4.0)) * 60.0
    dist = np.abs((hue - cfg["hue"] + 180.0) % 360.0 - 180.0)
    ok[rows, cols] = dist <= cfg["hue_tolerance"]
    return ok


def detect(rgb: np.ndarray, cfg: dict = DEFAULTS) -> tuple[int, int, int, int] | None:
    """The target's box ``(x_offset, y_offset, width, height)`` in ``rgb`` ((H, W, 3) uint8),
    or None: not found, too small, or cut by the border."""
    from scipy import ndimage

    mask = target_mask(rgb, cfg)
    rows_any, cols_any = mask.any(axis=1), mask.any(axis=0)
    if not rows_any.any():
        return None
    r0, r1 = np.flatnonzero(rows_any)[[0, -1]]
    c0, c1 = np.flatnonzero(cols_any)[[0, -1]]
    labels, n = ndimage.label(mask[r0:r1 + 1, c0:c1 + 1], structure=_EIGHT)  # the crop only
    sizes = np.bincount(labels.ravel())[1:]
    best = int(np.argmax(sizes))
    if sizes[best] < cfg["min_pixels"]:
        return None
    rows, cols = ndimage.find_objects(labels, max_label=best + 1)[best]
    x0, x1, y0, y1 = c0 + cols.start, c0 + cols.stop, r0 + rows.start, r0 + rows.stop
    h, w = mask.shape
    m = cfg["border_margin"]
    if x0 <= m or y0 <= m or x1 >= w - m or y1 >= h - m:
        return None  # cut by the border
    return int(x0), int(y0), int(x1 - x0), int(y1 - y0)
