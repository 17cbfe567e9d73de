"""The message adapter (aicon_ros.messages): what sim_node publishes is what aicon_node's intake
(and the offline re-filter, which uses the same intake) hands to the core."""

import math
from dataclasses import fields

import numpy as np
import pytest
from rosenv import require

from aicon_ros import messages as msgs
from aicon_ros.nodes.inputs import MeasurementAssembler, required_topics_for
from aicon_ros.nodes.runtime import channel_dicts

MS = 1_000_000


def _world_observation(scenario, seed=3):
    jax = require("jax")
    from sim_node import world as W
    from sim_node.scenario import load_scenario, resolve_scenario_path

    sc = load_scenario(resolve_scenario_path(scenario))
    state = W.init_world(jax.random.PRNGKey(seed), sc.params)
    meas, mask = jax.device_get(W.observe(state, sc.params))
    return meas, mask, W.n_obstacles(sc.params)


def _published(topic, meas, mask, prefixes):
    """The message sim_node builds for one object topic, and its items' class."""
    aicon_msgs = require("aicon_msgs.msg")
    arr_cls, item_cls = {msgs.VISUAL: (aicon_msgs.VisualMeasurementArray,
                                       aicon_msgs.VisualMeasurement),
                         msgs.CAMERA: (aicon_msgs.CameraMeasurementArray,
                                       aicon_msgs.CameraMeasurement)}[topic]
    arr = arr_cls()
    msgs.set_header(arr.header, 7 * MS, "base_link")
    msgs.fill_objects(arr, item_cls, topic, prefixes, meas, mask)
    return arr


@pytest.mark.parametrize("scenario,topic", [("e6_obstacles", msgs.VISUAL),
                                            ("e5_camera", msgs.CAMERA)])
def test_world_to_message_to_intake_keeps_values_and_variances(scenario, topic):
    meas, mask, n_obs = _world_observation(scenario)
    prefixes = ["target"] + [f"obstacle{i}" for i in range(n_obs)]
    chans = [f"{p}/{ch.name}" for p in prefixes for ch in msgs.OBJECT_CHANNELS[topic]]
    assert any(mask[c] for c in chans), "nothing visible: the test would check nothing"
    arr = _published(topic, meas, mask, prefixes)
    assert msgs.header_ns(arr) == 7 * MS and len(arr.measurements) == len(prefixes)

    asm = MeasurementAssembler({c: np.size(meas[c]) for c in chans}, required_topics=(topic,))
    asm.add(topic, msgs.header_ns(arr), 1, msgs.measurement_values(topic, arr))
    taken = asm.take(asm.complete_stamp())
    assert taken.stamp == 7 * MS
    got, valid = channel_dicts(asm.channels, taken.z, taken.var, taken.valid)
    for c in chans:
        assert valid[c] == bool(mask[c]), c
        if not mask[c]:
            continue
        value = meas[c]
        if c.endswith("/theta"):
            value = math.remainder(float(value), 2 * math.pi)  # the intake wraps bearings
        np.testing.assert_allclose(got[c], value, rtol=1e-12, atol=1e-15, err_msg=c)
        # a pair carries one variance: the larger, for both entries
        np.testing.assert_allclose(got[c + msgs.VAR_SUFFIX],
                                   np.broadcast_to(np.max(meas[c + msgs.VAR_SUFFIX]),
                                                   np.shape(value)), rtol=1e-12, err_msg=c)


def test_invisible_object_carries_nan_and_no_variance():
    meas, mask, _ = _world_observation("base")
    mask = dict(mask, **{"target/theta": False})
    (item,) = _published(msgs.VISUAL, meas, mask, ["target"]).measurements
    assert not item.visible and math.isnan(item.bearing) and item.bearing_variance == 0.0


