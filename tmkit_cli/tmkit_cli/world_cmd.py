"""``tmkit world [--json]``: print the current world (``tmkit/world``, transient local).

The executor publishes it at start, after every reparent and at the end of every
goal: robot configuration, every frame's parent and pose, the held frames.

Exit status: 0 printed; 2 no world publisher, or none answered in ``--wait`` s; 130 interrupted.
"""

from __future__ import annotations

import json
import time

import click

from .rosclient import ClientError, client_session


@click.command("world")
@click.option("--json", "as_json", is_flag=True, help="Print the world as one JSON object.")
@click.option("--wait", default=5.0, show_default=True, help="Seconds to wait for a world.")
def world(as_json: bool, wait: float) -> None:
    """Print the current world: robot configuration, frames, held objects (tmkit/world)."""
    import rclpy

    from tmkit_ros.interfaces import WORLD_QOS, WORLD_TOPIC
    from tmkit_ros.worldmsg import WorldStateMsg, msg_to_world

    with client_session("tmkit_world") as node:
        got: list = []
        node.create_subscription(WorldStateMsg, WORLD_TOPIC, got.append, WORLD_QOS)
        deadline = time.monotonic() + wait
        while not got:
            if time.monotonic() > deadline:
                topic = node.resolve_topic_name(WORLD_TOPIC)
                who = "no publisher" if node.count_publishers(topic) == 0 else "a publisher but no message"
                raise ClientError(f"no world on {topic} within {wait:g} s ({who}); start one with: tmkit node executor")
            rclpy.spin_once(node, timeout_sec=0.05)
        w = msg_to_world(max(got, key=lambda m: m.version))
        click.echo(json.dumps(w.to_dict(), indent=None if as_json else 2) if as_json else w.describe())
