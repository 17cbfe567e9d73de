"""Test helpers for anything that starts ROS: isolated environment, subprocesses, waiting.

Importing this module (conftest.py does, first) pins this test run to localhost discovery and a
ROS_DOMAIN_ID of its own, before any rclpy.init.

    from rosenv import spawn, wait_for, ros_node, fill_message, python_cmd

    with ros_node("probe") as probe, spawn(["aicon-topic", "echo", "/x", "--once"]) as proc:
        ...
        probe.spin_until(lambda: got, timeout=10)
        wait_for(lambda: proc.poll() is not None, timeout=10)
        assert "data: hi" in proc.output()
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
import time
from typing import Callable

from aicon_ros.rosutil import allocate_domain_id, start_process, stop_process_group

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# The pytest process takes (and locks) a domain id; processes it starts that import rosenv
# inherit it through AICON_TEST_DOMAIN_ID instead of taking another one. Each pytest-xdist
# worker is a pytest process of its own (its graphs must not see the other worker's): it
# takes its own id, and what it starts inherits that one (AICON_TEST_DOMAIN_WORKER).
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
_inherited = os.environ.get("AICON_TEST_DOMAIN_ID")
if (_inherited is None or _inherited != os.environ.get("ROS_DOMAIN_ID")
        or os.environ.get("AICON_TEST_DOMAIN_WORKER", "") != _worker):
    os.environ["ROS_DOMAIN_ID"] = str(allocate_domain_id())
    os.environ["AICON_TEST_DOMAIN_ID"] = os.environ["ROS_DOMAIN_ID"]
    os.environ["AICON_TEST_DOMAIN_WORKER"] = _worker
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
for _name in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS"):
    os.environ.pop(_name, None)

# Tests compile XLA's CPU code at LLVM -O0: half the compile time (which dominates the suite),
# twice the run time, the same results (test_core_network checks 20 steps against -O3 to
# 1e-9). Processes the tests start inherit it; `make pytest` precompiles base with it too.
TEST_XLA_FLAGS = "--xla_backend_optimization_level=0"
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {TEST_XLA_FLAGS}".strip()

# The JAX compilation cache of this machine's test runs (nodes get it as jax_cache_dir).
TEST_JAX_CACHE = os.path.join(tempfile.gettempdir(), "aicon_ros_test_jax_cache")
SESSION_START = time.time()
TEST_DIR = os.path.dirname(os.path.abspath(__file__))
BIN_DIR = os.path.dirname(sys.executable)  # the venv's bin: console scripts live here


def ros_env(env_extra: dict[str, str] | None = None) -> dict[str, str]:
    """The isolated environment of this run, plus `env_extra`."""
    env = dict(os.environ)
    env.update(env_extra or {})
    return env


def aicon_run(out, *args: str, timeout: float = 240.0) -> subprocess.CompletedProcess:
    """One `aicon-run ... --out OUT --quiet` in this run's isolated environment; fails the
    test with its output unless it exits 0."""
    proc = subprocess.run([script("aicon-run"), *args, "--out", str(out), "--quiet"],
                          env=ros_env(), capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def require(module: str):
    """Import `module`, or skip the test; under `make test` (AICON_REQUIRE_ROS=1) fail instead."""
    import importlib

    import pytest

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        if os.environ.get("AICON_REQUIRE_ROS") == "1":
            raise
        pytest.skip(f"{module} not available: {exc}")


def require_mujoco(render: bool = True):
    """Skip the test when MuJoCo (or, with ``render``, its offscreen rendering) is missing,
    with the reason; under `make test` (AICON_REQUIRE_MUJOCO=1) fail instead."""
    import pytest

    from aicon_ros.mujoco import MujocoUnavailable, import_mujoco, rendering_problem

    try:
        import_mujoco()
        problem = rendering_problem() if render else None
    except MujocoUnavailable as exc:
        problem = str(exc)
    if problem:
        if os.environ.get("AICON_REQUIRE_MUJOCO") == "1":
            pytest.fail(problem)
        pytest.skip(problem)


def require_rclpy():
    """`require("rclpy")`."""
    return require("rclpy")


def wait_for(predicate: Callable[[], object], timeout: float, interval: float = 0.05,
             what: str = "condition", idle: Callable[[], object] | None = None):
    """Poll `predicate` until it returns something truthy (returned); TimeoutError otherwise.
    Between polls: `idle()` if given (e.g. spin once), else sleep `interval`."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
        if idle is not None:
            idle()
        else:
            time.sleep(interval)


