"""``tmkit check``: check a plan file against a scene (limits, collisions, jumps).

Exit status: 0 when the plan is valid, 1 when it is not (or when the plan or
start file cannot be read or parsed), 2 when the scene cannot be loaded (and
for usage errors).
"""

from __future__ import annotations

import math

import click
import orjson

from tmkit_cli.options import positive, retired_option, scene_option, start_option
from tmkit_cli.planfile_cmds import load_plan_or_exit
from tmkit_cli.startconf import start_or_exit, start_q_or_exit
from tmkit_planner import defaults
from tmkit_planner.checker import CLEARANCE_MODES, DEFAULT_JUMP_TOLERANCE, Checker, check_plan_with
from tmkit_planner.planfile import Plan
from tmkit_planner.scene import (
    SceneError,
    SceneModel,
    is_robray,
    is_urdf,
    load_scene,
    load_scene_args,
    split_scene_arg,
)


def summary_line(report, counts) -> str:
    """The check's outcome with the plan's counts as :meth:`Plan.summary` defines them."""
    if report.ok:
        pair = f" ({report.closest_pair[0]} <-> {report.closest_pair[1]})" if report.closest_pair else ""
        md = report.min_distance
        if report.certified:
            if md is None:
                clear = "no pair to keep apart"
            else:
                clear = f"certified clearance >= {md * 1e3:.3g} mm{pair}"
                if report.clearance_at is not None:
                    op, seg, frac = report.clearance_at
                    clear += f" at op {op}, {frac:.3f} of the way from waypoint {seg} to {seg + 1}"
            return (
                f"plan valid: {counts}; every motion certified collision-free between its waypoints "
                f"({report.states_checked} configurations evaluated), {clear}"
            )
        clear = "n/a" if md is None or not math.isfinite(md) else f"{md:.4f} m"
        return (
            f"plan valid: {counts}; {report.states_checked} states sampled at resolution "
            f"{report.resolution:g} (not certified), minimum clearance {clear}{pair}"
        )
    return report.summary()


def _read_plan(path: str) -> Plan:
    """Parse ``path``; on error print ``FILE:LINE:COL: error: MESSAGE`` and exit 1."""
    return load_plan_or_exit(path)


def _assumed_world(path: str):
    """The world the plan file at ``path`` says it was made for (its ``tmkit-world`` header), or
    None; a malformed header is reported as ``FILE:LINE:COL`` and exits 1."""
    from tmkit_planner.planfile import PlanFileError, decode, read_bytes
    from tmkit_planner.scene.assumed import read_header

    if path == "-":
        return None  # stdin was read once, by the parser
    try:
        return read_header(decode(read_bytes(path), path), filename=path)
    except PlanFileError as e:
        from tmkit_cli.planfile_cmds import report_parse_error

        report_parse_error(e)
        raise SystemExit(1) from None


@click.command("check")
@click.argument("plan", type=click.Path(dir_okay=False))
@scene_option(
    "Bundled scene name (e.g. panda_blocks), a scene YAML file, a URDF (path or package://) "
    "or a .robray file; repeat to merge several in order, as TMKit's command line does",
    multiple=True,
)
@start_option()
@click.option(
    "--resolution",
    type=float,
    default=defaults.CHECK_RESOLUTION,
    show_default=True,
    callback=positive,
    help="Motions are certified collision-free between samples; this joint step (rad, or m) applies only to a "
    "model that cannot be certified (the sampled fallback).",
)
@click.option(
    "--jump-tolerance",
    type=float,
    default=DEFAULT_JUMP_TOLERANCE,
    show_default=True,
    callback=positive,
    help="Largest allowed gap between a motion's first waypoint and the current configuration.",
)
@click.option(
    "--clearance",
    type=click.Choice(CLEARANCE_MODES),
    default="waypoints",
    show_default=True,
    help="Where the minimum clearance is computed (collision checking always covers every state).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@retired_option("-r", use="--resolution", why="-r is --rate everywhere")
def check(
    plan: str,
    scene_name: tuple[str, ...],
    start_path: str | None,
    resolution: float,
    jump_tolerance: float,
    clearance: str,
    as_json: bool,
) -> None:
    """Check PLAN against a scene: joint limits, self and world collisions
    (with held objects), jumps between motions, and reparents.

    Prints a summary and exits 0 when the plan is valid; otherwise prints the
    first violation (op index, waypoint, what was violated) and exits 1.
    """
    from tmkit_planner.scene.robray import RobrayError

    the_plan = _read_plan(plan)
    values = start_or_exit(the_plan, start_path, code=1)
    try:
        args = [part for a in scene_name for part in split_scene_arg(a)]
        if len(args) == 1 and not (is_robray(args[0]) or is_urdf(args[0])):
            scene: SceneModel = load_scene(args[0])
        else:
            scene = load_scene_args(args, start=values, warn=lambda m: click.echo(f"warning: {m}", err=True))
    except (SceneError, RobrayError) as e:
        click.echo(f"error: {e}", err=True)
        raise SystemExit(2) from None
    start = None
    if values is not None and is_urdf(scene.spec.robot.source):
        start = scene.start_q.copy()  # a bare URDF robot starts there (limits applied, see tmkit tmsmt)
    else:
        start = start_q_or_exit(scene, values, start_path or plan, what="start configuration: ")
    report = check_plan_with(
        Checker(scene),
        the_plan,
        start=start,
        resolution=resolution,
        jump_tolerance=jump_tolerance,
        clearance=clearance,
        world=_assumed_world(plan),
    )
    counts = the_plan.summary()
    if as_json:
        d = report.to_dict()
        d["plan"] = plan
        d["scene"] = scene.name
        # the plan's counts (Plan.summary: a start header is not a motion); motions: those checked
        d["ops"] = counts.ops
        d["start_header"] = counts.start_header
        click.echo(orjson.dumps(d, option=orjson.OPT_INDENT_2).decode())
    else:
        click.echo(f"{plan}: {summary_line(report, counts)}")
    from tmkit_cli import exit_now

    exit_now(0 if report.ok else 1)
