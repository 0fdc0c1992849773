"""``tmkit plan --scene ...``: task-motion planning with progress and a summary."""

from __future__ import annotations

import json
import sys
import time

import click

from tmkit_cli.startconf import start_or_exit
from tmkit_planner import planfile


def _read(path: str | None, what: str) -> str | None:
    """The text of a PDDL file (a regular file within its size limit, UTF-8, not empty);
    anything else is ``error: FILE[:LINE:COL]: ...`` and exit 2."""
    if path is None:
        return None
    from tmkit_planner import task

    try:
        text = task.read_pddl_file(path, what)
        task.check_pddl_text(text, path, what.split()[-1])
    except task.TaskError as e:
        click.echo(f"error: {e}", err=True)
        raise SystemExit(2) from None
    return text


def call_plan_tamp(scene, **kwargs):
    """:func:`tmkit_planner.tamp.plan_tamp` for a command: bad input (PDDL, goal, semantics)
    is printed as ``error: ...`` and exits 2; returns the result, solved or not."""
    from tmkit_planner import task
    from tmkit_planner.tamp import plan_tamp

    try:
        return plan_tamp(scene, **kwargs)
    except (task.TaskError, ValueError) as e:
        click.echo(f"error: {e}", err=True)
        raise SystemExit(2) from None


def write_result(res, scene, output: str | None, header: str) -> None:
    """Write a solved result's plan, behind its start header, to ``output`` (None or ``-``: stdout).

    The header states the world the plan was made for (the scene file's start: the frames
    it touches, :mod:`tmkit_planner.scene.assumed`), so that an executor holds it to that.
    An unsolved one is printed as ``error: STATUS: MESSAGE`` and exits 1.
    """
    from tmkit_planner.planfile.start import with_start_header
    from tmkit_planner.scene.assumed import assumed_world, header_text

    if not res.ok:
        click.echo(f"error: {res.status}: {res.message}", err=True)
        raise SystemExit(1)
    headed = with_start_header(res.plan, scene.joint_names, res.start_q if res.start_q is not None else scene.start_q)
    header = header + "\n" + header_text(assumed_world(scene, res.plan, scene.initial_state, 0))
    if output and output != "-":
        planfile.write_file(headed, output, header=header)
    else:
        planfile.write(headed, sys.stdout, header=header)


def run_tamp_cli(
    *,
    scene: str,
    domain_path: str | None,
    problem_path: str | None,
    goal: str | None,
    goal_scene: str | None,
    semantics: str | None,
    start: str | None,
    timeout: float,
    seed: int,
    max_horizon: int,
    ompl_planner: str,
    output: str | None,
    optimal: bool | None = None,
    deterministic: bool = False,
    gripper_motions: bool = True,
    anytime: bool = True,
    timings: str | None = None,
) -> int:
    """``timings``: a file to write the wall-clock instants (``time.time()``) and durations of the
    phases to, as JSON (what ``tmkit bench e2e`` reads)."""
    from rich.console import Console
    from rich.table import Table

    from tmkit_planner import task
    from tmkit_planner.scene import SceneError, is_urdf, load_goal_scene, load_scene, load_scene_args, split_scene_arg
    from tmkit_planner.scene.robray import RobrayError
    from tmkit_planner.tamp import TampOptions

    stamps = {"imported": time.time()}
    con = Console(stderr=True)
    if sum(x is not None for x in (goal, problem_path, goal_scene)) != 1:
        raise click.UsageError("give exactly one of --goal, --problem or --goal-scene")
    start_values = start_or_exit(None, start, code=2)
    parts = split_scene_arg(scene)
    try:
        if any(is_urdf(p) for p in parts):
            # a bare URDF robot starts at --start, with TMKit's limits rule (see tmkit tmsmt)
            sc = load_scene_args(parts, start=start_values, warn=lambda m: click.echo(f"warning: {m}", err=True))
            start_values = None
        else:
            sc = load_scene(scene)
        # a goal scene may be partial (.robray naming only the frames that move)
        gs = load_goal_scene(parts, split_scene_arg(goal_scene)) if goal_scene else None
    except (SceneError, RobrayError) as e:
        click.echo(f"error: {e}", err=True)
        return 2
    stamps["scene"] = time.time()
    domain_text = None
    if domain_path:
        domain_path = task.resolve_domain(domain_path)
        domain_text = _read(domain_path, "PDDL domain")
    problem_text = _read(problem_path, "PDDL problem")
    opts = TampOptions(
        timeout=timeout,
        seed=seed,
        max_horizon=max_horizon,
        planner=ompl_planner,
        optimal=optimal,
        deterministic=deterministic,
        gripper_motions=gripper_motions,
        anytime=anytime,
    )
    with con.status("planning ...") as status:
        info = {"horizon": 0, "candidates": 0, "motions": 0, "learned": 0}

        def progress(kind: str, d: dict) -> None:
            if kind == "horizon":
                info["horizon"] = d["horizon"]
            elif kind == "candidate":
                info["candidates"] = d["n"]
            elif kind == "motion":
                info["motions"] += 1
            elif kind == "learned":
                info["learned"] += 1
                con.log(f"learned: {d['constraint']}")
            status.update(
                f"planning: horizon {info['horizon']}, task plans {info['candidates']}, "
                f"motion attempts {info['motions']}, constraints {info['learned']}"
            )

        stamps["plan_start"] = time.time()
        res = call_plan_tamp(
            sc,
            goal=goal,
            problem_text=problem_text,
            goal_scene=gs,
            domain_text=domain_text,
            semantics=semantics,
            start=start_values,
            options=opts,
            progress=progress,
            problem_filename=problem_path or "<problem>",
            domain_filename=domain_path or "<domain>",
        )
    stamps["planned"] = time.time()
    header = f"task-motion plan on scene {sc.name}: {res.message}; the first motion is the start configuration"
    write_result(res, sc, output, header)
    stamps["written"] = time.time()
    if timings:
        st = res.stats
        with open(timings, "w", encoding="utf-8") as f:
            json.dump({"stamps": stamps, "stats": st.to_dict()}, f)
    s, st = res.plan.summary(), res.stats
    t = Table(title="tmkit plan", show_header=False)
    t.add_column("what")
    t.add_column("value", justify="right")
    for k, v in [
        ("ops", s.ops),  # Plan.summary's counts: the start header written in front is not one
        ("actions", s.actions),
        ("motions", s.motion_plans),
        ("waypoints", s.waypoints),
        ("reparents", s.reparents),
        ("task plans tried", st.candidates),
        ("constraints learned", st.constraints),
        ("horizon", st.horizon),
        ("time: task layer", f"{st.task_time:.3f} s"),
        ("time: motion layer", f"{st.motion_time:.3f} s"),
        ("time: final check", f"{st.check_time:.3f} s"),
        ("time: total", f"{st.total_time:.3f} s"),
        ("trajectory duration", f"{sum(tr.duration for tr in res.trajectories.values()):.2f} s"),
    ] + ([("plan file", output)] if output and output != "-" else []):
        t.add_row(k, str(v))
    con.print(t)
    return 0
