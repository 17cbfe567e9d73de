"""aicon-topic: the `ros2 topic` jobs we need (ros2cli is not on PyPI).

    aicon-topic list [-t]
    aicon-topic echo TOPIC [--once | --count N] [--timeout S] [--type TYPE]
    aicon-topic hz TOPIC [--window N] [--count N] [--timeout S]
    aicon-topic pub TOPIC TYPE [YAML] [--once | --times N] [--rate HZ] [-w N] [--wait S]

A bounded `pub` (--once, --times) first waits up to --wait s for -w matching subscriptions
(default 1), as `ros2 topic pub` does: what is sent before discovery matched is lost.

All accept `--ros-args ...` (remaps, parameters), like any ROS executable.
"""

from __future__ import annotations

import argparse
import array
import importlib
import math
import statistics
import sys
import time
from collections import deque

import numpy as np
import yaml

from aicon_ros.errors import summary
from aicon_ros.rosargs import check_params_file, params_files_in


# --------------------------------------------------------------------------------------------
# Message helpers (rosidl_runtime_py is not on PyPI, so these are our own)


def import_message(type_name: str):
    """Message class for 'pkg/msg/Name' (or 'pkg/Name'); ValueError with the reason if not."""
    parts = type_name.strip().split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts) or parts[1] != "msg":
        raise ValueError(f"not a message type name: {type_name!r} (want pkg/msg/Name)")
    pkg, _, name = parts
    try:
        module = importlib.import_module(f"{pkg}.msg")
    except ImportError as exc:
        raise ValueError(f"message package {pkg!r} is not installed: {exc}") from exc
    cls = getattr(module, name, None)
    if cls is None or not hasattr(cls, "get_fields_and_field_types"):
        raise ValueError(f"no message {name!r} in package {pkg!r}")
    return cls


def message_to_dict(msg):
    """Plain Python value (dicts, lists, numbers, strings) of a message, in field order."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: message_to_dict(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, np.ndarray):
        return msg.tolist()
    if isinstance(msg, array.array):
        return msg.tolist()
    if isinstance(msg, (list, tuple)):
        return [message_to_dict(v) for v in msg]
    if isinstance(msg, bytes):
        return list(msg)
    if isinstance(msg, np.generic):
        return msg.item()
    return msg


def message_to_yaml(msg) -> str:
    return yaml.safe_dump(message_to_dict(msg), sort_keys=False, default_flow_style=False)


def set_message_fields(msg, values) -> None:
    """Fill `msg` from a dict (nested dicts for nested messages); unknown fields raise."""
    if not isinstance(values, dict):
        raise ValueError(f"expected a mapping of field values, got {type(values).__name__}")
    fields = msg.get_fields_and_field_types()
    for key, value in values.items():
        if key not in fields:
            raise ValueError(f"{type(msg).__name__} has no field {key!r}")
        current = getattr(msg, key)
        if hasattr(current, "get_fields_and_field_types"):
            set_message_fields(current, value)
            continue
        element_cls = _sequence_element_class(fields[key])
        if element_cls is not None and isinstance(value, list):
            elements = []
            for item in value:
                element = element_cls()
                set_message_fields(element, item)
                elements.append(element)
            value = elements
        elif element_cls is None:
            _check_primitive(type(msg).__name__ + "." + key, fields[key], value)
        try:
            setattr(msg, key, value)
        except (TypeError, ValueError, AssertionError) as exc:
            raise ValueError(f"bad value for {type(msg).__name__}.{key}: {exc}") from exc


_INT_BITS = {"int8": 8, "int16": 16, "int32": 32, "int64": 64, "char": 8, "byte": 8}


def _check_primitive(where: str, field_type: str, value) -> None:
    """Type/range check: Jazzy's generated setters skip theirs unless ROS_PYTHON_CHECK_FIELDS."""
    base = field_type
    if base.startswith("sequence<") or base.endswith("]"):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"bad value for {where}: expected a list, got {value!r}")
        base = base[len("sequence<"):].rstrip(">").split(",")[0] if "<" in base else base
        base = base.split("[")[0]
        for item in value:
            _check_primitive(where, base, item)
        return
    base = base.split("<")[0]
    ok = True
    if base in ("string", "wstring"):
        ok = isinstance(value, str)
    elif base == "boolean":
        ok = isinstance(value, bool)
    elif base in ("float", "double"):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif base.lstrip("u") in _INT_BITS:
        bits = _INT_BITS[base.lstrip("u")]
        low, high = (0, 2**bits - 1) if base.startswith("u") else (-(2 ** (bits - 1)),
                                                                    2 ** (bits - 1) - 1)
        ok = isinstance(value, int) and not isinstance(value, bool) and low <= value <= high
    if not ok:
        raise ValueError(f"bad value for {where} ({field_type}): {value!r}")


