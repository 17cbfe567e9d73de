"""aicon_ros.vision, the rules of aicon-vision, without ROS: pinhole geometry, distortion, box
<-> angles, noise, rate filter, pairing of header-less boxes with their frames."""

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from aicon_ros.params import validate
from aicon_ros.vision import (
    VISION_PARAMS,
    FramePairer,
    Pinhole,
    RateFilter,
    VisionFrontEnd,
    measurement_channels,
)

CFG = {p.name: p.default for p in VISION_PARAMS}
CAM = Pinhole.from_fov(1280, 720, math.radians(120.0))


def roi(box):
    x, y, w, h = box
    return NS(x_offset=x, y_offset=y, width=w, height=h)


def test_defaults_are_valid():
    assert all(validate(p, p.default) is None for p in VISION_PARAMS)


def test_pinhole_from_fov_opening_and_axis():
    assert CAM.half_fov() == pytest.approx(math.radians(60.0))
    assert CAM.bearing(CAM.cx, CAM.cy) == pytest.approx(0.0)
    assert CAM.bearing(0.0, CAM.cy) > 0.0  # left of the image is left of the robot (REP-103)


@pytest.mark.parametrize("theta", [-0.9, -0.3, 0.0, 0.2, 0.8])
@pytest.mark.parametrize("phi", [0.05, 0.2, 0.6])
def test_box_of_a_target_measures_back_its_angles(theta, phi):
    box = CAM.box(theta, phi)
    if abs(theta) + phi / 2 >= CAM.half_fov():
        assert box is None or CAM.measure(roi(box), 0.0) is not None
        return
    th, ph, var_th, var_ph = CAM.measure(roi(box), 1.0)
    # rounding to whole pixels: at most half a pixel per edge
    px = CAM.bearing(box[0] - 0.5, CAM.cy) - CAM.bearing(box[0] + 0.5, CAM.cy)
    assert abs(th - theta) <= 0.5 * px + 1e-12
    assert abs(ph - phi) <= 1.0 * px + 1e-12
    assert 0.0 < var_th < var_ph


def test_reported_variances_match_the_scatter_of_noisy_boxes():
    rng = np.random.default_rng(3)
    sigma = 2.0
    samples = []
    for _ in range(3000):
        box = CAM.box(0.3, 0.2, rng.normal(0.0, sigma, 2))
        samples.append(CAM.measure(roi(box), sigma))
    s = np.array(samples)
    assert np.var(s[:, 0]) == pytest.approx(np.mean(s[:, 2]), rel=0.15)
    assert np.var(s[:, 1]) == pytest.approx(np.mean(s[:, 3]), rel=0.15)


def test_truncated_empty_and_narrow_boxes_are_no_detection():
    assert CAM.measure(roi((0, 300, 40, 40)), 1.0) is None  # touches the left border
    assert CAM.measure(roi((1250, 300, 30, 40)), 1.0) is None  # reaches the right border
    assert CAM.measure(roi((600, 300, 0, 0)), 1.0) is None
    assert CAM.measure(roi((600, 300, 3, 10)), 1.0, min_width=5) is None
    assert CAM.measure(roi((20, 300, 40, 40)), 1.0, border_margin=30) is None
    assert CAM.box(1.2, 0.2) is None  # outside the 120 degree opening


def test_distortion_is_inverted_and_camera_info_round_trips():
    cam = Pinhole(640, 480, 400.0, 410.0, 320.5, 239.0, (-0.2, 0.05, 0.001, -0.002, 0.01))
    for x, y in [(0.0, 0.0), (0.3, -0.2), (-0.6, 0.4)]:
        assert cam.normalise(*cam.pixel(x, y)) == pytest.approx((x, y), abs=1e-9)
    info = _camera_info_obj()
    CAM.fill_camera_info(info, 2_500_000_000, "camera_optical")
    back, warning = Pinhole.from_camera_info(info)
    assert warning is None and back == CAM
    info.distortion_model, info.d = "equidistant", [0.1, 0.0, 0.0, 0.0]
    back, warning = Pinhole.from_camera_info(info)
    assert "not supported" in warning and back.d == ()
    info.k = [0.0] * 9
    with pytest.raises(ValueError):
        Pinhole.from_camera_info(info)


def _camera_info_obj():
    return NS(header=NS(stamp=NS(sec=0, nanosec=0), frame_id=""), width=0, height=0,
              distortion_model="", d=[], k=[], r=[], p=[])


