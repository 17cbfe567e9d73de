"""`aicon-lifecycle`: the state of managed (lifecycle) nodes, what `ros2 lifecycle` does.

    aicon-lifecycle nodes                 managed nodes on the graph
    aicon-lifecycle get NODE              its state, e.g. "inactive [2]"
    aicon-lifecycle list NODE             the transitions available from its state
    aicon-lifecycle set NODE TRANSITION   configure, activate, deactivate, cleanup, shutdown

Through the standard services ``NODE/get_state``, ``NODE/get_available_transitions`` and
``NODE/change_state`` (lifecycle_msgs). ``set`` exits 1 when the node refuses the transition
(not available from its state, or its callback failed: the node's log says why). Options:
``--timeout S`` (waiting for the node and each answer; configure compiles, so it may take a
while), and ROS arguments after ``--ros-args``. ``set NODE shutdown`` returns once the node has
left the graph (or after the timeout, with a note).
"""

from __future__ import annotations

import argparse
import sys

from aicon_ros.tools.service import ServiceCaller, ToolError, node_name, tool_main

TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="aicon-lifecycle", description=__doc__.splitlines()[0])
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--timeout", type=float, default=30.0,
                        help="s to wait for the node and for each answer (default 30)")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("nodes", parents=[common], help="managed nodes on the graph")
    for name, what in (("get", "the node's state"), ("list", "available transitions")):
        sub.add_parser(name, parents=[common], help=what).add_argument("node")
    st = sub.add_parser("set", parents=[common], help="trigger a transition")
    st.add_argument("node")
    st.add_argument("transition", help=f"one of {', '.join(TRANSITIONS)} (or a transition id)")
    return p


def run(args, ros_args) -> int:
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState

    with ServiceCaller("aicon-lifecycle", ros_args) as caller:
        if args.command == "nodes":
            nodes = sorted(n.removesuffix("/get_state") for n, types in caller.services()
                           if n.endswith("/get_state") and "lifecycle_msgs/srv/GetState" in types)
            print("\n".join(nodes))
            return 0
        node = node_name(args.node)
        if args.command == "get":
            st = caller.call(GetState, f"{node}/get_state", GetState.Request(), args.timeout,
                             node).current_state
            print(f"{st.label} [{st.id}]")
            return 0
        if args.command == "list":
            resp = caller.call(GetAvailableTransitions, f"{node}/get_available_transitions",
                               GetAvailableTransitions.Request(), args.timeout, node)
            for t in resp.available_transitions:
                print(f"- {t.transition.label} [{t.transition.id}]\n\tStart: "
                      f"{t.start_state.label}\n\tGoal: {t.goal_state.label}")
            return 0
        req = ChangeState.Request()
        if args.transition.isdigit():
            req.transition = Transition(id=int(args.transition))
        else:
            req.transition = Transition(label=args.transition)
        available = caller.call(GetAvailableTransitions, f"{node}/get_available_transitions",
                                GetAvailableTransitions.Request(), args.timeout, node)
        labels = {t.transition.label for t in available.available_transitions}
        ids = {str(t.transition.id) for t in available.available_transitions}
        if args.transition not in labels | ids:
            state = caller.call(GetState, f"{node}/get_state", GetState.Request(),
                                args.timeout, node).current_state.label
            raise ToolError(f"{node}: no transition {args.transition!r} from state {state} "
                            f"(available: {', '.join(sorted(labels)) or 'none'})")
        resp = caller.call(ChangeState, f"{node}/change_state", req, args.timeout, node)
        if not resp.success:
            state = caller.call(GetState, f"{node}/get_state", GetState.Request(),
                                args.timeout, node).current_state.label
            raise ToolError(f"{node}: transition {args.transition!r} failed, state now "
                            f"{state} (the node's log says why)")
        print("Transitioning successful")
        shutdowns = {"shutdown", *(str(getattr(Transition, f"TRANSITION_{st}_SHUTDOWN"))
                                   for st in ("UNCONFIGURED", "INACTIVE", "ACTIVE"))}
        if args.transition in shutdowns and not caller.wait_gone(node, args.timeout):
            print(f"(finalized, but still on the graph after {args.timeout:g} s)",
                  file=sys.stderr)
        return 0


def main(argv: list[str] | None = None) -> int:
    return tool_main("aicon-lifecycle", build_parser, run, argv)


if __name__ == "__main__":
    sys.exit(main())
