# aicon_vision parameters (a ROS 2 params file):
#   aicon-vision --ros-args --params-file config/aicon_vision.yaml
# Every key is declared with type, description and range; all are read at start-up only.
/**:
  ros__parameters:
    # px: std of each box edge (the detector's noise; rounding to whole pixels is added). Range
    # [0, 1000].
    pixel_noise: 1.0
    # boxes are on the rectified image (use P, no distortion); false: on the raw image
    # (undistorted with K and D).
    rectified: false
    # px: a box this close to the image border is truncated: not visible. Range [0, 10000].
    border_margin: 0
    # px: narrower boxes are no detection. Range [1, 10000].
    min_box_width: 1
    # rad/s^1.5: white-noise acceleration of the angles in the rate filter (higher follows turns
    # faster, lower smooths more). Range [1e-06, 1e+06].
    rate_process_noise: 20.0
    # rad/s: rate uncertainty when the rate filter (re)starts. Range [1e-06, 1e+06].
    rate_prior_std: 3.0
    # s between detections (by stamp) after which the rate filter restarts. Range [0.001, 3600].
    max_gap: 0.5
    # s (wall): a frame without a box after this long is published as not visible. Range [0.001,
    # 60].
    detection_timeout: 0.1
    # frame_id of the published measurements (the robot body frame).
    frame_id: base_link
    # input subscriptions: 'best_effort' (sensor data) or 'reliable'.
    qos_reliability: best_effort
    # input subscription queue depth. Range [1, 1000].
    qos_depth: 5
    # consecutive older frame stamps after which the camera counts as restarted (new time base,
    # rate filters restart). Range [1, 100000].
    reset_after_out_of_order: 5
