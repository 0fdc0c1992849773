"""``tmkit bench``: benchmarks, printed as a table or as one JSON object."""

from __future__ import annotations

import importlib
import json
import platform
from typing import Callable

import click


def machine() -> dict:
    import os

    return {"machine": platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version()}


def emit(name: str, result: dict, as_json: bool) -> None:
    """Print a benchmark result: JSON on one line, or a two-column table."""
    if as_json:
        click.echo(json.dumps(result, sort_keys=False))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"tmkit bench {name}", show_header=True, header_style="bold")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for k, v in result.items():
        if isinstance(v, (list, dict)):
            v = json.dumps(v)
        table.add_row(k, str(v))
    Console().print(table)


def _runner(module: str) -> Callable[..., dict]:
    return getattr(importlib.import_module(module), "run")


@click.group()
def bench() -> None:
    """Benchmarks. Each prints a table, or one JSON object with --json."""


@bench.command("planfile")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--waypoints", default=100_000, show_default=True, help="Waypoints in the generated plan.")
@click.option("--repeat", default=3, show_default=True, help="Best of this many runs.")
def bench_planfile(as_json: bool, waypoints: int, repeat: int) -> None:
    """Parse and write a generated 7-variable plan file (about 14 MB)."""
    result = _runner("tmkit_planner.bench_planfile")(waypoints=waypoints, repeat=repeat)
    emit("planfile", result, as_json)


@bench.command("check")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--states", default=5000, show_default=True, help="Random configurations to check.")
@click.option("--seed", default=0, show_default=True)
def bench_check(as_json: bool, states: int, seed: int) -> None:
    """Collision/limit checks per second on panda_blocks with full meshes."""
    result = _runner("tmkit_planner.bench_check")(seed=seed, n_states=states)
    emit("check", result, as_json)


@bench.command("motion")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--queries", default=50, show_default=True, help="Seeded queries per planner.")
@click.option("--seed", default=0, show_default=True)
def bench_motion(as_json: bool, queries: int, seed: int) -> None:
    """OMPL planners on panda_blocks: success rate, median/p95 time, path length."""
    result = _runner("tmkit_planner.bench_motion")(seed=seed, n_queries=queries)
    emit("motion", result, as_json)


#: benchmarks run by ``tmkit bench all`` (``make bench``): name -> (module, kwargs)
ALL: dict[str, tuple[str, dict]] = {
    "planfile": ("tmkit_planner.bench_planfile", {}),
    "check": ("tmkit_planner.bench_check", {}),
    "motion": ("tmkit_planner.bench_motion", {}),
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
