"""``tmkit validate`` and ``tmkit cat``: plan-file commands."""

from __future__ import annotations

import sys

import click
import orjson

from tmkit_planner import planfile
from tmkit_planner.planfile import Action, MotionPlan, Plan, PlanFileError, Reparent


def report_parse_error(err: PlanFileError) -> None:
    """Print every error of a failed parse as ``FILE:LINE:COL: error: MESSAGE``."""
    for e in err.errors:
        click.echo(f"{e.filename}:{e.line}:{e.column}: error: {e.message}", err=True)
    if len(err.errors) >= planfile.MAX_REPORTED_ERRORS:
        click.echo(f"{err.filename}: too many errors, stopped after {len(err.errors)}", err=True)


def load_plan_or_exit(path: str) -> Plan:
    """Parse ``path`` (``-`` is stdin); on error report and exit 1."""
    try:
        if path == "-":
            return planfile.parse_stream(sys.stdin.buffer, filename="<stdin>")
        return planfile.parse_file(path)
    except PlanFileError as e:
        report_parse_error(e)
        raise SystemExit(1) from None
    except OSError as e:
        click.echo(f"{path}: error: {e.strerror or e}", err=True)
        raise SystemExit(1) from None


def plan_to_jsonable(plan: Plan) -> dict:
    ops: list[dict] = []
    for op in plan.ops:
        if isinstance(op, Action):
            ops.append({"type": "action", "action": op.text})
        elif isinstance(op, MotionPlan):
            ops.append({"type": "motion_plan", "variables": list(op.variables), "waypoints": op.waypoints})
        elif isinstance(op, Reparent):
            ops.append({"type": "reparent", "frame": op.frame, "new_parent": op.new_parent})
    return {"ops": ops}


def counts_line(plan: Plan) -> str:
    """What ``plan`` holds, as ``validate`` prints it: the ops after a start header, and the
    header itself (a first motion plan of one waypoint, TMKit's ``q0.tmp``) named apart."""
    s = plan.summary()
    counts = (
        f"{s.ops} ops, {s.actions} actions, {s.motion_plans} motion plans, "
        f"{s.waypoints} waypoints, {s.reparents} reparents"
    )
    if not s.start_header:
        return counts
    header = f"1 motion plan of 1 waypoint, {len(plan.ops[0].variables)} variables"
    if not s.ops:
        return f"a start configuration: {header}; no ops after it"
    return f"{counts}, after a start header ({header})"


@click.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, allow_dash=True))
def validate(files: tuple[str, ...]) -> None:
    """Parse plan FILES; print one summary line per file.

    Exits 1 if any file is invalid, printing FILE:LINE:COL: error: MESSAGE on
    stderr for each error found.
    """
    bad = 0
    for path in files:
        try:
            plan = planfile.parse_stream(sys.stdin.buffer, "<stdin>") if path == "-" else planfile.parse_file(path)
        except PlanFileError as e:
            report_parse_error(e)
            bad += 1
            continue
        except OSError as e:
            click.echo(f"{path}: error: {e.strerror or e}", err=True)
            bad += 1
            continue
        click.echo(f"{path}: ok: {counts_line(plan)}")
    if bad:
        raise SystemExit(1)


@click.command()
@click.argument("file", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--json", "as_json", is_flag=True, help="Print the plan as JSON instead.")
def cat(file: str, as_json: bool) -> None:
    """Print plan FILE in canonical form (comments dropped, floats shortest round-trip)."""
    plan = load_plan_or_exit(file)
    out = sys.stdout
    if as_json:
        out.write(orjson.dumps(plan_to_jsonable(plan), option=orjson.OPT_SERIALIZE_NUMPY).decode())
        out.write("\n")
    else:
        planfile.write(plan, out)
    out.flush()
