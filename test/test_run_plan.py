"""aicon-run picks the model that covers a scenario and refuses one that does not (issue 9:
E4 + E5 ran with base, E2 + E6 without obstacle estimators, silently). No ROS: the plan only."""

import pytest

from aicon_ros.tools import run


def plan(*argv):
    ours, ros_args = run.split_ros_args(list(argv))
    return run.make_plan(run.build_parser().parse_args(ours), ros_args)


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
    cmd = plan("e4_fov", "--no-record").commands["aicon_node"]
    assert any(a.startswith("model_params.half_fov:=") for a in cmd), cmd
    [half] = [float(a.split(":=")[1]) for a in cmd if a.startswith("model_params.half_fov:=")]
    sc = plan("e4_fov", "--no-record").scenario
    assert half == pytest.approx(0.5 * float(sc.params.fov))
    assert not any("half_fov" in a for a in plan("base", "--no-record").commands["aicon_node"])


def test_the_trajectory_panel_gets_the_runs_margin_and_field_of_view(tmp_path):
    """run.png's panel: the model's d_safety (or the --ros-args override), the scenario's or the
    camera's half field of view; the recorder writes them into the bag for aicon-analyze."""
    import math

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
    assert plan("e6_obstacles", "--no-record", "--controller", "parallax_only").d_safety is None