def python_cmd(code: str) -> list[str]:
    """Command line running `code` with this interpreter; `rosenv` is importable in it."""
    prelude = f"import sys; sys.path[:0] = [{TEST_DIR!r}, {os.path.dirname(TEST_DIR)!r}]\n"
    return [sys.executable, "-c", prelude + code]


def script(name: str) -> str:
    """Path of a console script of the venv (falls back to the bare name on PATH)."""
    path = os.path.join(BIN_DIR, name)
    return path if os.path.exists(path) else name


@contextlib.contextmanager
def spawn(cmd: list[str], env_extra: dict[str, str] | None = None, grace: float = 3.0,
          **popen_kwargs):
    """Start `cmd` in its own process group with the isolated env; stop the group on exit.

    stdout+stderr go to a file: `proc.output()` returns what was written so far (and, after the
    context, everything). No stdin.
    """
    log_dir = tempfile.mkdtemp(prefix="aicon_spawn_")
    log_path = os.path.join(log_dir, "output.log")
    proc = start_process(cmd, ros_env(env_extra), log_path, text=True, **popen_kwargs)
    proc.log_path = log_path

    final_output = None

    def output() -> str:
        if final_output is not None:
            return final_output
        with open(log_path, errors="replace") as f:
            return f.read()

    proc.output = output
    try:
        yield proc
    finally:
        stop_process_group(proc, grace, term_grace=2.0)
        final_output = output()  # still readable after the context ends
        with contextlib.suppress(OSError):
            os.remove(log_path)
            os.rmdir(log_dir)


class RosTestNode:
    """A node in its own rclpy Context, spun by hand from the test's thread."""

    def __init__(self, name: str):
        rclpy = require_rclpy()
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, predicate: Callable[[], object], timeout: float,
                   what: str = "condition"):
        """Spin until `predicate()` is truthy (returned); TimeoutError after `timeout` s."""
        return wait_for(predicate, timeout, what=what,
                        idle=lambda: self.executor.spin_once(timeout_sec=0.05))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@contextlib.contextmanager
def ros_node(name: str = "pytest_probe"):
    test_node = RosTestNode(name)
    try:
        yield test_node
    finally:
        test_node.close()


def fill_message(cls, seed: int = 1):
    """An instance of message class `cls` with every field set to a non-default value.

    Deterministic in `seed`, so two processes build equal messages.
    """
    msg = cls()
    for i, (field, ftype) in enumerate(msg.get_fields_and_field_types().items()):
        setattr(msg, field, _value_for(ftype, seed * 100 + i))
    return msg


def _value_for(ftype: str, k: int):
    base = ftype
    bounded = base.startswith("sequence<")
    if bounded:
        base = base[len("sequence<"):].rstrip(">").split(",")[0]
    fixed = None
    if base.endswith("]"):
        base, _, n = base[:-1].partition("[")
        fixed = int(n)
    if bounded or fixed is not None:
        count = fixed if fixed is not None else 2
        return [_scalar(base, k + j) for j in range(count)]
    return _scalar(base, k)


def _scalar(base: str, k: int):
    if "/" in base:
        from aicon_ros.tools.topic import import_message

        return fill_message(import_message(base), seed=k + 1)
    if base in ("double", "float"):
        return 0.5 + k * 0.25
    if base == "boolean":
        return True
    if base.startswith("string") or base.startswith("wstring"):
        return f"s{k}"
    if base in ("octet", "uint8", "char"):
        return bytes([k % 200 + 1]) if base == "octet" else k % 200 + 1
    if base.startswith("int") or base.startswith("uint"):
        return k % 100 + 1
    raise ValueError(f"no test value for field type {base!r}")
