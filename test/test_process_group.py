"""rosutil.start_process / stop_process_group: the one SIGINT -> SIGTERM -> SIGKILL stop that
aicon-run, the test helpers and the benchmarks share."""

import os
import sys

import pytest
from rosenv import wait_for

from aicon_ros.rosutil import start_process, stop_process_group

# A child that reports which signals it got, ignores the ones it is told to, and (optionally)
# leaves a grandchild in its process group.
CHILD = r"""
import os, signal, subprocess, sys, time
ignore = sys.argv[1].split(",") if sys.argv[1] else []
def note(sig, _frame):
    print("got", signal.Signals(sig).name, flush=True)
    if signal.Signals(sig).name not in ignore:
        sys.exit(3)
for s in (signal.SIGINT, signal.SIGTERM):
    signal.signal(s, note)
if sys.argv[2] == "grandchild":
    g = subprocess.Popen([sys.executable, "-c", "import signal, time; "
                          "signal.signal(signal.SIGINT, signal.SIG_IGN); "
                          "signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(600)"])
    print("grandchild", g.pid, flush=True)
print("ready", flush=True)
while True:
    time.sleep(0.01)
"""


def _start(tmp_path, ignore="", grandchild=""):
    log = tmp_path / "child.log"
    proc = start_process([sys.executable, "-c", CHILD, ignore, grandchild], dict(os.environ),
                         log)
    wait_for(lambda: "ready" in log.read_text(), timeout=20, what="child ready")
    return proc, log


def test_sigint_is_enough_for_a_clean_child(tmp_path):
    proc, log = _start(tmp_path)
    assert os.getpgid(proc.pid) == proc.pid  # its own process group
    assert stop_process_group(proc, grace=10, term_grace=10) == 3
    assert log.read_text().count("got") == 1 and "got SIGINT" in log.read_text()


@pytest.mark.parametrize("ignore,expected", [("SIGINT", ["SIGINT", "SIGTERM"]),
                                             ("SIGINT,SIGTERM", ["SIGINT", "SIGTERM"])])
def test_escalates_when_ignored(tmp_path, ignore, expected):
    proc, log = _start(tmp_path, ignore)
    code = stop_process_group(proc, grace=0.5, term_grace=0.5)
    got = [line.split()[1] for line in log.read_text().splitlines() if line.startswith("got")]
    assert got == expected
    assert code == (-9 if "SIGTERM" in ignore else 3)


def test_grandchildren_are_killed_with_the_group(tmp_path):
    proc, log = _start(tmp_path, grandchild="grandchild")
    pid = int(next(line.split()[1] for line in log.read_text().splitlines()
                   if line.startswith("grandchild")))
    stop_process_group(proc, grace=5, term_grace=5)

    def gone():
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[0] == "Z"  # reaped later by init
        except FileNotFoundError:
            return True

    wait_for(gone, timeout=10, what="grandchild killed")
