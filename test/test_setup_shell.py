"""Hand use of the venv: a shell that has only sourced `.venv/bin/activate` (no other variable
set, started from outside the source tree) runs every console script and imports rclpy and
aicon_msgs; the nodes' --help lists every parameter of their tables without starting ROS."""

import importlib.metadata as md
import os
import subprocess
import sys
import tempfile

import pytest

VENV = sys.prefix
SCRIPTS = sorted(e.name for e in md.distribution("aicon_ros").entry_points
                 if e.group == "console_scripts")


def _clean_env(**extra) -> dict:
    """What a fresh login shell has: no AMENT_PREFIX_PATH, no ROS variable, no venv."""
    env = {"HOME": os.environ.get("HOME", "/root"), "PATH": "/usr/bin:/bin", "LANG": "C.UTF-8"}
    env.update(extra)
    return env


def _activated(command: str, timeout: float = 60.0, **extra) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", f"source {VENV}/bin/activate && {command}"],
                          env=_clean_env(**extra), cwd=tempfile.gettempdir(),
                          capture_output=True, text=True, timeout=timeout)


def test_activate_alone_makes_the_venv_the_ros_prefix():
    out = _activated('echo "$AMENT_PREFIX_PATH"; python -c "import rclpy, aicon_msgs.msg; '
                     'from aicon_ros.config import find_config; '
                     'print(find_config(\'scenarios\', \'base\'))"')
    assert out.returncode == 0, out.stderr
    prefix, scenario = out.stdout.split()
    assert prefix == VENV
    assert scenario.startswith(VENV)  # the installed share dir, not the source tree


@pytest.mark.parametrize("name", SCRIPTS)
def test_console_script_help_exits_zero(name):
    out = _activated(f"{name} --help")
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.startswith("usage:")
    assert "Traceback" not in out.stderr


def _listed(text: str, names) -> list[str]:
    return [n for n in names if f"\n  {n} (" not in text]


def test_node_help_lists_every_parameter_with_type_default_range():
    from aicon_ros.nodes.params import MODEL_PARAMS, NODE_PARAMS
    from sim_node.node import SIM_PARAMS

    node = _activated("aicon-node --help").stdout
    assert not _listed(node, [p.name for p in NODE_PARAMS])
    assert not _listed(node, ["model_params." + p.name for p in MODEL_PARAMS])
    assert "  input_timeout (double, default 0.5, range [0.01, 3600], runtime)" in node
    sim = _activated("aicon-sim --help").stdout
    assert not _listed(sim, [p.name for p in SIM_PARAMS])
    assert "  seed (int, default -1, range [-1, 2147483647], read-only)" in sim
    assert "e4_fov" in sim  # the scenarios that resolve from the installed package
    from aicon_ros.vision import VISION_PARAMS

    vision = _activated("aicon-vision --help").stdout
    assert not _listed(vision, [p.name for p in VISION_PARAMS])


def test_nodes_run_a_lockstep_episode_from_the_activated_shell(activated_run):
    """aicon-run (aicon-node, aicon-sim, aicon-vision, the recorder) from the activated shell:
    the lock-step episode completes and is recorded."""
    import json

    summary = json.loads((activated_run / "summary.json").read_text())
    assert summary["steps"] >= 300 and summary["ok"], summary
    assert (activated_run / "bag" / "metadata.yaml").is_file()
