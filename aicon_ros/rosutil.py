"""Small shared helpers for our ROS nodes and tools.

`run_node` is the main() of every node; `isolated_env` / `clean_stale_shm` keep runs that start
ROS processes (tests, benchmarks, the graph runner) off the network and off each other;
`start_process` / `stop_process_group` start such a process in its own process group and stop
the whole group (SIGINT for a clean ROS shutdown, then SIGTERM, then SIGKILL).
Nodes never call `isolated_env` themselves: on a real robot users want network discovery.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import subprocess
import sys
from typing import Callable

DOMAIN_ID_MIN = 1  # 0 is everyone's default: avoid it
DOMAIN_ID_MAX = 101  # Fast DDS ports stay below Linux's ephemeral range up to 101
_LOCK_DIR = "/tmp/aicon_ros-domain-locks"
_held_locks: dict[int, int] = {}  # domain id -> fd, held for the life of this process


def make_executor():
    """EventsExecutor (2-3x cheaper per message) when it works, else SingleThreadedExecutor."""
    try:
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    except Exception:  # any failure just means: use the stable executor
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()


def spin_until(executor, future=None, slice_sec: float = 1.0) -> None:
    """Spin until `future` is done (None: until shutdown) in `slice_sec` slices.

    Jazzy's EventsExecutor runs no timers in spin() or in an untimed
    spin_until_future_complete() (measured), while timed calls work; slicing also keeps
    Ctrl-C and context shutdown responsive. Raises ExternalShutdownException on SIGINT/SIGTERM.
    """
    from rclpy.task import Future

    import rclpy

    target = future if future is not None else Future()
    context = getattr(executor, "context", None) or rclpy.get_default_context()
    while context.ok() and not target.done():
        executor.spin_until_future_complete(target, timeout_sec=slice_sec)


def run_node(node_factory: Callable[[], object], args: list[str] | None = None,
             executor_factory: Callable[[], object] | None = None) -> int:
    """Init rclpy with `args` (so --ros-args apply), spin the node, shut down; return exit code.

    The node may carry `finished`, an rclpy Future: spinning then stops when it completes and
    its int result is the exit code. Otherwise the node spins until Ctrl-C / SIGTERM (exit 0).
    A factory that raises (bad parameters, a bad model or scenario file, ...), or rclpy.init on
    bad ROS arguments (a missing or malformed ``--params-file``), is reported as one line on
    stderr (:func:`aicon_ros.errors.summary`) and gives exit code 1.
    `executor_factory` overrides the executor (default: `make_executor()`).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from aicon_ros.errors import summary

    prog = os.path.basename(args[0]) if args else "node"
    try:
        from aicon_ros.rosargs import check_params_file, params_files_in

        for path in params_files_in(list(args or [])):
            check_params_file(path)
        rclpy.init(args=args)
    except Exception as exc:  # bad ROS arguments, a missing or malformed --params-file
        print(f"{prog}: error: {summary(exc)}", file=sys.stderr)
        return 1
    node = None
    executor = None
    code = 0
    try:
        node = node_factory()
        executor = (executor_factory or make_executor)()
        executor.add_node(node)
        finished = getattr(node, "finished", None)
        spin_until(executor, finished)
        if finished is not None and finished.done():
            result = finished.result()
            code = int(result) if result is not None else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except Exception as exc:  # report cleanly instead of a traceback dump: one line
        print(f"{prog}: error: {summary(exc)}", file=sys.stderr)
        code = 1
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def allocate_domain_id(preferred: int | None = None) -> int:
    """A ROS_DOMAIN_ID in 1..101 that no other process of this machine holds through us.

    The choice is held by an flock on /tmp/aicon_ros-domain-locks/<id>.lock until this process
    exits; children inherit the id through the environment.
    """
    os.makedirs(_LOCK_DIR, exist_ok=True)
    span = DOMAIN_ID_MAX - DOMAIN_ID_MIN + 1
    start = preferred if preferred is not None else os.getpid()
    for i in range(span):
        domain = DOMAIN_ID_MIN + (start - DOMAIN_ID_MIN + i) % span
        if domain in _held_locks:
            return domain
        fd = os.open(os.path.join(_LOCK_DIR, f"{domain}.lock"), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held_locks[domain] = fd
        return domain
    raise RuntimeError(f"all ROS domain ids {DOMAIN_ID_MIN}..{DOMAIN_ID_MAX} are taken")


def isolated_env(base: dict[str, str] | None = None, domain_id: int | None = None) -> dict:
    """Environment for ROS processes of one run: localhost-only discovery, own domain id.

    AMENT_PREFIX_PATH defaults to this interpreter's prefix (the venv is the ROS prefix).
    """
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(allocate_domain_id() if domain_id is None else domain_id)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    return env


def start_process(cmd: list[str], env: dict[str, str], log_path, **popen_kwargs):
    """Start ``cmd`` in a new session (its own process group), stdout and stderr to
    ``log_path``, no stdin. Returns the Popen."""
    with open(log_path, "w") as log:
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True,
                                **popen_kwargs)


def stop_process_group(proc: subprocess.Popen, grace: float = 5.0,
                       term_grace: float = 3.0) -> int | None:
    """Stop ``proc``'s process group: SIGINT (clean ROS shutdown: bags are closed, nodes
    destroyed) and ``grace`` s to exit, then SIGTERM and ``term_grace`` s, then SIGKILL; the
    group is SIGKILLed last in any case (grandchildren the leader left behind). Returns the
    exit code (None if it could not be reaped)."""
    for sig, wait in ((signal.SIGINT, grace), (signal.SIGTERM, term_grace),
                      (signal.SIGKILL, term_grace)):
        if proc.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=wait)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode


def _shm_in_use(shm_dir: str = "/dev/shm") -> set[str]:
    """Paths under `shm_dir` that some live process maps or holds open."""
    prefix = os.path.join(os.path.realpath(shm_dir), "")
    used: set[str] = set()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps") as maps:
                for line in maps:
                    i = line.find(prefix)
                    if i >= 0:
                        used.add(line[i:].strip().removesuffix(" (deleted)"))
            for fd in os.listdir(f"/proc/{pid}/fd"):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith(prefix):
                    used.add(target)
        except OSError:
            continue  # process ended or not ours to read
    return used


def clean_stale_shm(since: float, shm_dir: str = "/dev/shm") -> list[str]:
    """Remove Fast DDS shared-memory files created since `since` (epoch s) that no process uses.

    Killed participants leave these behind; files of live processes or of earlier runs stay.
    """
    try:
        names = [n for n in os.listdir(shm_dir) if n.startswith(("fastrtps_", "sem.fastrtps_"))]
    except OSError:
        return []
    in_use = _shm_in_use(shm_dir)
    removed = []
    for name in names:
        path = os.path.join(os.path.realpath(shm_dir), name)
        try:
            if os.stat(path).st_mtime < since - 1.0 or path in in_use:
                continue
            os.unlink(path)
            removed.append(path)
        except OSError:
            continue
    return removed


def main(argv: list[str] | None = None) -> int:
    """`python -m aicon_ros.rosutil clean-shm SINCE`: used by the Makefile after ROS runs."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) == 2 and argv[0] == "clean-shm":
        try:
            since = float(argv[1])
        except ValueError:
            print(f"clean-shm: SINCE must be epoch seconds, got {argv[1]!r}", file=sys.stderr)
            return 2
        removed = clean_stale_shm(since)
        if removed:
            print(f"removed {len(removed)} stale Fast DDS shm file(s)")
        return 0
    print("usage: python -m aicon_ros.rosutil clean-shm SINCE_EPOCH_SECONDS", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
