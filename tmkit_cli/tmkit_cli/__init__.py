"""The ``tmkit`` command: one entry point with subcommands.

Subcommands are imported lazily so that ``tmkit validate`` does not pay for
Pinocchio, OMPL or rclpy.
"""

from __future__ import annotations

import atexit
import contextlib
import importlib
import importlib.util
import os
import sys


def _node_command() -> str | None:
    """The node ``tmkit [--namespace NS] node NAME`` starts, read from the command line; else None."""
    args = sys.argv[1:]
    while args and args[0] in ("-n", "--namespace"):
        args = args[2:]
    if args and args[0].startswith("--namespace="):
        args = args[1:]
    return args[1] if len(args) > 1 and args[0] == "node" else None


def _spawned_child() -> bool:
    """Whether this is a process that multiprocessing spawned (it imports the parent's main
    module with the parent's command line: a planner's worker is not the node)."""
    mp = sys.modules.get("multiprocessing")
    return mp is not None and mp.parent_process() is not None


if (_node := _node_command()) is not None and os.path.basename(sys.argv[0]) == "tmkit" and not _spawned_child():
    # a node's process: a stop signal from its first line on stops it with status 0 (no traceback)
    from tmkit_ros.nodeutil import guard_startup

    guard_startup(f"tmkit_{_node}")

__version__ = "0.1.0"

#: Set to 1 to see the traceback of an unexpected error (otherwise one line is printed).
DEBUG_ENV = "TMKIT_DEBUG"


def _in_tmkit_process() -> bool:
    """Whether this process is the ``tmkit`` command (its script, or ``python -m tmkit_cli``),
    not a program that calls a command's function (a test's ``CliRunner``)."""
    argv0 = os.path.basename(sys.argv[0]) if sys.argv else ""
    return argv0 == "tmkit" or (argv0 == "__main__.py" and "tmkit_cli" in sys.argv[0])


def exit_now(code: int) -> None:
    """End a finished command with ``code``.

    In the tmkit process: flush the output, run the exit handlers, and end without the
    interpreter's teardown of every loaded module (with Pinocchio, coal, OMPL, numba, SciPy
    and toppra loaded it takes 0.4-0.6 s and does nothing a finished command needs).
    Elsewhere: ``SystemExit(code)``.
    """
    if not _in_tmkit_process():
        raise SystemExit(code)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed pipe: nothing more can reach it
            stream.flush()
    atexit._run_exitfuncs()
    os._exit(code)


if sys.argv[1:2] == ["plan"] and _in_tmkit_process() and not _spawned_child():
    # `tmkit plan --domain D --problem P` spelled plainly: the task plan runs from here, before
    # click is imported (its import is a fifth of such a process); any other command line
    # (help, errors, a scene, other options) is click's below
    from tmkit_cli.taskplan import plain_plan_args

    if (_plain := plain_plan_args(sys.argv[1:])) is not None:
        from tmkit_cli.taskplan import run_plain

        run_plain(_plain)  # ends the process

import click  # noqa: E402

# name -> (module, attribute, one-line help)
_COMMANDS: dict[str, tuple[str, str, str]] = {
    "validate": (
        "tmkit_cli.planfile_cmds",
        "validate",
        "Check that plan files parse; print a summary of each.",
    ),
    "cat": ("tmkit_cli.planfile_cmds", "cat", "Print a plan file in canonical form (or as JSON)."),
    "check": ("tmkit_cli.check_cmd", "check", "Check a plan against a scene: limits, collisions, jumps."),
    "bench": ("tmkit_cli.bench_cmd", "bench", "Run benchmarks and print results as JSON or tables."),
    "demo": (
        "tmkit_cli.demo_cmd",
        "demo",
        "The main job: plan, execute, check and record, every node in its own process.",
    ),
    "bag": ("tmkit_cli.bag_cmd", "bag", "Inspect and recover recorded bags (tmkit bag info|recover DIR)."),
    "node": ("tmkit_cli.node_cmd", "node", "Run a tmkit node (planner, dispatcher, executor, monitor, recorder, sim)."),
    "replay": ("tmkit_cli.replay_cmd", "replay", "Stream a plan file onto the ROS topics, checked."),
    "record": ("tmkit_cli.record_cmd", "record", "Record topics to a rosbag2 bag (MCAP or sqlite3)."),
    "bag2plan": ("tmkit_cli.bag_cmd", "bag2plan", "Rebuild a TMKit plan file from a recorded execution."),
    "plan": ("tmkit_cli.plan_cmd", "plan", "Plan a task (PDDL) over a scene; write a TMKit plan file."),
    "request": (
        "tmkit_cli.request_cmd",
        "request",
        "Ask a running planner for a plan from the current world; --execute runs it.",
    ),
    "world": (
        "tmkit_cli.world_cmd",
        "world",
        "Print the current world (tmkit/world): robot, frames, held objects.",
    ),
    "render": ("tmkit_cli.render_cmd", "render", "Draw a plan: storyboard PNG or animated GIF."),
    "kernels": (
        "tmkit_cli.kernels_cmd",
        "kernels",
        "The checker's compiled kernels: build them ahead of time (setup does), or say which load.",
    ),
    "scene": (
        "tmkit_cli.scene_cmd",
        "scene",
        "Scene files: tmkit scene init URDF -o SCENE.yaml writes one to start from.",
    ),
    "plot": ("tmkit_cli.render_cmd", "plot", "Plot joint positions and velocities over time."),
    "tmsmt": (
        "tmkit_cli.tmsmt_cmd",
        "tmsmt",
        "TMKit's tmsmt command line: URDF, robray, PDDL and script files in.",
    ),
    "view": ("tmkit_cli.view_cmd", "view", "3D view in the browser: live system, plan file or bag (viser)."),
}


class _LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(super().list_commands(ctx)) | set(_COMMANDS))

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        cmd = super().get_command(ctx, name)
        if cmd is not None or name not in _COMMANDS:
            return cmd
        module, attr, _ = _COMMANDS[name]
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name == module:  # that subcommand is not part of this build
                return None
            raise
        return getattr(mod, attr, None)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:  # click would say "Aborted!" and exit 1; Ctrl-C is 130 everywhere
            click.echo("tmkit: interrupted", err=True)
            ctx.exit(130)
        except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise
        except Exception as e:  # no traceback reaches a user: one line, and how to see more
            if os.environ.get(DEBUG_ENV, "") not in ("", "0"):
                raise
            text = " ".join(str(e).split()) or "(no message)"
            click.echo(f"tmkit: error: {type(e).__name__}: {text[:2000]}", err=True)
            click.echo(f"tmkit: this is unexpected; rerun with {DEBUG_ENV}=1 for the traceback", err=True)
            ctx.exit(1)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [
            (name, _COMMANDS[name][2]) for name in sorted(_COMMANDS) if importlib.util.find_spec(_COMMANDS[name][0])
        ]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=_LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="tmkit")
@click.option(
    "--namespace",
    "-n",
    default=None,
    envvar="TMKIT_NAMESPACE",
    metavar="NS",
    help="ROS namespace of the stack to talk to (e.g. /r1); nodes started with 'tmkit node' run in it.",
)
def main(namespace: str | None) -> None:
    """tmkit: task-motion planning for ROS 2, after TMKit.

    Plan files use TMKit's format: 'a' action, 'r' reparent, 'm' motion start,
    'p' waypoint, '#' comment.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if namespace:
        os.environ["TMKIT_NAMESPACE"] = namespace
