"""Calling a running node's services from a command-line tool (``aicon-param``,
``aicon-lifecycle``): one short-lived node in its own rclpy context, and errors a user can read.

:func:`node_name` normalises a node name as the tools take it (``aicon_node``,
``/robot1/aicon_node``). :class:`ServiceCaller` waits for a service (``ToolError`` naming the
node when it does not appear: not running, wrong name, another ROS_DOMAIN_ID) and calls it with a
timeout. Arguments after ``--ros-args`` go to rclpy, as with any ROS executable.
"""

from __future__ import annotations

import os
import sys
import time


class ToolError(Exception):
    """A failure the tool reports as one line and a non-zero exit."""


def tool_main(prog: str, build_parser, run, argv: list[str] | None = None) -> int:
    """A tool's ``main``: our arguments parsed, the rest (``--ros-args ...``) passed to
    ``run(args, ros_args)``; a ToolError is one line ``<prog> <command>: error: ...`` and exit
    code 1; Ctrl-C 130; a reader that left (``| head``) ends it quietly."""
    from aicon_ros.rosargs import split_ros_args

    argv = sys.argv[1:] if argv is None else list(argv)
    ours, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(ours)
    try:
        return run(args, ros_args)
    except ToolError as exc:
        print(f"{prog} {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader left (| head): nothing more to say
        sys.stdout = open(os.devnull, "w")
        return 0


def node_name(name: str) -> str:
    """``/ns/node`` from ``node``, ``ns/node`` or ``/ns/node`` (ToolError when empty)."""
    name = name.strip()
    if not name.strip("/"):
        raise ToolError("no node name given")
    return "/" + name.strip("/")


class ServiceCaller:
    """A tool's node in a context of its own; use as a context manager."""

    def __init__(self, tool: str, ros_args: list[str] | None = None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from aicon_ros.errors import summary
        from aicon_ros.rosargs import check_params_file, params_files_in

        self.tool = tool
        self.context = rclpy.Context()
        try:
            for path in params_files_in(list(ros_args or [])):
                check_params_file(path)
            rclpy.init(args=[tool, *(ros_args or [])], context=self.context)
        except Exception as exc:  # bad ROS arguments or params file
            raise ToolError(summary(exc)) from exc
        self.node = rclpy.create_node(f"{tool.replace('-', '_')}_{os.getpid()}",
                                      context=self.context,
                                      start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> ServiceCaller:
        return self

    def __exit__(self, *exc) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()

    def call(self, srv_type, name: str, request, timeout: float, what: str):
        """The response of service ``name``; ToolError if it is not there within ``timeout``
        s or does not answer within ``timeout`` s more."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise ToolError(f"{what}: service {name} not available within {timeout:g} s "
                                "(is the node running, with this name and ROS_DOMAIN_ID?)")
            future = client.call_async(request)
            end = time.monotonic() + timeout
            while not future.done() and time.monotonic() < end:
                self.executor.spin_once(timeout_sec=0.05)
            if not future.done():
                raise ToolError(f"{what}: no answer from {name} within {timeout:g} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def wait_gone(self, node: str, timeout: float) -> bool:
        """True once ``node`` (``/ns/name``) is no longer on the graph, False after ``timeout``
        s. A tool that ends a node (shutdown) waits for it before destroying its own
        participant: the two destroyed at once once hung the tool's ``destroy_node``."""
        ns, _, name = node.rpartition("/")
        ns = ns or "/"
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if (name, ns) not in self.node.get_node_names_and_namespaces():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return False

    def services(self, settle: float = 2.0, limit: float = 10.0) -> list[tuple[str, list[str]]]:
        """The graph's services once discovery has settled: no change for ``settle`` s after
        another node appeared (at most ``limit`` s; none appearing: what there is)."""
        own = self.node.get_fully_qualified_name()
        start = time.monotonic()
        last, stable_since = None, start
        while time.monotonic() - start < limit:
            now = sorted((n, sorted(t)) for n, t in self.node.get_service_names_and_types()
                         if not n.startswith(own + "/"))
            if now != last:
                last, stable_since = now, time.monotonic()
            elif now and time.monotonic() - stable_since >= settle:
                break
            self.executor.spin_once(timeout_sec=0.05)
        return last or []
