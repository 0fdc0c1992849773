"""The start configuration of a command: ``--start START.tmp``, else the plan's start header.

One reading for every command (``check``, ``render``, ``plot``, ``plan``, ``tmsmt``, ``view``),
over :mod:`tmkit_planner.planfile.start`: an explicit one-waypoint plan file wins, then the plan's
own start header (a leading one-waypoint motion), then None (the scene's start).
"""

from __future__ import annotations

from collections.abc import Mapping

import click

from tmkit_cli.planfile_cmds import report_parse_error
from tmkit_planner import planfile
from tmkit_planner.planfile import Plan
from tmkit_planner.planfile.start import plan_start

__all__ = ["StartError", "read_start_file", "start_or_exit", "start_q_or_exit"]


class StartError(ValueError):
    """A start file that cannot be read, parsed or is not one waypoint; ``lines`` are the messages."""

    def __init__(self, lines: list[str], parse_error: planfile.PlanFileError | None = None):
        super().__init__("\n".join(lines))
        self.lines = lines
        self.parse_error = parse_error


def read_start_file(path: str) -> dict[str, float]:
    """``{variable: value}`` of the one-waypoint plan file ``path`` (TMKit's ``q0.tmp``).

    Raises :class:`StartError` with ``FILE:LINE:COL: error: MESSAGE`` lines on a parse error,
    ``FILE: error: ...`` when the file cannot be read or holds more than one waypoint.
    """
    try:
        plan = planfile.parse_file(path)
    except planfile.PlanFileError as e:
        raise StartError([f"{x.filename}:{x.line}:{x.column}: error: {x.message}" for x in e.errors], e) from None
    except OSError as e:
        raise StartError([f"{path}: error: {e.strerror or e}"]) from None
    try:
        return dict(plan.configuration())
    except ValueError as e:
        raise StartError([f"{path}: error: {e}"]) from None


def start_or_exit(plan: Plan | None, start_path: str | None, *, code: int) -> dict[str, float] | None:
    """The start of ``plan``: ``start_path`` when given, else the plan's start header, else None.

    On a bad start file, prints its errors and exits with ``code``.
    """
    explicit: Mapping[str, float] | None = None
    if start_path is not None:
        try:
            explicit = read_start_file(start_path)
        except StartError as e:
            if e.parse_error is not None:  # reported like any plan file's
                report_parse_error(e.parse_error)
            else:
                click.echo(str(e), err=True)
            raise SystemExit(code) from None
    if plan is None:
        return None if explicit is None else dict(explicit)
    return plan_start(plan, explicit)


def start_q_or_exit(scene, values: Mapping[str, float] | None, where: str, *, code: int = 1, what: str = ""):
    """``values`` as the scene's configuration vector (None stays None); on a configuration the
    scene does not accept, prints ``WHERE: error: WHAT...`` and exits with ``code``."""
    from tmkit_planner.scene import ConfigurationError

    if values is None:
        return None
    try:
        return scene.q_from_dict(values)
    except (ValueError, ConfigurationError) as e:
        click.echo(f"{where}: error: {what}{e}", err=True)
        raise SystemExit(code) from None
