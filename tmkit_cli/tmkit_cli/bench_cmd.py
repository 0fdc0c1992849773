"""``tmkit bench``: benchmarks, printed as a table or as one JSON object."""

from __future__ import annotations

import importlib
import json
import platform
import sys
from collections.abc import Callable

import click


def machine() -> dict:
    import os

    return {"machine": platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version()}


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def emit(name: str, result: dict, as_json: bool) -> None:
    """Print a benchmark result: JSON on one line, or tables.

    Scalars go into a metric/value table; a list of row dicts (``rows``) or a dict
    of dicts (``planners``) becomes a table of its own, one line per row.
    """
    if as_json:
        click.echo(json.dumps(result, sort_keys=False, default=str))
        return
    from rich.console import Console
    from rich.table import Table

    con = Console(width=200) if not sys.stdout.isatty() else Console()
    scalars = Table(title=f"tmkit bench {name}", show_header=True, header_style="bold")
    scalars.add_column("metric")
    scalars.add_column("value", justify="right")
    subtables = []
    for k, v in result.items():
        rows = None
        if isinstance(v, list) and v and all(isinstance(r, dict) for r in v):
            rows = v
        elif isinstance(v, dict) and v and all(isinstance(r, dict) for r in v.values()):
            rows = [
                {"name": n, **{kk: vv for kk, vv in r.items() if not isinstance(vv, (list, dict))}}
                for n, r in v.items()
            ]
        elif isinstance(v, dict) and v and all(isinstance(r, list) for r in v.values()):
            scalars.add_row(k, "(per-item details: see --json)")
            continue
        if rows is None:
            scalars.add_row(k, _fmt(v))
            continue
        cols = list(dict.fromkeys(c for r in rows for c in r))
        t = Table(title=f"{name}: {k}", show_header=True, header_style="bold")
        for c in cols:
            t.add_column(c, justify="right")
        for r in rows:
            t.add_row(*(_fmt(r.get(c, "")) for c in cols))
        subtables.append(t)
    for t in subtables:
        con.print(t)
    if scalars.row_count:
        con.print(scalars)


def _runner(module: str) -> Callable[..., dict]:
    return importlib.import_module(module).run


@click.group()
def bench() -> None:
    """Benchmarks. Each prints a table, or one JSON object with --json."""


@bench.command("planfile")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--waypoints", default=100_000, show_default=True, help="Waypoints in the generated plan.")
@click.option("--repeat", default=3, show_default=True, help="Best of this many runs.")
def bench_planfile(as_json: bool, waypoints: int, repeat: int) -> None:
    """Parse and write a generated 7-variable plan file (about 14 MB)."""
    result = _runner("tmkit_planner.bench.planfile")(waypoints=waypoints, repeat=repeat)
    emit("planfile", result, as_json)


@bench.command("check")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--states", default=5000, show_default=True, help="Random configurations to check.")
@click.option("--seed", default=0, show_default=True)
def bench_check(as_json: bool, states: int, seed: int) -> None:
    """Collision/limit checks per second on panda_blocks with full meshes."""
    result = _runner("tmkit_planner.bench.check")(seed=seed, n_states=states)
    emit("check", result, as_json)


@bench.command("motion")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--queries", default=50, show_default=True, help="Seeded queries per planner.")
@click.option("--seed", default=0, show_default=True)
def bench_motion(as_json: bool, queries: int, seed: int) -> None:
    """OMPL planners on panda_blocks: success rate, median/p95 time, path length."""
    result = _runner("tmkit_planner.bench.motion")(
        seed=seed, n_queries=queries, planners=MOTION_PLANNERS, verbose=False
    )
    emit("motion", result, as_json)


#: OMPL planners compared by ``tmkit bench motion`` (BiTRRT is not in the PyPI bindings)
MOTION_PLANNERS = ("RRTConnect", "LBKPIECE1")


@bench.command("certify")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--random", "n_random", default=200, show_default=True, help="Random straight motions on panda_blocks.")
@click.option("--queries", default=30, show_default=True, help="Motion-planning queries for planning_ratio.")
@click.option("--seed", default=0, show_default=True)
def bench_certify(as_json: bool, n_random: int, queries: int, seed: int) -> None:
    """Certified motion checks against 0.01/0.002/0.0002 rad sampling: seconds and misses
    (collisions that 1e-5 rad sampling finds and a method passes), the Sussman plan's
    certification time, and planning time with each validator."""
    result = _runner("tmkit_planner.bench.certify")(n_random=n_random, seed=seed, queries=queries)
    emit("certify", result, as_json)


