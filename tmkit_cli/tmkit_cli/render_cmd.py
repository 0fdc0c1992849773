"""``tmkit render`` and ``tmkit plot``: pictures of a plan (headless).

``tmkit render PLAN --scene SCENE... -o OUT`` (``--scene`` repeated merges scenes in
order, as ``tmkit check`` does) draws a storyboard (``.png``,
``.svg``, ``.pdf``: the scene at the start and after every action) or an
animation of the timed execution (``.gif``).  ``tmkit plot PLAN -o OUT``
plots joint positions and velocities over time.

Exit status: 0 on success; 1 when the plan (or start file) cannot be read or
parsed (``FILE:LINE:COL: error: MESSAGE``) or cannot be drawn over the scene
(variables not in the robot, bad reparents, no motions to animate or plot);
2 when the scene cannot be loaded and for usage errors (unknown option,
unknown output format).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path

import click

from tmkit_cli.options import positive, scene_option, speed_scale_option, start_option
from tmkit_cli.planfile_cmds import load_plan_or_exit
from tmkit_cli.startconf import start_or_exit, start_q_or_exit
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

__all__ = ["SCENES_HELP", "load_scenes", "plot", "render"]

_RENDER_FORMATS = (".png", ".svg", ".pdf", ".gif")
_PLOT_FORMATS = (".png", ".svg", ".pdf")


def _read_plan(path: str) -> Plan:
    """Parse ``path``; on error print ``FILE:LINE:COL: error: MESSAGE`` and exit 1."""
    return load_plan_or_exit(path)


def load_scenes(names: tuple[str, ...] | str, start: Mapping[str, float] | None = None) -> SceneModel:
    """The scene of the ``--scene`` arguments ``names``: one scene name or file, or several
    (scenes, URDFs, robray files) merged in order as ``tmkit check`` merges them; ``start``
    is the start configuration a bare URDF robot takes. Raises SceneError or RobrayError."""
    if isinstance(names, str):
        names = (names,)
    args = [part for a in names for part in split_scene_arg(a)]
    if len(args) == 1 and not (is_robray(args[0]) or is_urdf(args[0])):
        return load_scene(args[0])
    return load_scene_args(args, start=start, warn=lambda m: click.echo(f"warning: {m}", err=True))


def _scene_and_start(names: tuple[str, ...], start_path: str | None, plan: Plan, plan_path: str):
    """(scene, start): the scene of ``names``; the start ``--start`` when given, else the
    plan's start header, else None (the scene's). Exits 2 on a scene that cannot be loaded."""
    from tmkit_planner.scene.robray import RobrayError

    values = start_or_exit(plan, start_path, code=1)
    try:
        scene = load_scenes(names, start=values)
    except (SceneError, RobrayError) as e:
        click.echo(f"error: {e}", err=True)
        raise SystemExit(2) from None
    if values is not None and is_urdf(scene.spec.robot.source):
        return scene, scene.start_q.copy()  # a bare URDF robot starts there (as tmkit check)
    where = start_path if start_path is not None else f"{plan_path}: start header"
    return scene, start_q_or_exit(scene, values, where)


def _output(allowed: tuple[str, ...]):
    def check(ctx: click.Context, param: click.Parameter, value: str) -> str:
        ext = Path(value).suffix.lower()
        if ext not in allowed:
            raise click.BadParameter(f"unknown format {ext or '(no extension)'!r}; use one of {', '.join(allowed)}")
        return value

    return check


#: The ``--scene`` help of every command that draws a plan (as ``tmkit check``'s).
SCENES_HELP = (
    "Bundled scene name (e.g. panda_blocks), a scene YAML file, a URDF (path or package://) "
    "or a .robray file; repeat to merge several in order, as tmkit check does"
)
_scene_option = scene_option(SCENES_HELP, multiple=True)
_start_option = start_option()
_speed_option = speed_scale_option()


@click.command("render")
@click.argument("plan", type=click.Path(dir_okay=False))
@_scene_option
@click.option(
    "--output",
    "-o",
    required=True,
    metavar="OUT",
    callback=_output(_RENDER_FORMATS),
    help="Output file: .png/.svg/.pdf for a storyboard, .gif for an animation.",
)
@_start_option
@click.option(
    "--fps",
    type=float,
    default=10.0,
    show_default=True,
    callback=positive,
    help="GIF: frames per second of plan time.",
)
@click.option(
    "--max-frames",
    type=click.IntRange(min=2),
    default=200,
    show_default=True,
    help="GIF: at most this many frames (spread over the plan when there would be more).",
)
@_speed_option
@click.option(
    "--mesh",
    type=click.Choice(["collision", "visual"]),
    default="collision",
    show_default=True,
    help="Robot meshes to draw (visual meshes are decimated).",
)
@click.option(
    "--max-faces",
    type=click.IntRange(min=20),
    default=None,
    help="Triangles per robot mesh at most [storyboard 400, GIF 160].",
)
@click.option("--columns", type=click.IntRange(min=1), default=None, help="Storyboard: panels per row.")
@click.option(
    "--dpi",
    type=click.IntRange(min=30, max=600),
    default=100,
    show_default=True,
    help="Storyboard: pixels per inch (a panel is 4 x 3.6 inches).",
)
@click.option("--size", default="640x480", show_default=True, metavar="WxH", help="GIF: frame size in pixels.")
@click.option("--azim", type=float, default=None, help="Camera azimuth in degrees (default: from the scene).")
@click.option("--elev", type=float, default=None, help="Camera elevation in degrees [28].")
@click.option("--title", default=None, help="Title (default: scene, plan file, number of actions).")
def render(
    plan: str,
    scene_name: tuple[str, ...],
    output: str,
    start_path: str | None,
    fps: float,
    max_frames: int,
    speed_scale: float,
    mesh: str,
    max_faces: int | None,
    columns: int | None,
    dpi: int,
    size: str,
    azim: float | None,
    elev: float | None,
    title: str | None,
) -> None:
    """Draw PLAN over a scene: a storyboard of the scene at the start and after
    every action (.png, .svg, .pdf) or an animation of the timed execution (.gif).

    Motions and reparents are applied in order as the checker does; held
    objects move with the hand.  Storyboard panels outline the objects each
    action moved, dash where they were and trace the hand's path.
    """
    from tmkit_executor import render as rnd

    the_plan = _read_plan(plan)
    scene, start = _scene_and_start(scene_name, start_path, the_plan, plan)
    n_actions = len(the_plan.actions)
    if title is None:
        title = f"{scene.name} \u2014 {Path(plan).name}: {n_actions} action{'s' if n_actions != 1 else ''}"
    t0 = time.perf_counter()
    try:
        if Path(output).suffix.lower() == ".gif":
            try:
                w, h = (int(v) for v in size.lower().split("x"))
                if not (64 <= w <= 4096 and 64 <= h <= 4096):
                    raise ValueError
            except ValueError:
                raise click.BadParameter(
                    f"expected WxH in pixels (64..4096), got {size!r}", param_hint="--size"
                ) from None
            info = rnd.render_animation(
                scene,
                the_plan,
                output,
                fps=fps,
                max_frames=max_frames,
                start=start,
                speed_scale=speed_scale,
                size=(w, h),
                mesh=mesh,
                max_faces=max_faces or 160,
                azim=azim,
                elev=elev,
                title=title,
            )
            click.echo(
                f"{output}: {info.frames} frames, {info.width}x{info.height}, plan {info.duration:.1f} s "
                f"({time.perf_counter() - t0:.1f} s)"
            )
        else:
            lay = rnd.render_storyboard(
                scene,
                the_plan,
                output,
                start=start,
                title=title,
                columns=columns,
                dpi=dpi,
                mesh=mesh,
                max_faces=max_faces or 400,
                azim=azim,
                elev=elev,
            )
            click.echo(
                f"{output}: {len(lay.panels)} panels ({lay.rows}x{lay.columns}), {lay.width}x{lay.height} px "
                f"({time.perf_counter() - t0:.1f} s)"
            )
    except rnd.RenderError as e:
        click.echo(f"{plan}: error: {e}", err=True)
        raise SystemExit(1) from None


@click.command("plot")
@click.argument("plan", type=click.Path(dir_okay=False))
@_scene_option
@click.option(
    "--output",
    "-o",
    required=True,
    metavar="OUT",
    callback=_output(_PLOT_FORMATS),
    help="Output file (.png, .svg or .pdf).",
)
@_start_option
@_speed_option
@click.option("--dpi", type=click.IntRange(min=30, max=600), default=100, show_default=True, help="Pixels per inch.")
@click.option("--title", default=None, help="Title (default: scene, plan file, duration).")
def plot(
    plan: str,
    scene_name: tuple[str, ...],
    output: str,
    start_path: str | None,
    speed_scale: float,
    dpi: int,
    title: str | None,
) -> None:
    """Plot joint positions and velocities of PLAN over time, timed as the
    executor streams it (URDF velocity limits), with the actions marked."""
    from tmkit_executor import render as rnd

    the_plan = _read_plan(plan)
    scene, start = _scene_and_start(scene_name, start_path, the_plan, plan)
    try:
        info = rnd.plot_joints(
            scene,
            the_plan,
            output,
            start=start,
            speed_scale=speed_scale,
            dpi=dpi,
            title=title,
            plan_name=Path(plan).name,
        )
    except rnd.RenderError as e:
        click.echo(f"{plan}: error: {e}", err=True)
        raise SystemExit(1) from None
    click.echo(f"{output}: {len(info.joints)} joints, {info.samples} samples, {info.duration:.1f} s")
