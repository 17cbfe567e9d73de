"""The installed packages: ament index entries, data files, executables, package.xml files."""

import os
import sys

import pytest
from rosenv import BIN_DIR, TEST_DIR

ROOT = os.path.dirname(TEST_DIR)


def _share(package):
    pytest.importorskip("ament_index_python")
    from ament_index_python.packages import get_package_share_directory

    return get_package_share_directory(package)


def _files_below(top):
    out = set()
    for root, _dirs, files in os.walk(top):
        if "__pycache__" in root:
            continue
        out |= {os.path.relpath(os.path.join(root, f), top) for f in files
                if not f.endswith(".pyc")}
    return out


@pytest.mark.parametrize("package", ["aicon_ros", "aicon_msgs"])
def test_ament_index_finds_package(package):
    from ament_index_python.packages import get_packages_with_prefixes

    share = _share(package)
    assert os.path.isfile(os.path.join(share, "package.xml"))
    assert package in get_packages_with_prefixes()


def test_aicon_msgs_is_a_registered_interface_package():
    from ament_index_python import get_resource

    content, _prefix = get_resource("rosidl_interfaces", "aicon_msgs")
    listed = {line.strip() for line in content.splitlines() if line.strip()}
    for name in os.listdir(os.path.join(ROOT, "msg_defs", "msg")):
        assert f"msg/{name}" in listed


@pytest.mark.parametrize("package", ["aicon_ros", "aicon_msgs"])
def test_msg_files_installed_unchanged(package):
    src_dir = os.path.join(ROOT, "msg_defs", "msg")
    dst_dir = os.path.join(_share(package), "msg")
    sources = sorted(f for f in os.listdir(src_dir) if f.endswith(".msg"))
    assert sources
    for name in sources:
        with open(os.path.join(src_dir, name)) as a, open(os.path.join(dst_dir, name)) as b:
            assert a.read() == b.read(), f"{package}: stale {name}; run make"


@pytest.mark.parametrize("subdir", ["config", "launch"])
def test_config_and_launch_trees_installed(subdir):
    source = os.path.join(ROOT, subdir)
    installed = _files_below(os.path.join(_share("aicon_ros"), subdir))
    missing = _files_below(source) - installed
    assert not missing, f"not installed (run make): {sorted(missing)}"


def test_installed_python_packages_cover_the_source_tree():
    """find_packages only takes directories with __init__.py: catch a forgotten one."""
    import importlib.metadata as md

    try:
        dist = md.distribution("aicon_ros")
    except md.PackageNotFoundError:
        pytest.skip("aicon_ros is not installed (run make)")
    installed = {str(f) for f in dist.files or []}
    for top in ("aicon_ros", "sim_node"):
        for rel in _files_below(os.path.join(ROOT, top)):
            if rel.endswith(".py"):
                path = f"{top}/{rel}"
                assert path in installed, f"{path} is not installed: missing __init__.py?"


def test_console_scripts_in_venv_bin_and_ros_lib_dir():
    import importlib.metadata as md

    try:
        dist = md.distribution("aicon_ros")
    except md.PackageNotFoundError:
        pytest.skip("aicon_ros is not installed (run make)")
    names = [e.name for e in dist.entry_points if e.group == "console_scripts"]
    assert "aicon-topic" in names
    ros_lib = os.path.join(sys.prefix, "lib", "aicon_ros")
    for name in names:
        assert os.access(os.path.join(BIN_DIR, name), os.X_OK), name
        assert os.access(os.path.join(ros_lib, name), os.X_OK), f"lib/aicon_ros/{name}"


def test_package_xml_files():
    pytest.importorskip("catkin_pkg")
    from catkin_pkg.package import parse_package

    root_pkg = parse_package(os.path.join(ROOT, "package.xml"))
    msgs_pkg = parse_package(os.path.join(ROOT, "msg_defs", "package.xml"))
    assert (root_pkg.name, root_pkg.package_format) == ("aicon_ros", 3)
    assert (msgs_pkg.name, msgs_pkg.package_format) == ("aicon_msgs", 3)
    assert root_pkg.get_build_type() == "ament_python"
    assert msgs_pkg.get_build_type() == "ament_cmake"
    assert "rosidl_interface_packages" in [g.name for g in msgs_pkg.member_of_groups]
    assert "aicon_msgs" in [d.name for d in root_pkg.exec_depends]
    # setup.py and package.xml must agree on the version (colcon uses package.xml's).
    with open(os.path.join(ROOT, "setup.py")) as f:
        assert f'version="{root_pkg.version}"' in f.read()