@bench.command("task")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option(
    "--sizes",
    default=None,
    help="Numbers of blocks: ranges and lists, e.g. 4-20,30 (default 4-30; with --process 8,12,16,20,25,30).",
)
@click.option("--problems", default=2, show_default=True, help="Random problems per family and size.")
@click.option("--timeout", default=60.0, show_default=True, help="Time limit per problem and planner (s).")
@click.option("--seed", default=0, show_default=True, help="First seed of the random problems.")
@click.option(
    "--optimal", is_flag=True, help="Time the SMT planner (shortest plans) instead of the default task planner."
)
@click.option(
    "--process",
    is_flag=True,
    help="Time `tmkit plan --domain D --problem P` and Fast Downward's driver, each as a process "
    "(start-up and imports included), instead of the task layer in this process.",
)
@click.option(
    "--families",
    default="all",
    show_default=True,
    help="Problem families, comma-separated: full, on, partial, tower (blocks), tm-blocks, centers; or all.",
)
@click.option(
    "--goal",
    type=click.Choice(["full", "on", "partial", "tower"]),
    default=None,
    help="One blocks-world family only (the same as --families GOAL).",
)
@click.option(
    "--repeat",
    default=1,
    show_default=True,
    type=click.IntRange(1, 99),
    help="With --process: run each problem's pair this many times (the order alternating); its ratio is "
    "the median of the pairs' (one pair's swings with the machine's load).",
)
def bench_task(
    as_json: bool,
    sizes: str | None,
    problems: int,
    timeout: float,
    seed: int,
    optimal: bool,
    process: bool,
    families: str,
    goal: str | None,
    repeat: int,
) -> None:
    """Random problems of several families: our task layer vs Fast Downward (lama-first), same run, worst cases."""
    mod = importlib.import_module("tmkit_planner.bench.task")
    if sizes is None:
        sizes = "8,12,16,20,25,30" if process else "4-30"
    if process and optimal:
        raise click.UsageError("--process times the default task planner (tmkit plan); leave out --optimal")
    try:
        size_list = mod.parse_sizes(sizes)
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="--sizes") from None
    try:
        family_list = (goal,) if goal else mod.parse_families(families)
        for f in family_list:
            mod.family_domain(f)
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="--families") from None
    if process:
        result = mod.run_process(
            sizes=size_list,
            problems_per_size=problems,
            timeout=timeout,
            seed=seed,
            families=family_list,
            repeat=repeat,
            progress=lambda line: click.echo(f"# {line}", err=True),
        )
        emit("task", result, as_json)
        return
    if repeat != 1:
        raise click.UsageError("--repeat is for --process")
    result = mod.run(
        sizes=size_list,
        problems_per_size=problems,
        timeout=timeout,
        seed=seed,
        planner="optimal" if optimal else "default",
        families=family_list,
        progress=lambda line: click.echo(f"# {line}", err=True),
    )
    emit("task", result, as_json)


@bench.command("tamp")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--seeds", default=5, show_default=True, help="Seeds per problem.")
@click.option("--timeout", default=120.0, show_default=True, help="Time limit per planning call (s).")
@click.option(
    "--optimal/--fast",
    default=None,
    help="Task planner: SMT (shortest plans) or Fast Downward; default: Fast Downward.",
)
def bench_tamp(as_json: bool, seeds: int, timeout: float, optimal: bool | None) -> None:
    """Sussman, towers of 4-6 blocks, and towers of 8 and 10 on panda_tower_room."""
    emit("tamp", _runner("tmkit_planner.bench.tamp")(seeds=seeds, timeout=timeout, optimal=optimal), as_json)


