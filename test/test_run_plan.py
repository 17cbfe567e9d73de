"""aicon-run's plan without ROS (aicon_ros.tools.plan): the model that covers a scenario, and
one that does not refused (issue 9: E4 + E5 ran with base, E2 + E6 without obstacle
estimators, silently); the processes, their order, parameters and readiness; what the plan
reads of the ROS arguments."""

import math

import pytest

from aicon_ros.tools import run


def plan(*argv):
    return run.plan_from_argv(list(argv))[0]


@pytest.mark.parametrize("scenario, model", [("base", "base"), ("e2_e6", "e2_e6"),
                                             ("e4_e5", "e4_e5"), ("moving_target", "base"),
                                             ("e1_accel_no_vel", "e1_accel_no_vel")])
def test_the_covering_model_is_chosen(scenario, model):
    assert plan(scenario, "--no-record").model == model


def test_a_model_missing_a_feature_is_refused_naming_it(capsys):
    with pytest.raises(ValueError, match="obstacles: scenario 3, model estimates 0"):
        plan("e2_e6", "--model", "e2_diffdrive")
    assert run.main(["e4_e5", "--model", "base", "--no-record"]) == 2
    err = capsys.readouterr().err
    assert "does not cover" in err and "field of view" in err and "camera" in err, err
    # explicit override
    assert plan("e2_e6", "--model", "e2_diffdrive", "--allow-mismatch").model == "e2_diffdrive"


def test_the_field_of_view_comes_from_the_scenario():
    p = plan("e4_fov", "--no-record")
    half = p.process("aicon_node").params["model_params.half_fov"]
    assert half == pytest.approx(0.5 * float(p.scenario.params.fov))
    assert f"model_params.half_fov:={half!r}" in p.commands["aicon_node"]
    assert "model_params.half_fov" not in plan("base", "--no-record").process("aicon_node").params


def test_the_trajectory_panel_gets_the_runs_margin_and_field_of_view(tmp_path):
    """run.png's panel: the model's d_safety (or the --ros-args override), the scenario's or the
    camera's half field of view; the recorder writes them into the bag for aicon-analyze."""
    from aicon_ros.core import load_spec

    margin = float(load_spec("e6_obstacles").params["d_safety"])
    p = plan("e6_obstacles", "--out", str(tmp_path / "a"))
    assert (p.d_safety, p.half_fov) == (margin, None)
    assert p.record  # aicon-bag is installed next to the tests' interpreter
    rec = p.commands["recorder"]
    custom = [rec[i + 1] for i, a in enumerate(rec) if a == "--custom"]
    expected = {f"d_safety={margin:g}", "half_fov=none", f"scenario_file={p.scenario_path}"}
    assert expected <= set(custom)
    assert plan("e6_obstacles", "--no-record", "--ros-args", "-p",
                "model_params.d_safety:=0.9").d_safety == 0.9
    assert plan("e4_fov", "--no-record").half_fov == pytest.approx(math.radians(45.0))
    p = plan("base", "--no-record", "--vision", "--camera-fov", "100")
    assert (p.d_safety, p.half_fov) == (None, pytest.approx(math.radians(50.0)))
    assert p.process("aicon_node").params["model_params.half_fov"] == p.half_fov
    assert plan("e6_obstacles", "--no-record", "--controller", "parallax_only").d_safety is None


def test_processes_start_in_order_each_with_what_says_it_is_up(tmp_path):
    p = plan("base", "--vision", "--out", str(tmp_path))
    assert [q.name for q in p.processes] == ["recorder", "aicon_node", "vision", "sim_node"]
    rec, node, vision, sim = p.processes
    assert rec.ready.file == p.ready_file
    assert "/cmd_vel" in node.ready.topics and vision.ready.topics == ("/visual_measurements",)
    assert sim.ready is None  # the episode_end is waited for instead
    assert sim.remaps == {"visual_measurements": "sim/visual_measurements"}
    assert sim.params["start_subscribers"] == 2 and node.params["use_sim_time"] is True
    assert plan("base", "--no-record").process("sim_node").params["start_subscribers"] == 1


def test_the_users_ros_arguments_go_to_aicon_node_last(tmp_path):
    p = plan("base", "--out", str(tmp_path), "--ros-args", "-p", "model_params.d_desired:=8.0",
             "-p", "stamped:=false")
    cmd = p.commands["aicon_node"]
    assert cmd[-4:] == ["-p", "model_params.d_desired:=8.0", "-p", "stamped:=false"]
    assert cmd.index("model_params.d_desired:=10.0") < cmd.index("model_params.d_desired:=8.0")
    assert "/cmd_vel:geometry_msgs/msg/Twist" in p.commands["recorder"]  # stamped: false
    for other in ("recorder", "sim_node"):
        assert "stamped:=false" not in p.commands[other]


def test_stamped_and_the_margin_are_read_from_a_params_file_too(tmp_path):
    params = tmp_path / "node.yaml"
    params.write_text("aicon_node:\n  ros__parameters:\n    stamped: false\n"
                      "    model_params:\n      d_safety: 1.25\n")
    p = plan("e6_obstacles", "--out", str(tmp_path / "o"), "--ros-args", "--params-file",
             str(params))
    assert "/cmd_vel:geometry_msgs/msg/Twist" in p.commands["recorder"] and p.d_safety == 1.25
    p = plan("e6_obstacles", "--out", str(tmp_path / "o"), "--ros-args", "--params-file",
             str(params), "-p", "stamped:=true", "-p", "model_params.d_safety:=0.5")
    assert "/cmd_vel:geometry_msgs/msg/TwistStamped" in p.commands["recorder"]
    assert p.d_safety == 0.5  # -p wins over the file


def test_a_namespace_in_the_ros_arguments_is_the_graphs():
    p = plan("base", "--no-record", "--ros-args", "-r", "__ns:=/r2")
    assert p.namespace == "/r2" and p.process("sim_node").namespace == "/r2"
    assert p.process("aicon_node").params["use_sim_time"] is False  # /clock is global
    with pytest.raises(ValueError, match="disagree"):
        plan("base", "--no-record", "--namespace", "r1", "--ros-args", "-r", "__ns:=/r2")
    with pytest.raises(ValueError, match="unknown argument"):
        plan("base", "--no-record", "--ros-args", "-x")


def test_the_plan_needs_no_ros():
    import subprocess
    import sys

    code = ("import sys; from aicon_ros.tools.plan import make_plan; "
            "make_plan('e4_fov', vision=True, record=False); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosidl_runtime_py', 'aicon_msgs', 'std_msgs')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert out.strip() == "[]"


def test_the_demo_runs_aicon_node_with_contributions():
    # `make demo` = aicon-run $(DEMO_ARGS): the plot's contributions panel needs them on
    import os
    import shlex
    import subprocess

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run(["make", "-s", "--no-print-directory", "-C", root,
                          "--eval=_demo_args: ; @echo $(DEMO_ARGS)", "_demo_args"],
                         capture_output=True, text=True, timeout=60)
    args = shlex.split(out.stdout)
    assert args and args[0] == "base", (out.stdout, out.stderr)
    assert plan(*args, "--no-record").process("aicon_node").params["contributions"] is True
    assert "contributions" not in plan("base", "--no-record").process("aicon_node").params
    with pytest.raises(ValueError, match="no regularities"):
        plan("base", "--controller", "ppo", "--contributions", "--no-record")
