"""``tmkit scene init URDF -o SCENE.yaml``: write a scene to start from for a robot's URDF.

The planning group, end effector, gripper links, grasp frame (``end_effector_grasp``), a
table and a block within reach and a collision-free ready pose, chosen as
:mod:`tmkit_planner.sceneinit` says; the scene file says what was chosen, for editing.

Exit status: 0 a scene written; 1 a draft written, with a ``# FILL IN:`` comment at each
gap (what a step could not find: the planning group, the grasp frame, a ready pose), each
named on stderr; 2 no draft: a URDF that cannot be read, an unknown ``--tip``, an existing
output without ``--force``.
"""

from __future__ import annotations

import os
from pathlib import Path

import click


@click.group("scene")
def scene() -> None:
    """Scene files: write one to start from (tmkit scene init URDF -o SCENE.yaml)."""


@scene.command("init")
@click.argument("urdf")
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False), default=None, help="Scene file to write (default stdout)."
)
@click.option(
    "--tip", default=None, metavar="LINK", help="Last link of the planning group (default: found from the tree)."
)
@click.option(
    "--grasp-offset",
    type=float,
    nargs=3,
    default=None,
    metavar="X Y Z",
    help="Origin (m) of the grasp frame in the end-effector frame (default: the fingertip midpoint).",
)
@click.option("--name", default=None, help="Scene name (default: the URDF's file name).")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
def init(urdf: str, output: str | None, tip: str | None, grasp_offset, name: str | None, force: bool) -> None:
    """Write a scene for the robot of URDF (a path or package:// URI).

    When a step finds nothing (no ready pose, say), the scene is still written, as a
    draft with a '# FILL IN:' comment at each gap, and the command exits 1 naming them.

    Planning group: the moving joints from the root to the tip (the link before the
    gripper's fingers, or --tip).  End effector: the tool link under the tip
    (tcp, tool, end_effector, eef), with the grasp frame end_effector_grasp on it:
    +z the approach, +y the fingers' closing axis, at the fingertip midpoint.  A table
    and a 5 cm block within the chain's reach, and a collision-free ready pose above it.
    """
    from tmkit_planner.scene import SceneError
    from tmkit_planner.sceneinit import init_scene

    if output is not None and os.path.exists(output) and not force:
        click.echo(f"error: {output} exists; pass --force to overwrite it", err=True)
        raise SystemExit(2)
    out_dir = Path(output).resolve().parent if output is not None else None
    try:
        res = init_scene(
            urdf, tip=tip, grasp_offset=tuple(grasp_offset) if grasp_offset else None, name=name, out_dir=out_dir
        )
    except SceneError as e:
        click.echo(f"error: {e}", err=True)
        raise SystemExit(2) from None
    if output is None:
        click.echo(res.text, nl=False)
    else:
        Path(output).write_text(res.text)
    where = output or "the scene"
    if not res.gaps:
        click.echo(
            f"{where}: planning group {', '.join(res.group)}; end effector {res.end_effector} "
            f"(grasp frame end_effector_grasp); gripper links {', '.join(res.gripper_links)}; "
            f"reach {res.reach:.2f} m",
            err=True,
        )
        return
    n = len(res.gaps)
    click.echo(f"error: {urdf}: {where} is a draft: {n} thing{'s' if n != 1 else ''} to fill in", err=True)
    for gap in res.gaps:
        click.echo(f"  FILL IN {gap}", err=True)
    if output is not None:
        click.echo(f"  (each marked '# FILL IN:' in {output}; see docs/your-robot.md)", err=True)
    raise SystemExit(1)