@bench.command("serve")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--clients", default=10, show_default=True, help="Concurrent clients.")
@click.option("--requests", default=5, show_default=True, help="Sussman requests per client.")
@click.option(
    "--workers", default=0, show_default=True, help="Worker processes (per planner with --planners); 0 = one per core."
)
@click.option(
    "--planners",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="N > 0: one planner node vs a dispatcher over N planner nodes (workers default 1 each), over DDS.",
)
def bench_serve(as_json: bool, clients: int, requests: int, workers: int, planners: int) -> None:
    """Concurrent planning requests: worker processes vs one at a time, or with --planners N
    a dispatcher over N planner processes vs one planner (same run)."""
    try:
        result = _runner("tmkit_planner.bench.serve")(
            clients=clients, requests=requests, workers=workers or None, planners=planners
        )
    except (RuntimeError, ValueError) as e:
        raise click.ClickException(str(e)) from None
    emit("serve", result, as_json)


@bench.command("hammer")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--clients", type=click.IntRange(min=1), default=20, show_default=True, help="Concurrent clients.")
@click.option("--seconds", type=click.FloatRange(min=1), default=120.0, show_default=True, help="Duration.")
@click.option(
    "--timeout", type=click.FloatRange(min=1), default=60.0, show_default=True, help="Timeout of a request (s)."
)
@click.option("--workers", default=0, show_default=True, help="Planner worker processes; 0 = one per core.")
@click.option("--seed", default=1, show_default=True, help="Seed of the clients' request mix.")
def bench_hammer(as_json: bool, clients: int, seconds: float, timeout: float, workers: int, seed: int) -> None:
    """Many clients against one planner node (loopback), valid and bad goals mixed: lost requests, latency, RSS."""
    result = _runner("tmkit_planner.bench.hammer")(
        clients=clients, seconds=seconds, timeout=timeout, workers=workers, seed=seed
    )
    emit("hammer", result, as_json)


@bench.command("record")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("-d", "--duration", default=20.0, show_default=True, help="Seconds of recording.")
@click.option("-r", "--rate", default=1000.0, show_default=True, help="JointState rate (Hz).")
@click.option("--storage", type=click.Choice(["mcap", "sqlite3"]), default="mcap", show_default=True)
def bench_record(as_json: bool, duration: float, rate: float, storage: str) -> None:
    """Record 1 kHz JointState plus events in another process: losses, CPU, bytes/s."""
    emit("record", _runner("tmkit_executor.bench.record")(duration=duration, rate=rate, storage=storage), as_json)


@bench.command("sim")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--speed-scales", default="1.0,0.5", show_default=True, help="Comma-separated speed scales.")
@click.option("--out-dir", default="out/bench_sim", show_default=True, type=click.Path(file_okay=False))
@click.option(
    "--controller-interfaces",
    default="topic,action",
    show_default=True,
    help="Comma-separated: the controller's joint_trajectory topic, its FollowJointTrajectory action.",
)
def bench_sim(as_json: bool, speed_scales: str, out_dir: str, controller_interfaces: str) -> None:
    """The Sussman plan on the MuJoCo robot: tracking errors, object pose errors, real-time factor, CPU."""
    try:
        scales = tuple(float(x) for x in speed_scales.split(",") if x.strip())
    except ValueError:
        raise click.BadParameter(f"{speed_scales!r} is not a list of numbers", param_hint="--speed-scales") from None
    interfaces = tuple(x.strip() for x in controller_interfaces.split(",") if x.strip())
    bad = [x for x in interfaces if x not in ("topic", "action")]
    if bad or not interfaces:
        raise click.BadParameter(
            f"{controller_interfaces!r}: each must be topic or action", param_hint="--controller-interfaces"
        )
    emit(
        "sim",
        _runner("tmkit_executor.bench.sim")(speed_scales=scales, out_dir=out_dir, interfaces=interfaces),
        as_json,
    )


@bench.command("stream")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("-d", "--duration", default=20.0, show_default=True, help="Seconds of streaming (at least).")
@click.option("-r", "--rate", default=1000.0, show_default=True, help="Stream rate (Hz).")
@click.option(
    "--priority", default=50, show_default=True, help="SCHED_FIFO priority of the stream thread; 0 = normal scheduling."
)
def bench_stream(as_json: bool, duration: float, rate: float, priority: int) -> None:
    """Stream a long plan at 1 kHz with every state checked; a subscriber in another process counts."""
    emit("stream", _runner("tmkit_executor.bench.stream")(duration=duration, rate=rate, priority=priority), as_json)


