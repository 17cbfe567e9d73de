"""Parameter tables of our nodes, ROS-free: one :class:`ParamSpec` per declared parameter.

Both nodes (aicon_node: :mod:`aicon_ros.nodes.params`; sim_node: ``sim_node.node.SIM_PARAMS``)
keep a tuple of specs as the single source of their parameters; this module declares them
(:func:`declare_params`), validates values (:func:`validate`, :func:`check_specs`: a reason
string on rejection, handed back to the caller unchanged) and builds their ROS descriptors
(:func:`descriptor`, imports rcl_interfaces lazily). :func:`help_requested` and
:func:`format_help` give the nodes' ``--help`` from the same tables, without starting ROS.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the ROS type), description, range, choices."""

    name: str
    default: object  # bool, int, float, str or list[str]; fixes the ROS type
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple = ()
    read_only: bool = False  # set at start-up only
    min_exclusive: bool = False  # min itself is not allowed



def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def validate(spec: ParamSpec, value) -> str | None:
    """None if ``value`` is acceptable for ``spec``, else the reason."""
    d = spec.default
    if isinstance(d, bool):
        if not isinstance(value, bool):
            return f"{spec.name} must be a bool"
    elif isinstance(d, int):
        if isinstance(value, bool) or not isinstance(value, int):
            return f"{spec.name} must be an integer"
    elif isinstance(d, float):
        if not _is_number(value):
            return f"{spec.name} must be a number"
        if not math.isfinite(value):
            return f"{spec.name} must be finite"
    elif isinstance(d, str):
        if not isinstance(value, str):
            return f"{spec.name} must be a string"
    elif isinstance(d, list):
        if not isinstance(value, (list, tuple)) or not all(isinstance(x, str) for x in value):
            return f"{spec.name} must be a list of strings"
    if spec.min is not None and (value < spec.min or (spec.min_exclusive and value == spec.min)):
        return f"{spec.name}={value} below the minimum {spec.min}"
    if spec.max is not None and value > spec.max:
        return f"{spec.name}={value} above the maximum {spec.max}"
    if spec.choices and value not in spec.choices:
        return f"{spec.name}={value!r} not one of {list(spec.choices)}"
    return None


def check_specs(by_name: dict[str, ParamSpec], changes) -> tuple[str | None, dict]:
    """Validate changes ``[(name, value)]`` against a table, each once: (reason or None,
    {name: value} of the table's). Names the table does not have (use_sim_time, ...) pass;
    read-only ones are refused."""
    updates = {}
    for name, value in changes:
        spec = by_name.get(name)
        if spec is None:
            continue
        reason = f"{name} is read-only" if spec.read_only else validate(spec, value)
        if reason:
            return reason, {}
        updates[name] = value
    return None, updates


def declare_params(node, specs) -> dict:
    """Declare every spec on ``node`` (an rclpy Node) and return {name: value}; ValueError
    with the reason if a start-up value is invalid."""
    values = {}
    for spec in specs:
        value = node.declare_parameter(spec.name, spec.default, descriptor(spec)).value
        reason = validate(spec, value)
        if reason:
            raise ValueError(f"parameter {reason}")
        values[spec.name] = value
    return values


def descriptor(spec: ParamSpec):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    desc = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.choices:
        desc.additional_constraints = f"one of {list(spec.choices)}"
    d = spec.default
    if isinstance(d, float) and spec.min is not None and spec.max is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.min), to_value=float(spec.max), step=0.0)]
    elif isinstance(d, int) and not isinstance(d, bool) and spec.min is not None:
        desc.integer_range = [IntegerRange(
            from_value=int(spec.min), to_value=int(spec.max), step=1)]
    return desc


# ---- --help -----------------------------------------------------------------------------------

def help_requested(argv) -> bool:
    """``-h`` / ``--help`` among the arguments before ``--ros-args`` (``argv[0]``: program)."""
    args = list(argv[1:])
    if "--ros-args" in args:
        args = args[:args.index("--ros-args")]
    return "-h" in args or "--help" in args


def ros_type(spec: ParamSpec) -> str:
    d = spec.default
    if isinstance(d, bool):
        return "bool"
    if isinstance(d, int):
        return "int"
    if isinstance(d, float):
        return "double"
    if isinstance(d, str):
        return "string"
    if isinstance(d, list):
        return "string[]"
    return "double or double[]"


def _num(v) -> str:
    return str(v) if isinstance(v, int) else f"{v:g}"


def _range_text(spec: ParamSpec) -> str:
    if spec.choices:
        return "one of " + ", ".join(map(str, spec.choices))
    if spec.min is not None and spec.max is not None:
        return f"[{_num(spec.min)}, {_num(spec.max)}]"
    if spec.min is not None:
        return f"{'>' if spec.min_exclusive else '>='} {_num(spec.min)}"
    if spec.max is not None:
        return f"<= {_num(spec.max)}"
    return "any"


def format_params(specs, prefix: str = "", defaults: dict | None = None) -> str:
    """One entry per spec: name, ROS type, default, range, read-only flag, description.
    ``defaults`` overrides the shown default (model params: the model file's values)."""
    lines = []
    for spec in specs:
        default = (defaults or {}).get(spec.name, spec.default)
        default = "from the model file" if default is None else repr(default)
        flag = ", read-only" if spec.read_only else ", runtime"
        lines.append(f"  {prefix}{spec.name} ({ros_type(spec)}, default {default}, "
                     f"range {_range_text(spec)}{flag})")
        lines += textwrap.wrap(spec.description, 92, initial_indent="      ",
                               subsequent_indent="      ")
    return "\n".join(lines)


def format_help(prog: str, summary: str, sections) -> str:
    """``--help`` text of a node: usage, ``summary`` and ``sections`` [(title, body)]."""
    head = (f"usage: {prog} [-h] [--ros-args [-p NAME:=VALUE ...] [-r FROM:=TO ...] "
            f"[--params-file FILE]]\n\n{summary.strip()}\n")
    return head + "".join(f"\n{title}:\n{body}\n" for title, body in sections)
