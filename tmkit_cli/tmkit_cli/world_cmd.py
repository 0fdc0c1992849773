"""``tmkit world [--json] [--world-source NODE]``: print the world of the executor followed.

The executor publishes its world on ``tmkit/world`` (transient local) at start, after
every reparent and at the end of every goal: robot configuration, every frame's parent
and pose, the held frames.  Any peer on the domain can publish there too, so this
command follows the planner's and the monitor's rule (``world_source``): it takes the
world only from one node (default ``tmkit_executor`` of the namespace), validates it
(:mod:`tmkit_planner.scene.worldgate`: against its scene when that is a bundled scene
or ``--scene`` names one, else the checks that need no scene), and names on stderr the
other nodes whose worlds it heard and ignored.

The world is latched: it comes as soon as discovery has matched this client with the
executor; nothing waits longer than that.

Exit status: 0 printed; 2 no world from the source within ``--wait`` s, or its world
refused (the message says which and why); 130 interrupted.
"""

from __future__ import annotations

import json
import threading
import time

import click

from .rosclient import ClientError, client_session

#: Seconds between looks at the graph for the node of a publisher whose world came first.
_POLL = 0.02


def _preload() -> threading.Thread:
    """Import the scene code while discovery runs (it is needed once the world is here)."""

    def run() -> None:
        import tmkit_planner.scene.worldgate  # noqa: F401
        import tmkit_ros.worldmsg  # noqa: F401

    t = threading.Thread(target=run, name="tmkit-world-preload", daemon=True)
    t.start()
    return t


@click.command("world")
@click.option("--json", "as_json", is_flag=True, help="Print the world as one JSON object.")
@click.option("--wait", default=5.0, show_default=True, help="Seconds to wait for the source's world.")
@click.option(
    "--world-source",
    default="",
    metavar="NODE",
    help="The node whose world is taken, as the planner's and the monitor's world_source: fully "
    "qualified, or relative to the namespace; default tmkit_executor of the namespace.",
)
@click.option(
    "-s",
    "--scene",
    "scene_name",
    default=None,
    metavar="SCENE",
    help="Validate the world against this scene (default: the bundled scene the world names).",
)
def world(as_json: bool, wait: float, world_source: str, scene_name: str | None) -> None:
    """Print the current world of the executor followed: robot configuration, frames, held objects."""
    from tmkit_msgs.msg import WorldState as WorldStateMsg  # the type alone: the scene code loads meanwhile
    from tmkit_ros.interfaces import WORLD_READER_QOS, WORLD_TOPIC
    from tmkit_ros.sourced import RawSubscription, Senders, expected_node

    with client_session("tmkit_world") as node:
        source = expected_node(node, world_source)
        sub = RawSubscription(node, WorldStateMsg, WORLD_TOPIC, WORLD_READER_QOS)
        preload = _preload()  # discovery and matching run meanwhile
        try:
            msg, others = _take_world(node, sub, Senders(node, WORLD_TOPIC), source, wait)
        finally:
            sub.destroy()
        preload.join()
        w = _validated(msg, source, scene_name)
        if others:
            heard = ", ".join(f"{n} ({k} world{'s' if k > 1 else ''})" for n, k in sorted(others.items()))
            click.echo(
                f"tmkit world: ignored worlds on {sub.topic} from {heard}: not {source} (--world-source)", err=True
            )
        click.echo(json.dumps(w.to_dict()) if as_json else w.describe())


def _take_world(node, sub, senders, source: str, wait: float):
    """The newest world ``source`` sent, and {node: count} of the worlds others sent meanwhile."""
    deadline = time.monotonic() + wait
    held: list = []  # taken before the graph named their publisher
    others: dict[str, int] = {}
    mine: list = []
    while True:
        held.extend(sub.take())
        waiting = []
        for t in held:
            name = senders.lookup(t.gid)
            if not name:
                waiting.append(t)
            elif name == source:
                mine.append(t)
            else:
                others[name] = others.get(name, 0) + 1
        held = waiting
        decoded = []
        for t in mine:
            try:
                decoded.append(sub.decode(t))
            except Exception as e:  # a message that does not decode is refused like a bad world
                raise ClientError(f"refused a world of {source}: it does not decode ({e})") from None
        if decoded:
            return max(decoded, key=lambda m: m.version), others
        if time.monotonic() > deadline:
            raise ClientError(_nothing(node, sub.topic, source, wait, others, held))
        sub.wait(_POLL if held else min(0.2, max(0.0, deadline - time.monotonic())))


def _nothing(node, topic: str, source: str, wait: float, others: dict[str, int], held: list) -> str:
    from tmkit_ros.nodeutil import publisher_names

    why = f"no world from {source} on {topic} within {wait:g} s"
    if others:
        return (
            f"{why}; worlds came only from {', '.join(sorted(others))}, ignored (not the world source); "
            f"name another source with --world-source NODE"
        )
    if held:
        return f"{why}; {len(held)} world(s) came from publishers the graph does not name yet"
    pubs = publisher_names(node, topic)
    if pubs:
        return f"{why} (publishers: {', '.join(pubs)})"
    return f"{why} (no publisher); start one with: tmkit node executor"


def _validated(msg, source: str, scene_name: str | None):
    """The world of ``msg`` once the gate accepts it; ClientError naming why not."""
    from tmkit_planner.scene import ReparentError, SceneError, bundled_scenes, load_scene
    from tmkit_planner.scene.world import WorldError
    from tmkit_planner.scene.worldgate import check_values, validate_world
    from tmkit_ros.worldmsg import msg_to_world

    refused = f"refused the world (version {msg.version}) of {source}"
    try:
        w = msg_to_world(msg)
        check_values(w)
        name = scene_name or (w.scene if w.scene in bundled_scenes() else None)
        if name is None:
            click.echo(
                f"tmkit world: scene {w.scene!r} is not bundled: the world is checked without it "
                "(pass --scene SCENE to check it against its scene)",
                err=True,
            )
        else:
            try:
                scene = load_scene(name)
            except (SceneError, OSError) as e:
                raise ClientError(f"scene {name}: {e}") from None
            validate_world(w, scene)
    except (WorldError, ReparentError) as e:
        raise ClientError(f"{refused}: {str(e).removeprefix('world: ')}") from None
    return w
