"""Every console script on bad input (issue 35): a malformed, truncated or missing bag, bag
metadata, scenario, model or parameter file gives one line on stderr that names the file and
what is wrong, no traceback, and a non-zero exit. The installed scripts, as a user runs them;
plus the one-line rules of aicon_ros/errors.py and rosargs.check_params_file without ROS."""

from __future__ import annotations

import os
import shutil
import subprocess

import pytest
import yaml
from rosenv import TEST_DIR, ros_env, script

from aicon_ros.errors import InputError, reading, summary
from aicon_ros.rosargs import check_params_file

REPO = os.path.dirname(TEST_DIR)


def console_scripts() -> list[str]:
    import ast

    tree = ast.parse(open(os.path.join(REPO, "setup.py")).read())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and node.targets[0].id == "CONSOLE_SCRIPTS":
            return [entry.split("=")[0].strip() for entry in ast.literal_eval(node.value)]
    raise AssertionError("no CONSOLE_SCRIPTS in setup.py")


def _flow_cut(text):
    """Just inside the first flow collection (outside a comment) past 30 % of a YAML file: a
    truncation no YAML parser accepts, whatever the file's comments (a cut at a line end, or
    at a fixed share of the file, can leave valid YAML)."""
    offset = 0
    for line in text.splitlines(keepends=True):
        code = line.split("#")[0]
        opening = [i for i in (code.find("["), code.find("{")) if i >= 0]
        if offset >= len(text) * 0.3 and opening:
            return offset + min(opening) + 1
        offset += len(line)
    raise AssertionError("no flow list or mapping past 30 % of the file: pick another cut")


