"""ament_python package aicon_ros: AICON core, ROS nodes, tools and the simulator node."""

import os
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "aicon_ros"
HERE = os.path.dirname(os.path.abspath(__file__))

# One line per executable. The same names serve `.venv/bin/<name>` (pip) and
# `ros2 run aicon_ros <name>` (colcon, via setup.cfg's lib/aicon_ros script dir).
CONSOLE_SCRIPTS = [
    "aicon-topic = aicon_ros.tools.topic:main",
    "aicon-node = aicon_ros.nodes.aicon_node:main",
    "aicon-run = aicon_ros.tools.run:main",
    "aicon-bag = aicon_ros.bag.cli:main",
    "aicon-analyze = aicon_ros.analysis.cli:main",
    "aicon-sim = sim_node.node:main",
    # behind aicon_ros.errors.guarded: bad input gives one line and exit code 1
    "aicon-experiment = aicon_ros.experiments.cli:console_main",
    "aicon-train = aicon_ros.baselines.train:main",
    "aicon-vision = aicon_ros.nodes.vision_node:main",
    "aicon-param = aicon_ros.tools.param:main",
    "aicon-lifecycle = aicon_ros.tools.lifecycle:main",
    "aicon-detect = aicon_ros.nodes.detect_node:main",
    "aicon-mujoco = aicon_ros.mujoco.node:main",
    "aicon-mujoco-batch = aicon_ros.mujoco.episodes:main",
]


def tree_data_files(top, share_subdir):
    """(install_dir, [files]) pairs for every file below `top`, keeping sub-directories."""
    pairs = []
    for root, _dirs, files in os.walk(os.path.join(HERE, top)):
        files = sorted(f for f in files if not f.endswith((".pyc", "~")))
        if not files:
            continue
        rel = os.path.relpath(root, HERE)
        sub = os.path.relpath(root, os.path.join(HERE, top))
        dest = os.path.normpath(os.path.join("share", PACKAGE, share_subdir, sub))
        pairs.append((dest, [os.path.join(rel, f) for f in files]))
    return sorted(pairs)


data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
    ("share/" + PACKAGE, ["package.xml"]),
    ("share/" + PACKAGE + "/msg", sorted(glob("msg_defs/msg/*.msg"))),
]
data_files += tree_data_files("config", "config")
data_files += tree_data_files("launch", "launch")

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["aicon_ros", "aicon_ros.*", "sim_node", "sim_node.*"]),
    data_files=data_files,
    # the learned baselines' shipped weights (and their training logs), inside the package so
    # that a non-editable install evaluates without training
    package_data={"aicon_ros.baselines": ["weights/*.zip", "weights/*.npz", "weights/*.json",
                                          "weights/*.png"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="aicon_ros maintainers",
    maintainer_email="aicon-ros@example.com",
    description="AICON (adaptive compositions of regularities) on ROS 2 Jazzy with JAX",
    license="MIT",
    python_requires=">=3.10",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
