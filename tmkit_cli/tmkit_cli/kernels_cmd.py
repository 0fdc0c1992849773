"""``tmkit kernels build|status``: the checker's and the plan-file parser's kernels compiled ahead of time.

``build`` compiles them into tmkit's cache directory (``make setup`` runs it; it does
nothing when the module of the current sources is there); ``status`` says which kernels
a process loads and why (the ahead-of-time module, or numba's just-in-time compilation
and the reason).  See :mod:`tmkit_planner.checker.kernels` and :mod:`tmkit_planner.planfile.kernels`.

Exit status: 0 done; 2 the kernels cannot be built (no cache directory, no C compiler).
"""

from __future__ import annotations

import time

import click


@click.group("kernels")
def kernels() -> None:
    """The checker's compiled kernels: build them ahead of time, or say which load."""


@kernels.command("build")
def build() -> None:
    """Compile the kernels ahead of time into the cache (nothing to do when they are there)."""
    from tmkit_planner.checker import kernels as k

    t0 = time.monotonic()
    try:
        path = k.build()
    except Exception as e:  # a missing compiler, an unwritable cache: say it, setup goes on without
        why = f"{type(e).__name__}: {e}"
        click.echo(f"tmkit kernels build: error: cannot compile the checker's kernels: {why}", err=True)
        raise SystemExit(2) from None
    took = time.monotonic() - t0
    click.echo(f"checker kernels compiled ahead of time: {path}" + (f" ({took:.1f} s)" if took > 0.5 else ""))
    from tmkit_planner.planfile import kernels as pk

    t0 = time.monotonic()
    try:
        path = k.build(kset=pk.PLANFILE)
    except Exception as e:
        why = f"{type(e).__name__}: {e}"
        click.echo(f"tmkit kernels build: error: cannot compile the plan-file kernel: {why}", err=True)
        raise SystemExit(2) from None
    took = time.monotonic() - t0
    click.echo(f"plan-file kernel compiled ahead of time: {path}" + (f" ({took:.1f} s)" if took > 0.5 else ""))


@kernels.command("status")
def status() -> None:
    """Which kernels a process loads (ahead of time or just in time), and why."""
    from tmkit_planner.checker import kernels as k
    from tmkit_planner.planfile import kernels as pk

    click.echo(k.load().origin)
    click.echo(f"plan file: {pk.origin()}")