@pytest.fixture(scope="module")
def bad(tmp_path_factory):
    """Bad inputs of each kind, named by what is wrong with them."""
    root = tmp_path_factory.mktemp("bad")
    files = {}
    for name, path in (("truncated_model", ("models", "base.yaml")),
                       ("truncated_scenario", ("scenarios", "base.yaml"))):
        text = open(os.path.join(REPO, "config", *path)).read()
        files[name] = root / f"{name}.yaml"
        files[name].write_text(text[:_flow_cut(text)])
    files["malformed_params"] = root / "malformed_params.yaml"
    files["malformed_params"].write_text("/**:\n  ros__parameters:\n    rate: [1, 2\n")
    files["flat_params"] = root / "flat_params.yaml"
    files["flat_params"].write_text("rate: 5.0\n")  # no NODE: ros__parameters
    files["missing"] = root / "missing.yaml"
    files["out"] = root / "out"  # where a tool would write, had it got that far
    sample = os.path.join(REPO, "bags", "base_300")
    files["truncated_bag"] = root / "truncated_bag"
    shutil.copytree(sample, files["truncated_bag"])
    mcap = files["truncated_bag"] / "bag.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    files["bag_without_start"] = root / "bag_without_start"
    shutil.copytree(sample, files["bag_without_start"])
    meta = files["bag_without_start"] / "metadata.yaml"
    doc = yaml.safe_load(meta.read_text())
    del doc["rosbag2_bagfile_information"]["starting_time"]
    meta.write_text(yaml.safe_dump(doc))
    files["broken_metadata"] = root / "broken_metadata"
    shutil.copytree(sample, files["broken_metadata"])
    (files["broken_metadata"] / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    return files


# (console script, its arguments, the file the error must name, what it must say)
CASES = [
    ("aicon-topic", ["echo", "/x", "--ros-args", "--params-file", "{malformed_params}"],
     "malformed_params", "not valid YAML"),
    ("aicon-node", ["--ros-args", "-p", "model:={truncated_model}"], "truncated_model",
     "not valid YAML"),
    ("aicon-node", ["--ros-args", "--params-file", "{missing}"], "missing",
     "no such file"),
    ("aicon-run", ["{truncated_scenario}", "--no-record"], "truncated_scenario",
     "not valid YAML"),
    ("aicon-run", ["base", "--model", "{truncated_model}", "--no-record"], "truncated_model",
     "not valid YAML"),
    ("aicon-bag", ["info", "{bag_without_start}"], "bag_without_start/metadata.yaml",
     "missing key 'starting_time'"),
    ("aicon-bag", ["info", "{truncated_bag}"], "truncated_bag/bag.mcap", "truncated"),
    ("aicon-bag", ["export", "{broken_metadata}", "/velocity", "-o", "{out}"],
     "broken_metadata/metadata.yaml", "not valid YAML"),
    ("aicon-bag", ["play", "{truncated_bag}"], "truncated_bag/bag.mcap", "truncated"),
    ("aicon-analyze", ["{truncated_bag}", "-o", "{out}"], "truncated_bag/bag.mcap",
     "truncated"),
    ("aicon-sim", ["--ros-args", "-p", "scenario:={truncated_scenario}"], "truncated_scenario",
     "not valid YAML"),
    ("aicon-experiment", ["scenarios", "{truncated_scenario}", "--seeds", "1"],
     "truncated_scenario", "not valid YAML"),
    ("aicon-train", ["ppo", "--scenario", "{missing}"], "missing", "not found"),
    ("aicon-vision", ["--ros-args", "--params-file", "{flat_params}"], "flat_params",
     "a value before ros__parameters"),
    ("aicon-param", ["dump", "/nobody", "--ros-args", "--params-file", "{malformed_params}"],
     "malformed_params", "not valid YAML"),
    ("aicon-lifecycle", ["get", "/nobody", "--ros-args", "--params-file", "{missing}"],
     "missing", "no such file"),
    ("aicon-mujoco", ["--ros-args", "-p", "scenario:={truncated_scenario}"],
     "truncated_scenario", "not valid YAML"),
    ("aicon-detect", ["--ros-args", "--params-file", "{flat_params}"], "flat_params",
     "ros__parameters"),
    ("aicon-mujoco-batch", ["{truncated_scenario}", "--seeds", "1"], "truncated_scenario",
     "not valid YAML"),
]


def test_every_console_script_has_a_bad_input_case():
    assert set(console_scripts()) == {case[0] for case in CASES}


@pytest.mark.parametrize("prog, args, names, says", CASES,
                         ids=[f"{c[0]}-{c[2]}" for c in CASES])
def test_bad_input_gives_one_line_naming_the_file_and_a_non_zero_exit(bad, prog, args, names,
                                                                     says):
    argv = [a.format(**{k: str(v) for k, v in bad.items()}) for a in args]
    proc = subprocess.run([script(prog), *argv], env=ros_env(), capture_output=True, text=True,
                          timeout=180, stdin=subprocess.DEVNULL)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode != 0, (proc.stdout, proc.stderr)
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert line.startswith(f"{prog}") and "error: " in line, line
    assert str(bad[names.split("/")[0]]) in line and names.split("/")[-1] in line, line
    assert says in line, line


def test_summaries_are_one_line_and_name_the_file(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("a: 1\n  b: [2,\n")
    with pytest.raises(yaml.YAMLError) as info:
        yaml.safe_load(open(broken))
    text = summary(info.value)
    assert text.startswith(f"{broken}: not valid YAML: ") and "(line 2, column" in text
    assert "\n" not in text
    assert summary(KeyError("starting_time")) == "missing key 'starting_time'"
    assert summary(FileNotFoundError(2, "No such file or directory", "/x.yaml")) == (
        "/x.yaml: no such file or directory")
    assert summary(RuntimeError("")) == "RuntimeError"
    rcl = RuntimeError("failed to initialize rcl: Couldn't parse params file: '--params-file "
                       "/p.yaml'. Error: Cannot have a value before ros__parameters at line 1, "
                       "at /project/src/parse.c:806, at /project/src/rcl/arguments.c:415")
    assert summary(rcl) == ("/p.yaml: not a valid params file: Cannot have a value before "
                            "ros__parameters at line 1")
    with pytest.raises(InputError, match=r"^/m\.yaml: model '\?': missing key 'estimators'$"):
        with reading("/m.yaml"):
            raise ValueError("model '?': missing key 'estimators'\nmore text")
    with pytest.raises(InputError, match=r"^/s/base\.yaml: foo: unknown key$"):
        with reading("/s/base.yaml"):
            raise ValueError("base.yaml: foo: unknown key")  # said once, not twice


def test_params_files_are_checked_as_rcl_reads_them(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("/ns/node:\n  ros__parameters:\n    a: 1\n    b: {c: 2}\n")
    check_params_file(good)
    nested = tmp_path / "nested.yaml"
    nested.write_text("ns:\n  node:\n    ros__parameters: {a: 1}\n")
    check_params_file(nested)
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    check_params_file(empty)  # rcl takes an empty file
    check_params_file(os.path.join(REPO, "config", "aicon_node.yaml"))
    for text, says in (("a: 1\n", "a: a value before ros__parameters"),
                       ("[1, 2]\n", "not a params file"),
                       ("n:\n  ros__parameters: 3\n", "n: ros__parameters is not a mapping")):
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(InputError, match=says):
            check_params_file(bad)
    with pytest.raises(InputError, match="no such file"):
        check_params_file(tmp_path / "none.yaml")