def test_channel_table_covers_every_value_field_of_the_items():
    aicon_msgs = require("aicon_msgs.msg")
    items = {msgs.VISUAL: aicon_msgs.VisualMeasurement, msgs.CAMERA: aicon_msgs.CameraMeasurement}
    for topic, item in items.items():
        doubles = {f for f, t in item.get_fields_and_field_types().items() if t == "double"}
        chans = msgs.OBJECT_CHANNELS[topic]
        table = {f for ch in chans for f in ch.fields} | {ch.variance for ch in chans}
        assert table == doubles, topic
        plain = [f.name for f in fields(msgs.PLAIN_OBJECT[topic])]
        assert plain[:3] == ["object_id", "kind", "visible"] and set(plain[3:]) == doubles


def test_var_suffix_is_the_core_and_world_one():
    require("jax")
    from aicon_ros.core.measurements import VAR_SUFFIX as CORE
    from sim_node.world import VAR_SUFFIX as WORLD

    assert msgs.VAR_SUFFIX == CORE == WORLD


def test_stamps_in_integer_nanoseconds():
    builtin = require("builtin_interfaces.msg")
    t = builtin.Time()
    for ns in (0, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789):
        msgs.set_stamp(t, ns)
        assert msgs.stamp_ns(t) == ns and 0 <= t.nanosec < 1_000_000_000


@pytest.mark.parametrize("actuation,values", [("velocity", [1.0, -2.0, 0.5]),
                                              ("acceleration", [0.1, 0.2, -0.3]),
                                              ("diffdrive", [1.5, -1.5])])
def test_command_round_trip(actuation, values):
    geometry = require("geometry_msgs.msg")
    aicon_msgs = require("aicon_msgs.msg")
    cls = {"velocity": geometry.TwistStamped, "acceleration": geometry.AccelStamped,
           "diffdrive": aicon_msgs.WheelCommandStamped}[actuation]
    assert msgs.COMMANDS[actuation][1].endswith("/" + cls.__name__)
    msg = cls()
    msgs.fill_command(msg, actuation, values, 5 * MS, "base_link")
    assert msgs.command_values(msg) == (5 * MS, values)
    assert msg.header.frame_id == "base_link"
    plain = geometry.Twist()
    msgs.fill_command(plain, "velocity", [1.0, 2.0, 3.0], 5 * MS, "base_link")
    assert msgs.command_values(plain) == (0, [1.0, 2.0, 3.0])  # unstamped


def test_actuation_for_action_labels():
    assert msgs.actuation_for(("vx", "vy", "wz")) == "velocity"
    assert msgs.actuation_for(("ax", "ay", "alpha")) == "acceleration"
    assert msgs.actuation_for(("v_left", "v_right")) == "diffdrive"
    with pytest.raises(ValueError, match="no command message"):
        msgs.actuation_for(("x",))


def test_beliefs_round_trip_and_lookup():
    aicon_msgs = require("aicon_msgs.msg")
    arr = aicon_msgs.EstimatorBeliefArray()
    cov = np.diag([0.25, 4.0, 9.0])
    msgs.fill_beliefs(arr, aicon_msgs.EstimatorBelief, 3 * MS, "base_link",
                      {"robot": ("vx",), "target": ("theta", "d", "r")},
                      {"robot": (np.array([1.0]), np.eye(1)),
                       "target": (np.array([0.1, 12.0, 1.0]), cov)})
    assert msgs.header_ns(arr) == 3 * MS and [b.name for b in arr.beliefs] == ["robot", "target"]
    assert msgs.belief_entry(arr, "target", "d") == (12.0, 2.0)
    assert msgs.belief_entry(arr, "target", "phi") is None
    assert msgs.belief_entry(arr, "nobody", "d") is None


def test_required_topics_follow_the_channels():
    assert required_topics_for(["vel", "target/theta", "target/phi"]) == (
        msgs.VELOCITY, msgs.VISUAL)
    assert required_topics_for(["vel", "target/edges", "target/vel"]) == (
        msgs.VELOCITY, msgs.CAMERA, msgs.TARGET_VELOCITY)
    assert required_topics_for(["obstacle2/theta_dot"]) == (msgs.VISUAL,)