def _sequence_element_class(field_type: str):
    """Message class of a 'sequence<pkg/Name>' or 'pkg/Name[N]' field, None for primitives."""
    inner = field_type
    if inner.startswith("sequence<"):
        inner = inner[len("sequence<"):].rstrip(">").split(",")[0]
    inner = inner.split("[")[0]
    if "/" not in inner:
        return None
    return import_message(inner)


# --------------------------------------------------------------------------------------------
# Graph helpers


def _wait_for_type(node, executor, topic: str, timeout: float) -> str | None:
    deadline = time.monotonic() + timeout
    while True:
        for name, types in node.get_topic_names_and_types():
            if name == topic and types:
                return types[0]
        if time.monotonic() >= deadline:
            return None
        executor.spin_once(timeout_sec=0.05)


def _qos_matching_publishers(node, topic: str, depth: int = 10):
    """Reliable + volatile unless a publisher is best effort / all are transient local."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(depth=depth)
    infos = node.get_publishers_info_by_topic(topic)
    if infos and any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if infos and all(
        i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
    ):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


# --------------------------------------------------------------------------------------------
# Commands. Each returns an exit code; rclpy is initialised by main().


def cmd_list(node, executor, opts) -> int:
    deadline = time.monotonic() + opts.wait
    while time.monotonic() < deadline:  # discovery needs a moment
        executor.spin_once(timeout_sec=0.05)
    for name, types in sorted(node.get_topic_names_and_types()):
        print(f"{name} [{', '.join(types)}]" if opts.show_types else name)
    return 0


def _resolve_subscription(node, executor, opts):
    topic = node.resolve_topic_name(opts.topic)
    type_name = opts.type or _wait_for_type(node, executor, topic, opts.timeout)
    if type_name is None:
        print(f"no publisher of {topic} seen within {opts.timeout:g} s", file=sys.stderr)
        return topic, None
    return topic, import_message(type_name)


def cmd_echo(node, executor, opts) -> int:
    topic, cls = _resolve_subscription(node, executor, opts)
    if cls is None:
        return 1
    limit = 1 if opts.once else opts.count
    received = 0

    def on_msg(msg):
        nonlocal received
        if limit and received >= limit:
            return
        received += 1
        sys.stdout.write(message_to_yaml(msg) + "---\n")
        sys.stdout.flush()

    node.create_subscription(cls, topic, on_msg, _qos_matching_publishers(node, topic))
    deadline = None if limit == 0 else time.monotonic() + opts.timeout
    while limit == 0 or received < limit:
        if deadline is not None and time.monotonic() > deadline:
            print(f"received {received} of {limit} message(s) on {topic} within "
                  f"{opts.timeout:g} s", file=sys.stderr)
            return 1
        executor.spin_once(timeout_sec=0.1)
    return 0


def cmd_hz(node, executor, opts) -> int:
    topic, cls = _resolve_subscription(node, executor, opts)
    if cls is None:
        return 1
    stamps: deque[float] = deque(maxlen=opts.window + 1)
    received = 0

    def on_msg(_raw):
        nonlocal received
        received += 1
        stamps.append(time.monotonic())

    # raw=True: no deserialisation, so the measured rate is the transport's, not Python's.
    node.create_subscription(cls, topic, on_msg, _qos_matching_publishers(node, topic), raw=True)
    next_report = time.monotonic() + 1.0
    deadline = time.monotonic() + opts.timeout if opts.count else math.inf
    while not (opts.count and received >= opts.count):
        if time.monotonic() > deadline:
            print(f"received {received} of {opts.count} message(s) on {topic}", file=sys.stderr)
            return 1
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() >= next_report:
            next_report += 1.0
            _print_rate(stamps)
    _print_rate(stamps)
    return 0


def _print_rate(stamps) -> None:
    if len(stamps) < 2:
        print("no new messages")
        return
    gaps = [b - a for a, b in zip(stamps, list(stamps)[1:])]
    mean = statistics.fmean(gaps)
    std = statistics.pstdev(gaps)
    print(f"average rate: {1.0 / mean:.3f}\n"
          f"\tmin: {min(gaps):.4f}s max: {max(gaps):.4f}s std dev: {std:.5f}s "
          f"window: {len(gaps)}", flush=True)


def cmd_pub(node, executor, opts) -> int:
    cls = import_message(opts.type)
    msg = cls()
    try:
        values = yaml.safe_load(opts.values) if opts.values else {}
    except yaml.YAMLError as exc:
        raise ValueError(f"field values: {summary(exc)}") from exc
    set_message_fields(msg, values or {})
    topic = node.resolve_topic_name(opts.topic)
    publisher = node.create_publisher(cls, topic, 10)
    times = 1 if opts.once else opts.times
    if opts.rate <= 0 or not math.isfinite(opts.rate):
        print(f"--rate must be a positive number, got {opts.rate}", file=sys.stderr)
        return 2
    if opts.wait_matching_subscriptions is not None and opts.wait_matching_subscriptions < 0:
        print("--wait-matching-subscriptions must be >= 0", file=sys.stderr)
        return 2
    period = 1.0 / opts.rate
    # Like `ros2 topic pub`: a bounded run waits for a subscriber to match first, or
    # what it sends before discovery completes is lost (volatile QoS keeps nothing).
    wanted = opts.wait_matching_subscriptions
    if wanted is None:
        wanted = 1 if times else 0
    if wanted > 0:
        deadline = time.monotonic() + opts.wait
        while publisher.get_subscription_count() < wanted and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if publisher.get_subscription_count() < wanted:
            print(f"aicon-topic pub: {publisher.get_subscription_count()} of {wanted} "
                  f"subscription(s) matched within {opts.wait:g} s; publishing anyway",
                  file=sys.stderr, flush=True)
    sent = 0
    next_time = time.monotonic()
    while times == 0 or sent < times:
        publisher.publish(msg)
        sent += 1
        print(f"publishing #{sent}: {message_to_dict(msg)}", flush=True)
        next_time += period
        while time.monotonic() < next_time:
            executor.spin_once(timeout_sec=max(0.0, next_time - time.monotonic()))
    # Let the last sample leave before the participant goes away.
    end = time.monotonic() + 0.2
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aicon-topic", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("list", help="topic names (and types)")
    p.add_argument("-t", "--show-types", action="store_true")
    p.add_argument("--wait", type=float, default=1.0, help="discovery time, s (default 1)")
    p.set_defaults(func=cmd_list)

    for name, func, helptext in (("echo", cmd_echo, "print messages as YAML"),
                                 ("hz", cmd_hz, "message rate")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("topic")
        p.add_argument("--type", help="message type; default: taken from the graph")
        p.add_argument("--timeout", type=float, default=10.0,
                       help="s to wait for a publisher / the messages asked for (default 10)")
        p.add_argument("--count", type=int, default=0, help="stop after N messages")
        if name == "echo":
            p.add_argument("--once", action="store_true", help="print one message and exit")
        else:
            p.add_argument("--window", type=int, default=100, help="messages in the average")
        p.set_defaults(func=func)

    p = sub.add_parser("pub", help="publish a message")
    p.add_argument("topic")
    p.add_argument("type", help="e.g. std_msgs/msg/String")
    p.add_argument("values", nargs="?", default="", help="YAML mapping of field values")
    p.add_argument("--once", action="store_true", help="publish once (after a subscriber)")
    p.add_argument("--times", type=int, default=0, help="publish N times (0: until Ctrl-C)")
    p.add_argument("--rate", type=float, default=1.0, help="Hz (default 1)")
    p.add_argument("-w", "--wait-matching-subscriptions", type=int, default=None,
                   help="subscriptions to wait for before publishing "
                        "(default 1 with --once/--times, else 0)")
    p.add_argument("--wait", type=float, default=10.0,
                   help="most s to wait for those subscriptions (default 10)")
    p.set_defaults(func=cmd_pub)
    return parser


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    try:
        for path in params_files_in(list(argv)):
            check_params_file(path)
        own = remove_ros_args(args=argv)[1:]
    except Exception as exc:  # noqa: BLE001 - bad ROS arguments or params file: one line
        print(f"aicon-topic: error: {summary(exc)}", file=sys.stderr)
        return 2
    opts = build_parser().parse_args(own)
    for field in ("count", "times", "window"):
        if getattr(opts, field, 0) < 0:
            print(f"--{field} must be >= 0", file=sys.stderr)
            return 2

    try:
        rclpy.init(args=argv)
    except Exception as exc:  # noqa: BLE001 - bad ROS arguments or params file: one line
        print(f"aicon-topic: error: {summary(exc)}", file=sys.stderr)
        return 2
    node = None
    executor = SingleThreadedExecutor()  # spin_once loops: the stable executor is enough
    try:
        # Parameters from --ros-args are declared so that `-p` works as with any ROS node.
        node = rclpy.create_node("aicon_topic", start_parameter_services=False,
                                 automatically_declare_parameters_from_overrides=True)
        executor.add_node(node)
        return opts.func(node, executor, opts)
    except ValueError as exc:
        print(f"aicon-topic: error: {summary(exc)}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