@bench.command("monitor")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("-d", "--duration", default=10.0, show_default=True, help="Seconds of streaming per run.")
@click.option("-r", "--rate", default=1000.0, show_default=True, help="Stream rate (Hz).")
def bench_monitor(as_json: bool, duration: float, rate: float) -> None:
    """The monitor node on a 1 kHz stream, alone and beside a CPU-bound process: states
    received, checked, skipped, left and lost, and the largest lag (target: checked = received)."""
    emit("monitor", _runner("tmkit_executor.bench.monitor")(duration=duration, rate=rate), as_json)


@bench.command("view")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--clients", default=250, show_default=True, help="Viewer connect/disconnect cycles.")
def bench_view(as_json: bool, clients: int) -> None:
    """The browser view's memory over viewers connecting and leaving (RSS before, after and settled)."""
    from tmkit_executor.bench.view import run_clients

    result = run_clients(cycles=clients)
    emit("view", result, as_json)


@bench.command("timing")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--seed", default=1, show_default=True, help="Seed of the Sussman plan.")
@click.option("--no-sussman", is_flag=True, help="Skip the planned Sussman plan (no planning).")
def bench_timing(as_json: bool, seed: int, no_sussman: bool) -> None:
    """Timing through waypoints: dense, corner and curved paths and the Sussman plan vs TOPP-RA."""
    emit("timing", _runner("tmkit_planner.bench.timing")(seed=seed, sussman=not no_sussman), as_json)


@bench.command("cli")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--runs", type=click.IntRange(min=1), default=11, show_default=True, help="Runs per command (median).")
def bench_cli(as_json: bool, runs: int) -> None:
    """Start-up of the tmkit command: `tmkit --help` and `tmkit validate FILE` (target: help under 0.3 s)."""
    emit("cli", _runner("tmkit_cli.bench_startup")(runs=runs), as_json)


@bench.command("e2e")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--runs", type=click.IntRange(min=1), default=5, show_default=True, help="Fresh processes (median).")
@click.option("--deterministic", is_flag=True, help="Plan with --deterministic.")
def bench_e2e(as_json: bool, runs: int, deterministic: bool) -> None:
    """`tmkit plan` of the Sussman anomaly as a fresh process, split into phases: start + imports,
    scene build, set-up, task, motion, check, write, exit (target: 1.5 s wall on an idle machine)."""
    try:
        result = _runner("tmkit_cli.bench_e2e")(runs=runs, deterministic=deterministic)
    except RuntimeError as e:
        raise click.ClickException(str(e)) from None
    emit("e2e", result, as_json)


#: benchmarks run by ``tmkit bench all`` (``make bench``): name -> (module, kwargs)
ALL: dict[str, tuple[str, dict]] = {
    "planfile": ("tmkit_planner.bench.planfile", {}),
    "check": ("tmkit_planner.bench.check", {}),
    "certify": ("tmkit_planner.bench.certify", {}),
    "motion": ("tmkit_planner.bench.motion", {"planners": ("RRTConnect", "LBKPIECE1"), "verbose": False}),
    "task": ("tmkit_planner.bench.task", {"sizes": tuple(range(4, 31)), "timeout": 60.0}),
    "tamp": ("tmkit_planner.bench.tamp", {}),
    "serve": ("tmkit_planner.bench.serve", {}),
    "record": ("tmkit_executor.bench.record", {}),
    "stream": ("tmkit_executor.bench.stream", {"priority": 50}),
    "monitor": ("tmkit_executor.bench.monitor", {}),
    "timing": ("tmkit_planner.bench.timing", {}),
    "cli": ("tmkit_cli.bench_startup", {}),
    "e2e": ("tmkit_cli.bench_e2e", {}),
}


@bench.command("all")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object per benchmark.")
def bench_all(as_json: bool) -> None:
    """Run every benchmark in turn (what `make bench` runs)."""
    info = machine()
    click.echo(f"# machine: {info['machine']}, {info['cpus']} cpus, Python {info['python']}", err=True)
    failed = []
    for name, (module, kwargs) in ALL.items():
        try:
            result = _runner(module)(**kwargs)
        except ModuleNotFoundError as e:
            click.echo(f"# {name}: not available ({e})", err=True)
            failed.append(name)
            continue
        emit(name, {"benchmark": name, **result}, as_json)
    if failed:
        raise SystemExit(1)
