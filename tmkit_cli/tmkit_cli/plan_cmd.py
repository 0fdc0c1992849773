"""``tmkit plan``: task planning (PDDL -> Z3) and, with a scene, task-motion planning.

A pure task plan (no ``--scene``) is :mod:`.taskplan`'s: it imports only what task planning
needs (``tmkit_cli/test/test_plan_imports.py`` checks the set of modules)."""

from __future__ import annotations

import click

from tmkit_cli.taskplan import plan_task_only, write_actions, write_actions_file

__all__ = ["plan", "plan_task_only", "write_actions", "write_actions_file"]


@click.command()
@click.option(
    "--scene",
    "-s",
    metavar="SCENE",
    help="Scene: bundled name (panda_blocks), YAML path, .robray/URDF, or several joined by commas "
    "(baxter.urdf,start.robray). Without it: pure task planning.",
)
@click.option(
    "--domain",
    "domain_path",
    help="PDDL domain file, or a bundled one by name (blocks, tm-blocks); default: the semantics' own.",
)
@click.option("--problem", "problem_path", type=click.Path(dir_okay=False), help="PDDL problem file.")
@click.option("--goal", help='PDDL goal formula, e.g. "(and (on block_a block_b) (on block_b block_c))".')
@click.option(
    "--goal-scene",
    help="A scene that places the objects as wanted: a complete YAML scene, or .robray files "
    "(comma-joined) naming only the frames that move.",
)
@click.option("--semantics", help="Domain semantics: 'blocks' (default) or a Python file defining them.")
@click.option("--start", type=click.Path(dir_okay=False), help="Start configuration as a one-waypoint plan file.")
@click.option("--timeout", default=60.0, show_default=True, help="Planning time limit in seconds.")
@click.option("--seed", default=0, show_default=True, help="Random seed of the motion layer.")
@click.option(
    "--deterministic",
    is_flag=True,
    help="Bound planning by work (OMPL iterations, IK attempts), not wall time: the same plan file on any "
    "machine load (the timeout still bounds the call).",
)
@click.option(
    "--gripper-motions/--kinematic-grasps",
    default=True,
    show_default=True,
    help="Where the robot has finger joints: the fingers close on an object before its grasp and open "
    "before its release, as motions of their own (--kinematic-grasps: TMKit's grasps, the fingers never move).",
)
@click.option(
    "--first-plan",
    is_flag=True,
    help="Keep the first task plan that refines: no search for a shorter one while it is timed "
    "(which runs by default when time is left, never with --deterministic).",
)
@click.option("--max-horizon", default=40, show_default=True, help="Longest task plan considered.")
@click.option("--planner", "ompl_planner", default="RRTConnect", show_default=True, help="OMPL planner.")
@click.option(
    "--optimal/--fast",
    default=None,
    help="Task planner: SMT, shortest plans (--optimal) or Fast Downward (--fast); default: Fast Downward.",
)
@click.option(
    "-o", "--output", type=click.Path(dir_okay=False, allow_dash=True), help="Plan file to write (default stdout)."
)
@click.option(
    "--timings",
    type=click.Path(dir_okay=False),
    help="With --scene: write when each phase ended and how long planning's layers took, as JSON "
    "(what `tmkit bench e2e` reads).",
)
def plan(
    scene,
    domain_path,
    problem_path,
    goal,
    goal_scene,
    semantics,
    start,
    timeout,
    seed,
    deterministic,
    gripper_motions,
    first_plan,
    max_horizon,
    ompl_planner,
    optimal,
    output,
    timings,
):
    """Plan a task over a scene and write a TMKit plan file.

    Without --scene, plans the PDDL --domain/--problem and writes an action-only plan.
    """
    if scene is None:
        if not (domain_path and problem_path):
            raise click.UsageError("without --scene, give both --domain and --problem (pure task planning)")
        from tmkit_cli import exit_now

        exit_now(plan_task_only(domain_path, problem_path, output, timeout, max_horizon, optimal))
    from tmkit_cli import exit_now
    from tmkit_cli.tamp_cli import run_tamp_cli

    exit_now(
        run_tamp_cli(
            scene=scene,
            domain_path=domain_path,
            problem_path=problem_path,
            goal=goal,
            goal_scene=goal_scene,
            semantics=semantics,
            start=start,
            timeout=timeout,
            seed=seed,
            max_horizon=max_horizon,
            ompl_planner=ompl_planner,
            optimal=optimal,
            output=output,
            deterministic=deterministic,
            gripper_motions=gripper_motions,
            anytime=not first_plan,
            timings=timings,
        )
    )
