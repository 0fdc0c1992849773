"""``tmkit plan``: task planning (PDDL -> Z3) and, with a scene, task-motion planning.

A pure task plan (no ``--scene``) imports only what task planning needs: the PDDL parser,
the grounding and the task planners, not NumPy (the plan file is written by
:func:`write_actions`), not the motion layer, and ``rich`` only when the terminal shows
its progress and table (``tests/test_layers.py`` checks the set of modules)."""

from __future__ import annotations

import contextlib
import os
import sys
import time

import click


def write_actions(texts: list[str], stream, header: str | None = None) -> None:
    """An action-only plan file: the text :func:`tmkit_planner.planfile.write` writes for
    ``Plan([Action(t) for t in texts])``, without importing NumPy (the plan file's module
    needs it for motions).  The same checks: ``ValueError`` for an action text or a header
    line a plan file cannot hold."""
    from tmkit_planner.planfile.syntax import BAD_CHAR, BLANKS

    out = []
    if header:
        for hl in header.split("\n"):
            hl = hl[:-1] if hl.endswith("\r") else hl
            if BAD_CHAR.search(hl):
                raise ValueError(f"header line {hl!r} holds a control character; a plan file cannot")
            out.append(f"# {hl}\n" if hl else "#\n")
    for t in texts:
        text = t.strip(BLANKS)
        if not text:
            raise ValueError("action text must not be empty (a plan file cannot hold an empty action)")
        if "#" in text or BAD_CHAR.search(text) is not None:
            raise ValueError(f"action text {text!r} must not contain '#', line breaks or control characters")
        out.append(f"a {text}\n")
    stream.write("".join(out))


def write_actions_file(texts: list[str], path: str, header: str | None = None) -> None:
    """:func:`write_actions` to ``path``, atomically (a temporary file renamed into place; on
    any failure ``path`` is left as it was), as :func:`tmkit_planner.planfile.write_file`."""
    tmp = f"{path}.tmp-{os.getpid()}-actions"
    try:
        with open(tmp, "x", encoding="utf-8", newline="\n") as f:
            write_actions(texts, f, header)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class _Progress:
    """The terminal's progress line and summary table (``rich``, imported only for a terminal);
    elsewhere no progress and the summary as plain ``what: value`` lines on stderr."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self.con = None
        if self.tty:
            from rich.console import Console

            self.con = Console(stderr=True)

    def status(self, text: str):
        if self.con is not None:
            return self.con.status(text)
        return _NoStatus()

    def table(self, title: str, rows: list[tuple[str, str]]) -> None:
        if self.con is None:
            width = max(len(k) for k, _ in rows)
            click.echo("\n".join([title] + [f"  {k:<{width}}  {v}" for k, v in rows]), err=True)
            return
        from rich.table import Table

        t = Table(title=title, show_header=False)
        t.add_column("what")
        t.add_column("value", justify="right")
        for k, v in rows:
            t.add_row(k, v)
        self.con.print(t)


class _NoStatus:
    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def update(self, text: str) -> None:
        return None


def plan_task_only(
    domain_path: str,
    problem_path: str,
    output: str | None,
    timeout: float,
    max_horizon: int,
    optimal: bool | None = None,
) -> int:
    """TMKit without a scene: an action-only plan file."""
    from tmkit_planner import task
    from tmkit_planner.task.fd import make_task_planner

    t0 = time.perf_counter()
    try:
        dom = task.load_task_domain(domain_path)
        prob = task.load_problem_file(dom, problem_path)
    except task.TaskError as e:
        click.echo(f"error: {e}", err=True)
        return 2
    t_ground = time.perf_counter() - t0

    planner = make_task_planner(prob, optimal=optimal, max_horizon=max_horizon)
    deadline = time.monotonic() + timeout if timeout > 0 else None
    ui = _Progress()
    with ui.status("task planning ...") as status:
        try:
            result = planner.next_plan(
                deadline=deadline, on_horizon=lambda h: status.update(f"task planning: horizon {h}")
            )
        except TimeoutError as e:
            click.echo(f"error: timeout: {e}", err=True)
            return 1
    if result is None:
        bound = f" of length {max_horizon} or less" if isinstance(planner, task.SmtPlanner) else ""
        click.echo(f"error: infeasible: no plan{bound} (proven by the solver)", err=True)
        return 1
    texts = [a.text for a in result.actions]
    header = f"task plan for {problem_path} (domain {domain_path})"
    if output and output != "-":
        write_actions_file(texts, output, header=header)
    else:
        write_actions(texts, sys.stdout, header=header)
        sys.stdout.flush()
    rows = [
        ("actions", str(len(result.actions))),
        ("grounded actions", str(len(prob.actions))),
        ("fluents", str(len(prob.fluents))),
        ("horizon", str(result.horizon)),
        ("solver calls", str(planner.stats.solver_calls)),
        ("parse + ground", f"{t_ground:.3f} s"),
        ("encode", f"{planner.stats.encode_time:.3f} s"),
        ("solve", f"{planner.stats.solve_time:.3f} s"),
    ]
    if output and output != "-":
        rows.append(("plan file", output))
    ui.table("tmkit plan", rows)
    return 0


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
