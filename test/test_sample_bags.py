"""The sample bags in bags/: every topic carries the QoS its publishers offered, and
`aicon-bag info` shows it per topic."""

import os
import subprocess

import pytest
import yaml
from rosenv import TEST_DIR, script

BAGS = os.path.join(os.path.dirname(TEST_DIR), "bags")
SAMPLES = sorted(d for d in os.listdir(BAGS) if os.path.isfile(
    os.path.join(BAGS, d, "metadata.yaml")))


def test_there_are_sample_bags():
    assert {"base_300", "moving_target_300", "base_vision_300"} <= set(SAMPLES)


@pytest.mark.parametrize("name", SAMPLES)
def test_every_topic_has_its_offered_qos_and_info_shows_it(name):
    path = os.path.join(BAGS, name)
    with open(os.path.join(path, "metadata.yaml")) as f:
        info = yaml.safe_load(f)["rosbag2_bagfile_information"]
    topics = [t["topic_metadata"] for t in info["topics_with_message_count"]]
    assert topics
    for t in topics:
        qos = t["offered_qos_profiles"]
        profiles = yaml.safe_load(qos) if isinstance(qos, str) else qos
        assert profiles, f"{name}: {t['name']} has no offered QoS"
    out = subprocess.run([script("aicon-bag"), "info", path], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    lines = {ln.split()[0]: ln for ln in out.stdout.splitlines() if ln.startswith("  /")}
    for t in topics:
        assert "qos: reliable/" in lines[t["name"]] or "qos: best_effort/" in lines[t["name"]]
    assert "/episode_end" in lines and "transient_local" in lines["/episode_end"]
