"""``tmkit node NAME [ROS ARGS...]``: run one of the tmkit nodes in this process.

The same nodes run with ``ros2 run tmkit_planner planner_node`` etc. on a full ROS 2
install; here the ``ros2`` CLI is not available, so this command passes every
argument after NAME through to the node (``--ros-args -p scene:=panda_blocks``).
"""

from __future__ import annotations

import importlib

import click

#: node name -> module whose ``main(args: list[str] | None) -> int`` runs it
NODES: dict[str, str] = {
    "planner": "tmkit_planner.ros.planner_node",
    "dispatcher": "tmkit_planner.ros.dispatcher_node",
    "executor": "tmkit_executor.ros.executor_node",
    "monitor": "tmkit_executor.ros.monitor_node",
    "recorder": "tmkit_executor.ros.recorder_node",
    "sim": "tmkit_executor.ros.sim_node",
}


@click.command(context_settings={"ignore_unknown_options": True, "allow_interspersed_args": False})
@click.argument("name", type=click.Choice(sorted(NODES)))
@click.argument("ros_args", nargs=-1, type=click.UNPROCESSED)
def node(name: str, ros_args: tuple[str, ...]) -> None:
    """Run node NAME (planner, dispatcher, executor, monitor, recorder, sim) with ROS_ARGS passed through.

    Example: tmkit node executor --ros-args -p scene:=panda_blocks -p rate:=500.0
    """
    import os

    args = list(ros_args)
    ns = os.environ.get("TMKIT_NAMESPACE", "").strip()
    if ns:  # tmkit --namespace /r1 node ...: the node runs in that namespace
        ns = "/" + ns.strip("/")
        args += ["-r", f"__ns:={ns}"] if "--ros-args" in args else ["--ros-args", "-r", f"__ns:={ns}"]
    from tmkit_ros.nodeutil import guard_startup

    guard_startup(f"tmkit_{name}")  # a stop signal while the node's modules load ends it at once, status 0
    module = importlib.import_module(NODES[name])
    raise SystemExit(module.main([f"tmkit_{name}", *args]))
