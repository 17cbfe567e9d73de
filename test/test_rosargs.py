"""ROS arguments read as rcl reads them (aicon_ros.rosargs), without ROS."""

import pytest

from aicon_ros.rosargs import parse_ros_args, split_ros_args


def test_split_at_the_first_ros_args():
    assert split_ros_args(["record", "-a", "--ros-args", "-p", "use_sim_time:=true"]) == (
        ["record", "-a"], ["--ros-args", "-p", "use_sim_time:=true"])
    assert split_ros_args(["base", "--steps", "5"]) == (["base", "--steps", "5"], [])


def test_parameters_remaps_and_files(tmp_path):
    (tmp_path / "a.yaml").write_text("sim_node:\n  ros__parameters:\n    frame_id: world\n")
    ros = parse_ros_args(["--ros-args", "-p", "stamped:=false", "--param", "rate:=20",
                          "-p", "aicon_node:frame_id:=base", "-p", "name:=", "-r",
                          "cmd_vel:=/robot/cmd_vel", "--remap", "__ns:=/r1", "--log-level",
                          "debug", "--disable-rosout-logs", "--ros-args", "-e", "/enclave",
                          "--params-file", str(tmp_path / "a.yaml"), "--", "extra"])
    assert ros.params == [(None, "stamped", False), (None, "rate", 20),
                          ("aicon_node", "frame_id", "base"), (None, "name", "")]
    assert ros.remap("cmd_vel") == "/robot/cmd_vel" and ros.namespace == "/r1"
    assert ros.params_files == [tmp_path / "a.yaml"] and ros.rest == ["extra"]
    assert ros.param("frame_id", "aicon_node") == "base"
    assert ros.param("frame_id", "sim_node") == "world"  # the node-qualified -p is not its
    assert ros.param("rate", "sim_node") == 20
    assert ros.tokens[:3] == ["--ros-args", "-p", "stamped:=false"]


def test_a_parameter_the_last_p_then_the_later_file_then_the_nodes_own_entry(tmp_path):
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("/**:\n  ros__parameters:\n    rate: 1.0\n    q: {depth: 3}\n"
                 "/r1/aicon_node:\n  ros__parameters:\n    rate: 2.0\n")
    b.write_text("aicon_node:\n  ros__parameters:\n    q:\n      depth: 7\n")
    ros = parse_ros_args(["--ros-args", "--params-file", str(a), "--params-file", str(b)])
    assert ros.param("rate", "aicon_node", "/r1") == 2.0  # the node's entry over /**
    assert ros.param("rate", "aicon_node") == 1.0  # not in /r1: only /** applies
    assert ros.param("q.depth", "aicon_node") == 7  # the later file
    ros = parse_ros_args(["--ros-args", "-p", "rate:=5.0", "--params-file", str(a)])
    assert ros.param("rate", "aicon_node", "/r1") == 5.0  # -p wins whatever its place


@pytest.mark.parametrize("args, message", [
    (["-p"], "needs a value"), (["-p", "rate"], "not NAME:=VALUE"),
    (["-p", "x:=[1,"], "not YAML"), (["--bogus"], "unknown argument"),
])
def test_what_rcl_refuses_is_refused(args, message):
    with pytest.raises(ValueError, match=message):
        parse_ros_args(["--ros-args", *args])
