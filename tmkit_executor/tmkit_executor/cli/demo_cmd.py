"""``tmkit demo``: the main job.

Runs the plan-file pipeline on the bundled example plan: parse and validate it,
print its summary, write it back canonically, and check it against its scene when
the scene checker is available.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

import click

from tmkit_planner import planfile


def example_plan_path(name: str = "sussman_panda.tmp") -> Path:
    return Path(str(resources.files("tmkit_executor") / "examples" / name))


@click.command()
@click.option("-o", "--output-dir", default="out/demo", show_default=True, type=click.Path(file_okay=False))
def demo(output_dir: str) -> None:
    """Run the demo pipeline and print a summary."""
    src = example_plan_path()
    click.echo(f"[1/4] parsing {src}")
    try:
        plan = planfile.parse_file(src)
    except planfile.PlanFileError as e:
        raise click.ClickException(str(e)) from None
    click.echo(f"      {plan.summary()}")
    os.makedirs(output_dir, exist_ok=True)
    out = Path(output_dir) / src.name
    planfile.write_file(plan, out, header=f"canonical copy of {src.name}")
    click.echo(f"[2/4] wrote {out}")
    if planfile.parse_file(out) != plan:
        raise click.ClickException(f"{out} does not read back as the plan that was written")
    click.echo("[3/4] re-read it: identical")
    from tmkit_planner.checker import check_plan
    from tmkit_planner.scene import load_scene

    click.echo("[4/4] checking it against the panda_blocks scene (Pinocchio + coal)")
    report = check_plan(load_scene("panda_blocks"), plan)
    click.echo(f"      {report.summary()}")
    if not report.ok:
        raise click.ClickException("the example plan does not pass the checker")
