"""`aicon-param`: a running node's parameters, what `ros2 param` does.

    aicon-param list NODE                 the parameter names
    aicon-param get NODE NAME             its value (YAML)
    aicon-param set NODE NAME VALUE       VALUE is YAML: 8.0, true, [6, 6, 1.5], a string
    aicon-param dump NODE [-o FILE]       every parameter as a params file (stdout by default)

Through the standard services ``NODE/list_parameters``, ``get_parameters``,
``describe_parameters`` and ``set_parameters`` (rcl_interfaces). ``set`` gives an integer to a
double parameter (and integers in a double array) as a double, as the declared type says; a
value the node rejects exits 1 with the node's own reason. ``dump`` writes
``NODE: {ros__parameters: ...}`` with nested keys for dotted names (``model_params:
{d_desired: 8.0}``), which ``--ros-args --params-file FILE`` loads back. Options: ``--timeout S``
and ROS arguments after ``--ros-args``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from aicon_ros.errors import summary
from aicon_ros.tools.service import ServiceCaller, ToolError, node_name, tool_main


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="aicon-param", description=__doc__.splitlines()[0])
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--timeout", type=float, default=10.0,
                        help="s to wait for the node and for each answer (default 10)")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", parents=[common], help="parameter names").add_argument("node")
    g = sub.add_parser("get", parents=[common], help="one parameter's value")
    g.add_argument("node")
    g.add_argument("name")
    s = sub.add_parser("set", parents=[common], help="set one parameter")
    s.add_argument("node")
    s.add_argument("name")
    s.add_argument("value", help="YAML: 8.0, true, [6, 6, 1.5], text")
    d = sub.add_parser("dump", parents=[common], help="every parameter as a params file")
    d.add_argument("node")
    d.add_argument("-o", "--output", help="write to this file (default: stdout)")
    return p


# ---- ParameterValue <-> Python (ROS-free but for the message class passed in) ---------------

_FIELDS = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
           5: "byte_array_value", 6: "bool_array_value", 7: "integer_array_value",
           8: "double_array_value", 9: "string_array_value"}


def from_value(pv):
    """A rcl_interfaces/ParameterValue as a Python value (None: not set)."""
    attr = _FIELDS.get(pv.type)
    if attr is None:
        return None
    value = getattr(pv, attr)
    if pv.type == 5:
        return [int(b[0]) if isinstance(b, bytes) else int(b) for b in value]
    return [v.item() if hasattr(v, "item") else v for v in value] if pv.type >= 6 else value


def to_value(pv_cls, value, declared_type: int = 0):
    """A ParameterValue for ``value`` (YAML-parsed); ``declared_type`` (a ParameterType, 0:
    unknown) turns integers into doubles where the parameter is a double or double array."""
    pv = pv_cls()
    if isinstance(value, bool):
        pv.type, pv.bool_value = 1, value
    elif isinstance(value, int) and declared_type == 3:
        pv.type, pv.double_value = 3, float(value)
    elif isinstance(value, int):
        pv.type, pv.integer_value = 2, value
    elif isinstance(value, float):
        pv.type, pv.double_value = 3, value
    elif isinstance(value, str):
        pv.type, pv.string_value = 4, value
    elif isinstance(value, list) and value:
        if all(isinstance(v, bool) for v in value):
            pv.type, pv.bool_array_value = 6, value
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in value) and (
                declared_type != 8):
            pv.type, pv.integer_array_value = 7, value
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            pv.type, pv.double_array_value = 8, [float(v) for v in value]
        elif all(isinstance(v, str) for v in value):
            pv.type, pv.string_array_value = 9, value
        else:
            raise ToolError(f"{value!r}: a list must hold one type (bools, numbers or strings)")
    elif isinstance(value, list):
        raise ToolError("an empty list has no type: give at least one element")
    else:
        raise ToolError(f"{value!r}: not a parameter value (bool, number, string or a list)")
    return pv


def parse_value(text: str):
    """VALUE as YAML, like ``ros2 param set`` (``8`` an integer, ``8.0`` a double)."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ToolError(f"value {text!r}: {summary(exc)}") from exc


def nest(params: dict) -> dict:
    """Dotted names as nested mappings (what ros2 param dump writes; rcl joins them back)."""
    out: dict = {}
    for name in sorted(params):
        node = out
        *heads, leaf = name.split(".")
        for h in heads:
            node = node.setdefault(h, {})
            if not isinstance(node, dict):
                raise ToolError(f"parameter {name!r} lies below another parameter")
        node[leaf] = params[name]
    return out


# ---- the commands ---------------------------------------------------------------------------

def _names(caller, node, timeout):
    from rcl_interfaces.srv import ListParameters

    resp = caller.call(ListParameters, f"{node}/list_parameters", ListParameters.Request(),
                       timeout, node)
    return sorted(resp.result.names)


def _get(caller, node, names, timeout):
    from rcl_interfaces.srv import GetParameters

    resp = caller.call(GetParameters, f"{node}/get_parameters",
                       GetParameters.Request(names=list(names)), timeout, node)
    return dict(zip(names, (from_value(v) for v in resp.values)))


def run(args, ros_args) -> int:
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, SetParameters

    with ServiceCaller("aicon-param", ros_args) as caller:
        node = node_name(args.node)
        if args.command == "list":
            print("\n".join(_names(caller, node, args.timeout)))
            return 0
        if args.command == "get":
            value = _get(caller, node, [args.name], args.timeout).get(args.name)
            if value is None:
                raise ToolError(f"{node}: no parameter {args.name!r}")
            print(yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("\n..."))
            return 0
        if args.command == "set":
            value = parse_value(args.value)
            desc = caller.call(DescribeParameters, f"{node}/describe_parameters",
                               DescribeParameters.Request(names=[args.name]), args.timeout,
                               node).descriptors
            declared = desc[0].type if desc else 0
            req = SetParameters.Request(parameters=[Parameter(
                name=args.name, value=to_value(ParameterValue, value, declared))])
            result = caller.call(SetParameters, f"{node}/set_parameters", req, args.timeout,
                                 node).results[0]
            if not result.successful:
                raise ToolError(f"{node}: {args.name} not set: {result.reason or 'rejected'}")
            print(f"Set parameter {args.name} successful")
            return 0
        names = _names(caller, node, args.timeout)
        values = {k: v for k, v in _get(caller, node, names, args.timeout).items()
                  if v is not None}
        text = yaml.safe_dump({node: {"ros__parameters": nest(values)}}, sort_keys=True,
                              default_flow_style=False)
        if args.output:
            try:
                Path(args.output).write_text(text, encoding="utf8")
            except OSError as exc:
                raise ToolError(f"{args.output}: cannot write: {exc.strerror}") from exc
            print(f"{node}: {len(values)} parameters written to {args.output}")
        else:
            print(text, end="")
        return 0


def main(argv: list[str] | None = None) -> int:
    return tool_main("aicon-param", build_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
