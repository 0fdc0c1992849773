"""``tmkit plan --scene ...``: task-motion planning with progress and a summary."""

from __future__ import annotations

import sys

import click

from tmkit_planner import planfile


def _read(path: str | None, what: str) -> str | None:
    if path is None:
        return None
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError as e:
        raise click.ClickException(f"{path}: cannot read the {what}: {e.strerror or e}") from None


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
) -> int:
    from rich.console import Console
    from rich.table import Table

    from tmkit_planner import task
    from tmkit_planner.robray import RobrayError
    from tmkit_planner.scene import SceneError, is_urdf, load_goal_scene, load_scene, load_scene_args, split_scene_arg
    from tmkit_planner.tamp import TampOptions, plan_tamp

    con = Console(stderr=True)
    if sum(x is not None for x in (goal, problem_path, goal_scene)) != 1:
        raise click.UsageError("give exactly one of --goal, --problem or --goal-scene")
    start_plan = None
    if start:
        try:
            start_plan = planfile.parse_file(start)
        except planfile.PlanFileError as e:
            click.echo(f"{e.filename}:{e.line}:{e.column}: error: {e.message}", err=True)
            return 2
    parts = split_scene_arg(scene)
    try:
        if any(is_urdf(p) for p in parts):
            # a bare URDF robot starts at --start, with TMKit's limits rule (see tmkit tmsmt)
            values = start_plan.configuration() if start_plan is not None else None
            sc = load_scene_args(parts, start=values, warn=lambda m: click.echo(f"warning: {m}", err=True))
            start_plan = None
        else:
            sc = load_scene(scene)
        # a goal scene may be partial (.robray naming only the frames that move)
        gs = load_goal_scene(parts, split_scene_arg(goal_scene)) if goal_scene else None
    except (SceneError, RobrayError) as e:
        click.echo(f"error: {e}", err=True)
        return 2
    except ValueError as e:  # a --start file that is not one waypoint
        click.echo(f"{start}: error: {e}", err=True)
        return 2
    domain_text = None
    if domain_path:
        domain_path = task.resolve_domain(domain_path)
        domain_text = _read(domain_path, "PDDL domain")
    problem_text = _read(problem_path, "PDDL problem")
    opts = TampOptions(timeout=timeout, seed=seed, max_horizon=max_horizon, planner=ompl_planner, optimal=optimal)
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

        try:
            res = plan_tamp(
                sc,
                goal=goal,
                problem_text=problem_text,
                goal_scene=gs,
                domain_text=domain_text,
                semantics=semantics,
                start=start_plan,
                options=opts,
                progress=progress,
                problem_filename=problem_path or "<problem>",
                domain_filename=domain_path or "<domain>",
            )
        except (task.TaskError, ValueError) as e:
            click.echo(f"error: {e}", err=True)
            return 2
    if not res.ok:
        click.echo(f"error: {res.status}: {res.message}", err=True)
        return 1
    from tmkit_planner.planstart import with_start_header

    header = f"task-motion plan on scene {sc.name}: {res.message}; the first motion is the start configuration"
    headed = with_start_header(res.plan, sc.joint_names, res.start_q if res.start_q is not None else sc.start_q)
    if output and output != "-":
        planfile.write_file(headed, output, header=header)
    else:
        planfile.write(headed, sys.stdout, header=header)
    s, st = res.plan.summary(), res.stats
    t = Table(title="tmkit plan", show_header=False)
    t.add_column("what")
    t.add_column("value", justify="right")
    for k, v in [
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
