"""ROS 2 command-line arguments, read once, free of ROS: what a program that starts ROS
processes (aicon-run) or hands arguments to rclpy (aicon-bag) needs to know of them.

:func:`split_ros_args` cuts a command line at its first ``--ros-args``: the program's own
arguments before it, the ROS arguments from it on (handed on to the process unchanged).
:func:`parse_ros_args` reads the ROS arguments as rcl does:

* ``-p [NODE:]NAME:=VALUE`` (``--param``): a parameter. VALUE is YAML (``false``, ``8.0``,
  ``[1, 2]``; anything else is a string). With ``NODE:`` it is that node's only.
* ``-r [NODE:]FROM:=TO`` (``--remap``): a remapping. ``__ns`` sets the namespace, ``__node``
  the node's name.
* ``--params-file FILE``: a YAML file of ``NODE: {ros__parameters: {...}}`` (nested keys join
  with ``.``; NODE ``/**`` is every node).
* ``--log-level LEVEL``, ``-e`` / ``--enclave ENCLAVE`` and the ``--enable-*`` /
  ``--disable-*`` logging flags are ROS arguments too; nothing here reads them.
* A further ``--ros-args`` starts another ROS section; a lone ``--`` ends them (what follows
  is :attr:`RosArgs.rest`). Anything else is an error (rcl refuses it too).

A node's parameter (:meth:`RosArgs.param`): the last ``-p`` for it wins over every file; among
files the later wins, and in one file the node's own entry wins over ``/**``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

_WITH_VALUE = {"-p": "param", "--param": "param", "-r": "remap", "--remap": "remap",
               "--params-file": "params_file", "--log-level": None, "-e": None,
               "--enclave": None}
_FLAGS = {f"--{on}-{what}-logs" for on in ("enable", "disable")
          for what in ("rosout", "stdout", "external-lib")}


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the program's arguments, ``['--ros-args', ...]`` or ``[]``)."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


@dataclass
class RosArgs:
    """ROS arguments as :func:`parse_ros_args` reads them; ``tokens`` as written."""

    tokens: list[str] = field(default_factory=list)
    params: list[tuple[str | None, str, object]] = field(default_factory=list)  # node, name, value
    remaps: list[tuple[str | None, str, str]] = field(default_factory=list)  # node, from, to
    params_files: list[Path] = field(default_factory=list)
    rest: list[str] = field(default_factory=list)  # after a lone "--"

    def remap(self, name: str, node: str | None = None) -> str | None:
        """What ``name`` is remapped to for ``node`` (the last rule wins; None: not remapped)."""
        found = None
        for rule_node, src, dst in self.remaps:
            if src == name and rule_node in (None, node):
                found = dst
        return found

    @property
    def namespace(self) -> str | None:
        return self.remap("__ns")

    def param(self, name: str, node: str, namespace: str = "", default=None):
        """The value of parameter ``name`` for ``node`` (in ``namespace``), by the rules above."""
        value = default
        targets = _file_keys(node, namespace)
        for path in self.params_files:
            entries = _read_params_file(path)
            for key in targets:  # "/**" first: the node's own entry wins
                params = entries.get(key, {})
                if name in params:
                    value = params[name]
        for rule_node, key, v in self.params:
            if key == name and rule_node in (None, node):
                value = v
        return value


def _file_keys(node: str, namespace: str) -> list[str]:
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return ["/**", node, "/" + node, f"{ns}/{node}"]


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _read_params_file(path: Path) -> dict[str, dict]:
    """{node key: {flat parameter name: value}} of a parameter file."""
    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    return {str(k): _flatten((v or {}).get("ros__parameters", {}) or {})
            for k, v in doc.items() if isinstance(v, dict)}


def check_params_file(path) -> None:
    """Raise :class:`aicon_ros.errors.InputError` (one line naming the file) for a params file
    rcl would refuse: missing, not YAML, or not ``NODE: {ros__parameters: {...}}`` (namespaces
    may nest above the node; empty is no parameters); rcl's own message for these takes two
    lines and no position."""
    from aicon_ros.errors import InputError, reading

    with reading(path):
        with open(path) as f:
            doc = yaml.safe_load(f)

    def walk(tree, where):
        if "ros__parameters" in tree:
            if not isinstance(tree["ros__parameters"], dict):
                raise InputError(path, f"{where}ros__parameters is not a mapping")
            return
        for key, value in tree.items():
            if not isinstance(value, dict):
                raise InputError(path, f"{where}{key}: a value before ros__parameters "
                                 "(expected NODE: {ros__parameters: {...}})")
            walk(value, f"{where}{key}: ")

    if doc is None:  # empty: rcl takes it (no parameters)
        return
    if not isinstance(doc, dict):
        raise InputError(path, "not a params file (expected NODE: {ros__parameters: {...}})")
    walk(doc, "")


def params_files_in(args: list[str]) -> list[str]:
    """The files of every ``--params-file FILE`` among ``args``."""
    return [args[i + 1] for i, tok in enumerate(args[:-1]) if tok == "--params-file"]


def _rule(token: str, what: str) -> tuple[str | None, str, str]:
    """(node or None, left, right) of ``[NODE:]LEFT:=RIGHT``."""
    left, sep, right = token.partition(":=")
    if not sep or not left:
        raise ValueError(f"--ros-args: {what} {token!r} is not NAME:=VALUE")
    node, colon, name = left.rpartition(":")
    return (node if colon else None), name, right


def parse_ros_args(args: list[str]) -> RosArgs:
    """Read ROS arguments (``args`` from ``--ros-args`` on, as :func:`split_ros_args` gives
    them). Raises ValueError for what rcl would refuse."""
    out = RosArgs(tokens=list(args))
    if args and args[0] != "--ros-args":
        raise ValueError(f"ROS arguments start with --ros-args, not {args[0]!r}")
    i = 1
    while i < len(args):
        tok = args[i]
        if tok == "--":
            out.rest = list(args[i + 1:])
            break
        if tok == "--ros-args" or tok in _FLAGS:
            i += 1
            continue
        if tok not in _WITH_VALUE:
            raise ValueError(f"--ros-args: unknown argument {tok!r}")
        if i + 1 >= len(args):
            raise ValueError(f"--ros-args: {tok} needs a value")
        kind, value = _WITH_VALUE[tok], args[i + 1]
        if kind == "param":
            node, name, text = _rule(value, "parameter")
            try:
                parsed = yaml.safe_load(text) if text else ""
            except yaml.YAMLError as exc:
                raise ValueError(f"--ros-args: parameter {value!r}: not YAML ({exc})") from exc
            out.params.append((node, name, parsed))
        elif kind == "remap":
            out.remaps.append(_rule(value, "remapping"))
        elif kind == "params_file":
            out.params_files.append(Path(value))
        i += 2
    return out
