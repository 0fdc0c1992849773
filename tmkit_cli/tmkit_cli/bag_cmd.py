"""``tmkit bag info|recover DIR`` and ``tmkit bag2plan DIR -o PLAN.tmp``.

Exit status: 0 on success, 1 when the bag cannot be read (or recovered, or turned
into a plan), 2 for usage errors.
"""

from __future__ import annotations

import json

import click


def _fail(message: str) -> None:
    click.echo(f"tmkit: error: {message}", err=True)
    raise SystemExit(1)


@click.group("bag")
def bag() -> None:
    """Inspect and repair recorded bags (rosbag2 directories, MCAP or sqlite3)."""


@bag.command("info")
@click.argument("path", type=click.Path(exists=True, file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option(
    "--recover", is_flag=True, help="First recover a bag whose recorder was killed (see `tmkit bag recover`)."
)
def info(path: str, as_json: bool, recover: bool) -> None:
    """Topics, types, message counts, duration, storage and size of the bag PATH."""
    from tmkit_executor.bag import BagError, bag_info, recover_bag
    from tmkit_planner import files

    try:
        files.check_bag(path)
        if recover:
            report = recover_bag(path)
            click.echo(report.format(), err=True)
        result = bag_info(path)
    except (BagError, files.FileRefused) as e:
        _fail(str(e))
        return
    if as_json:
        click.echo(json.dumps(result.to_dict()))
    else:
        click.echo(result.format())


@bag.command("recover")
@click.argument("path", type=click.Path(exists=True, file_okay=False))
def recover(path: str) -> None:
    """Make the bag PATH readable after its recorder was killed (SIGKILL, crash, power).

    Keeps every message that reached the disk (everything up to the recorder's last
    flush), drops a trailing partial MCAP chunk, and rewrites the index and
    metadata.yaml.  A complete bag is left untouched.
    """
    from tmkit_executor.bag import BagError, recover_bag
    from tmkit_planner import files

    try:
        files.check_bag(path)
        report = recover_bag(path)
    except (BagError, files.FileRefused) as e:
        _fail(str(e))
        return
    click.echo(report.format())


@click.command("bag2plan")
@click.argument("path", type=click.Path(exists=True, file_okay=False))
@click.option("-o", "--output", required=True, metavar="PLAN.tmp", help="Plan file to write ('-' for stdout).")
@click.option(
    "-t",
    "--tolerance",
    type=float,
    default=1e-4,
    show_default=True,
    help="Largest joint deviation (rad) of a recorded state from the rebuilt path.",
)
@click.option(
    "-j",
    "--joints",
    default=None,
    metavar="J1,J2,...",
    help="Configuration variables of the motions (default: the joints that moved).",
)
@click.option("--joint-topic", default="/joint_states", show_default=True)
@click.option("--action-topic", default="/tmkit/action", show_default=True)
@click.option("--reparent-topic", default="/tmkit/reparent", show_default=True)
def bag2plan(
    path: str,
    output: str,
    tolerance: float,
    joints: str | None,
    joint_topic: str,
    action_topic: str,
    reparent_topic: str,
) -> None:
    """Rebuild a TMKit plan file from the recorded execution in the bag PATH.

    Actions come from /tmkit/action STARTED events, reparents from /tmkit/reparent,
    and each motion from the joint states between events, reduced to the waypoints
    needed to stay within TOLERANCE.
    """
    if not tolerance >= 0:
        raise click.BadParameter(f"must be >= 0, got {tolerance}", param_hint="--tolerance")
    from tmkit_executor.bag import BagError, bag_to_plan
    from tmkit_planner import files, planfile

    names = [j.strip() for j in joints.split(",") if j.strip()] if joints else None
    try:
        files.check_bag(path)
        plan = bag_to_plan(
            path,
            joints=names,
            tolerance=tolerance,
            joint_topic=joint_topic,
            action_topic=action_topic,
            reparent_topic=reparent_topic,
        )
    except (BagError, ValueError) as e:  # files.FileRefused is a ValueError
        _fail(str(e))
        return
    header = f"rebuilt by tmkit bag2plan from {path} (tolerance {tolerance:g})"
    if output == "-":
        click.echo(planfile.dumps(plan, header=header), nl=False)
    else:
        planfile.write_file(plan, output, header=header)
    click.echo(f"{output}: {plan.summary()}", err=True)