def test_rate_filter_follows_a_ramp_and_restarts_after_a_gap():
    f = RateFilter(process_noise=1.0, prior_std=3.0, max_gap=0.5)
    rate = None
    for k in range(60):
        t = 0.05 * k
        rate, var = f.update(t, 0.1 + 0.4 * t, 1e-6)
    assert rate == pytest.approx(0.4, abs=1e-3) and var < 0.05
    rate, var = f.update(10.0, 0.0, 1e-6)  # 7 s later: a new start
    assert rate == 0.0 and var == pytest.approx(9.0)


def test_frame_pairer_box_before_or_after_its_frame_and_timeout():
    p = FramePairer(timeout=0.1)
    assert p.on_info(100, 0.0) == []
    assert p.on_box("a") == [(100, "a")]
    assert p.on_box("b") == []  # before its frame's CameraInfo: held
    assert p.on_info(200, 0.1) == [(200, "b")]
    assert p.on_info(300, 0.2) == []
    assert p.on_info(300, 0.21) == []  # the same CameraInfo again: still waiting
    assert p.on_timer(0.25) == [] and p.on_timer(0.31) == [(300, None)]
    assert p.on_info(400, 0.4) == [] and p.on_info(500, 0.45) == [(400, None)]


def test_front_end_visible_lost_resent_out_of_order():
    fe = VisionFrontEnd(CAM, CFG)
    box = roi(CAM.box(0.2, 0.3))
    first = fe.process(1_000_000_000, box)
    assert first["visible"] and first["target/theta"] == pytest.approx(0.2, abs=0.01)
    assert fe.process(1_000_000_000, None) is first  # re-send of the frame: same output
    assert fe.process(900_000_000, box) is None  # older: dropped
    lost = fe.process(1_050_000_000, None)
    assert lost == {"visible": False}
    values, mask = measurement_channels(lost)
    assert not any(mask.values()) and math.isnan(values["target/theta"])
    values, mask = measurement_channels(first)
    assert all(mask.values()) and values["target/phi:var"] > 0.0
    assert fe.counts == {"visible": 1, "lost": 1, "resent": 1, "out_of_order": 1,
                         "time_reset": 0}


def test_front_end_takes_a_restarted_camera_clock_after_reset_after_older_stamps():
    fe = VisionFrontEnd(CAM, dict(CFG, reset_after_out_of_order=3))
    box = roi(CAM.box(0.2, 0.3))
    for k in range(10):  # a first camera run up to 1.45 s; the rate filter is warm
        fe.process(1_000_000_000 + k * 50_000_000, box)
    # the camera restarts at 1 s: two frames dropped, the third is the new time base
    assert fe.process(1_000_000_000, box) is None
    assert fe.process(1_050_000_000, box) is None
    again = fe.process(1_100_000_000, box)
    assert again["visible"] and fe.counts["time_reset"] == 1 and fe.counts["out_of_order"] == 2
    assert again["target/theta_dot:var"] == pytest.approx(CFG["rate_prior_std"] ** 2)
    assert fe.process(1_150_000_000, box)["visible"]  # and goes on from there
    # older stamps that are not in a row do not add up to a reset
    fe.process(1_000_000_000, box)
    fe.process(1_200_000_000, box)
    fe.process(1_000_000_000, box)
    assert fe.counts["time_reset"] == 1 and fe.counts["out_of_order"] == 4


def test_params_yaml_has_every_key_commented_with_the_declared_default():
    import yaml

    from aicon_ros.config import find_config

    path = find_config("params", "aicon_vision")
    text = path.read_text().splitlines()
    values = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
    assert set(values) == {p.name for p in VISION_PARAMS}
    for spec in VISION_PARAMS:
        assert values[spec.name] == spec.default, spec.name
        i = next(k for k, line in enumerate(text) if line.strip().startswith(f"{spec.name}:"))
        assert text[i - 1].strip().startswith("#"), f"{spec.name} has no comment"


def test_vision_graph_holds_the_desired_distance(activated_run):
    """`aicon-run base --vision`: sim camera (120 degrees) -> aicon-vision -> aicon_node (E4
    model) holds d* within the scenario's bound, on measurements that came through the camera."""
    import json

    import yaml

    summary = json.loads((activated_run / "summary.json").read_text())
    assert summary["model"] == "e4_fov"
    assert summary["mean_abs_error_last"] < 0.5, summary
    meta = yaml.safe_load((activated_run / "bag" / "metadata.yaml").read_text())
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]}
    assert counts["/camera/detection"] >= 300 and counts["/visual_measurements"] >= 300
    log = (activated_run / "vision.log").read_text()
    assert "camera 1280x720, horizontal opening 120.0 deg" in log
