"""``tmkit record -o DIR [TOPICS...]``: record topics to a rosbag2 bag (MCAP or sqlite3).

The command-line face of :mod:`tmkit_executor.ros.recorder_node`; it stands in for
``ros2 bag record`` and writes the same kind of bag.
"""

from __future__ import annotations

import os
import sys

import click

from tmkit_cli.options import positive, retired_option
from tmkit_executor.bag import STORAGES


@click.command("record")
@click.argument("topics", nargs=-1)
@click.option("-o", "--output", required=True, metavar="DIR", help="Bag directory to create.")
@click.option(
    "--storage", type=click.Choice(sorted(STORAGES)), default="mcap", show_default=True, help="Storage plugin."
)
@retired_option("-s", use="--storage", why="-s is --scene everywhere")
@click.option("-a", "--all", "all_topics", is_flag=True, help="Record every topic (hidden ones only when named).")
@click.option("--overwrite", is_flag=True, help="Replace DIR if it is an existing bag.")
@click.option(
    "-d",
    "--duration",
    type=float,
    default=None,
    callback=positive,
    metavar="SECONDS",
    help="Stop after this many seconds (default: until Ctrl-C / SIGTERM).",
)
@click.option(
    "--discovery-period",
    type=float,
    default=0.1,
    show_default=True,
    callback=positive,
    help="Seconds between polls for new topics (a topic that appears is recorded within this).",
)
@click.option(
    "--flush-period",
    type=float,
    default=0.5,
    show_default=True,
    callback=positive,
    help="Seconds between flushes to disk; a killed recorder loses at most this much.",
)
@click.option(
    "--world-source",
    default="*",
    show_default=True,
    metavar="NODE",
    help="Record tmkit/world, tmkit/reparent and tmkit/action only from this node (the planner's and the "
    "monitor's world_source; relative to the namespace); '*' = every publisher, each listed in the bag.",
)
@click.option(
    "--stream-source",
    default=None,
    metavar="NODE",
    help="Record joint_states only from this node; '*' = every publisher (default: as --world-source).",
)
@click.option(
    "--ready-file",
    type=click.Path(dir_okay=False),
    default=None,
    metavar="FILE",
    help="Create FILE once recording (scripts wait for it); the line 'recording ...' goes to stdout too.",
)
def record(
    topics: tuple[str, ...],
    output: str,
    storage: str,
    all_topics: bool,
    overwrite: bool,
    duration: float | None,
    discovery_period: float,
    flush_period: float,
    world_source: str,
    stream_source: str | None,
    ready_file: str | None,
) -> None:
    """Record TOPICS (names or patterns such as '/tmkit/*') into the bag DIR.

    Default topics: /joint_states, /tmkit/*, /tf, /tf_static and /robot_description.
    Topics that appear later are picked up; QoS follows the publishers (a latched
    /tmkit/plan is recorded too).  Ctrl-C or
    SIGTERM finishes the bag; a bag left by a hard kill opens as it is (at most the last
    flush period lost), and `tmkit bag recover DIR` adds its index.

    Every message is recorded with its publisher: `tmkit bag info` lists the publishers
    of each topic, and `tmkit bag2plan` refuses a topic several nodes published on.
    --world-source/--stream-source keep only one node's execution topics.

    Once the bag is open and topics are being watched, one line `recording DIR
    (STORAGE): TOPICS` is printed on stdout (and FILE of --ready-file is created):
    start the run to be recorded after it.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from tmkit_executor.ros.recorder_node import DEFAULT_TOPICS, RecorderConfig, run

    selected = ("*", *topics) if all_topics else (topics or DEFAULT_TOPICS)
    config = RecorderConfig(
        output=output,
        topics=tuple(selected),
        storage=storage,
        discovery_period=discovery_period,
        flush_period=flush_period,
        overwrite=overwrite,
        world_source=world_source,
        stream_source=world_source if stream_source is None else stream_source,
    )

    def ready(node) -> None:
        if ready_file:
            tmp = f"{ready_file}.tmp-{os.getpid()}"
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(f"{os.getpid()}\n")
            os.replace(tmp, ready_file)
        click.echo(f"recording {output} ({storage}): {' '.join(selected)}")
        sys.stdout.flush()

    rc = run(config, args=["tmkit_record"], duration=duration, echo=lambda m: click.echo(m, err=True), ready=ready)
    raise SystemExit(rc)
