"""aicon_ros.detect, the rules of aicon-detect, on synthetic images: colour range, largest blob,
border, encodings (rendered MuJoCo frames: test_mujoco_world.py)."""

import numpy as np
import pytest

from aicon_ros.detect import DEFAULTS, DETECT_PARAMS, detect, image_array, target_mask
from aicon_ros.params import validate

RED = (230, 20, 20)


def frame(w=80, h=60, background=(110, 110, 110)):
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = background
    return img


def test_defaults_are_valid():
    assert all(validate(p, p.default) is None for p in DETECT_PARAMS)


def test_box_of_a_coloured_disc_is_its_bounding_box():
    img = frame()
    yy, xx = np.mgrid[:60, :80]
    img[(xx - 30) ** 2 + (yy - 25) ** 2 <= 36] = RED  # disc radius 6 at (30, 25)
    assert detect(img) == (24, 19, 13, 13)


def test_the_largest_blob_wins_and_small_ones_are_nothing():
    img = frame()
    img[10:14, 10:14] = RED  # 16 px
    img[30:40, 40:52] = RED  # 120 px
    assert detect(img) == (40, 30, 12, 10)
    small = frame()
    small[20, 20:22] = RED
    assert detect(small) is None  # 2 px < min_pixels 3
    assert detect(small, dict(DEFAULTS, min_pixels=2)) == (20, 20, 2, 1)


def test_cut_by_the_border_or_absent_is_no_detection():
    for rows, cols in [(slice(0, 8), slice(20, 30)), (slice(52, 60), slice(20, 30)),
                       (slice(20, 30), slice(0, 6)), (slice(20, 30), slice(74, 80))]:
        img = frame()
        img[rows, cols] = RED
        assert detect(img) is None
    img = frame()
    img[20:30, 3:9] = RED
    assert detect(img) == (3, 20, 6, 10)
    assert detect(img, dict(DEFAULTS, border_margin=3)) is None
    assert detect(frame()) is None


def test_colour_range_hue_wraps_and_grey_or_dark_is_not_target():
    img = frame(20, 20)
    img[0, 0] = (230, 20, 60)  # hue ~350 deg: still red
    img[0, 1] = (230, 60, 20)  # ~10 deg
    img[0, 2] = (230, 150, 20)  # ~34 deg: orange, outside 20 deg
    img[0, 3] = (200, 180, 180)  # pale: saturation too low
    img[0, 4] = (60, 5, 5)  # too dark
    img[0, 5] = (20, 200, 20)  # green
    m = target_mask(img)
    assert m[0, :6].tolist() == [True, True, False, False, False, False]
    assert target_mask(img, dict(DEFAULTS, hue=120.0))[0, 5]


def test_image_messages_of_every_supported_encoding_read_the_same():
    rgb = np.random.default_rng(0).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    assert np.array_equal(image_array(4, 5, "rgb8", 15, rgb.tobytes()), rgb)
    assert np.array_equal(image_array(4, 5, "bgr8", 15, rgb[..., ::-1].tobytes()), rgb)
    rgba = np.concatenate([rgb, np.full((4, 5, 1), 255, np.uint8)], axis=2)
    assert np.array_equal(image_array(4, 5, "rgba8", 20, rgba.tobytes()), rgb)
    padded = np.zeros((4, 24), np.uint8)  # rows padded to a step of 24 bytes
    padded[:, :15] = rgb.reshape(4, 15)
    assert np.array_equal(image_array(4, 5, "rgb8", 24, padded.tobytes()), rgb)
    assert np.array_equal(image_array(4, 5, "rgb8", 15, list(rgb.tobytes())), rgb)
    grey = image_array(2, 2, "mono8", 2, bytes([9, 9, 9, 9]))
    assert grey.shape == (2, 2, 3) and detect(np.tile(grey, (10, 10, 1))) is None
    with pytest.raises(ValueError, match="16UC1"):
        image_array(4, 5, "16UC1", 10, bytes(40))
    with pytest.raises(ValueError, match="do not hold it"):
        image_array(4, 5, "rgb8", 15, bytes(59))
