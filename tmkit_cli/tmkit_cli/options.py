"""The CLI's one vocabulary: options shared by several ``tmkit`` subcommands.

The rules every subcommand follows (``tmkit_cli/test/test_cli_vocabulary.py``
checks the first one over every command):

* one long option has one short form, and one short form one meaning
  (``-s`` is ``--scene``, ``-o`` is ``--output``, ``-r`` is ``--rate``,
  ``-n`` is ``--namespace``, ...);
* ``--scene`` defaults to :data:`DEFAULT_SCENE` (the default scene of every
  tmkit node) wherever a plan is drawn, checked or streamed over a scene;
* ``--speed-scale`` is the velocity scale of the time parameterization
  (``--speed`` is a hidden alias that warns);
* ``-o`` / ``--output`` is always a file; a folder is ``--out-dir``.

Options a command used to have under another name stay as hidden options that
fail (or warn) naming the new spelling, see :func:`retired_option`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import click

__all__ = [
    "DEFAULT_SCENE",
    "SCENE_DEFAULT_HELP",
    "retired_option",
    "scene_option",
    "speed_scale_option",
    "start_option",
]

DEFAULT_SCENE = "panda_blocks"
SCENE_DEFAULT_HELP = f"default: {DEFAULT_SCENE}, the default scene of every tmkit node"


def positive(ctx: click.Context, param: click.Parameter, value: float | None) -> float | None:
    """click callback: a finite number above zero (None passes: the option was not given)."""
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise click.BadParameter(f"must be a positive number, got {value}")
    return value


def rate_option(help: str, default: float = 250.0) -> Callable:
    """``-r/--rate``: a stream rate in Hz, a positive number."""
    return click.option("--rate", "-r", type=float, default=default, show_default=True, callback=positive, help=help)


def scene_option(help: str, *, multiple: bool = False) -> Callable:
    """``-s/--scene SCENE`` (parameter ``scene_name``), defaulted to :data:`DEFAULT_SCENE`."""
    return click.option(
        "--scene",
        "-s",
        "scene_name",
        default=(DEFAULT_SCENE,) if multiple else DEFAULT_SCENE,
        multiple=multiple,
        metavar="SCENE",
        help=f"{help} ({SCENE_DEFAULT_HELP}).",
    )


def start_option(help_tail: str = "", *, exists: bool = False) -> Callable:
    """``--start START.tmp`` (parameter ``start_path``)."""
    return click.option(
        "--start",
        "start_path",
        type=click.Path(dir_okay=False, exists=exists),
        default=None,
        metavar="START.tmp",
        help="One-waypoint plan file with the start configuration (TMKit's q0.tmp); default: the plan's "
        f"start header (a leading one-waypoint motion), else the scene's start.{help_tail}",
    )


def _speed_value(value: float | None, hint: str, allow_zero: bool) -> float | None:
    if value is None:
        return None
    if allow_zero and value == 0:
        return value
    if not (math.isfinite(value) and 0 < value <= 1):
        raise click.BadParameter(f"must be in (0, 1], got {value}", param_hint=hint)
    return value


def speed_scale_option(default: float = 1.0, help: str | None = None, *, allow_zero: bool = False) -> Callable:
    """``--speed-scale X`` (parameter ``speed_scale``) in (0, 1], plus the hidden old ``--speed``.

    ``--speed`` still works but warns on stderr; giving both is a usage error.
    ``allow_zero`` lets 0 through (a client's "the server's default").
    """
    text = help or (
        "Scale of the URDF velocity limits, in (0, 1] (acceleration and jerk scale with its square and cube)."
    )

    def deco(f: Callable) -> Callable:
        @functools.wraps(f)
        def wrapper(*args, speed_alias: float | None = None, **kwargs):
            ctx = click.get_current_context()
            if speed_alias is not None:
                if ctx.get_parameter_source("speed_scale") is click.core.ParameterSource.COMMANDLINE:
                    raise click.UsageError("--speed is the old name of --speed-scale: give --speed-scale only")
                click.echo("warning: --speed is now --speed-scale; --speed will go away", err=True)
                kwargs["speed_scale"] = speed_alias
            return f(*args, **kwargs)

        wrapper = click.option(
            "--speed",
            "speed_alias",
            type=float,
            default=None,
            hidden=True,
            callback=lambda c, p, v: _speed_value(v, "--speed", allow_zero),
        )(wrapper)
        return click.option(
            "--speed-scale",
            type=float,
            default=default,
            show_default=True,
            callback=lambda c, p, v: _speed_value(v, "--speed-scale", allow_zero),
            help=text,
        )(wrapper)

    return deco


def retired_option(*decls: str, use: str, why: str = "", takes_value: bool = True) -> Callable:
    """A hidden option that used to exist under ``decls``: giving it is a usage error naming ``use``."""

    def refuse(ctx: click.Context, param: click.Parameter, value) -> None:
        if value is None or value is False:
            return
        old = "/".join(decls)
        raise click.UsageError(f"{old} is gone{': ' + why if why else ''}; use {use}", ctx=ctx)

    # a name of its own: click keys parsed values by name, and "--output-dir" would share "output_dir"
    name = "retired_" + "_".join(d.lstrip("-").replace("-", "_") for d in decls)
    return click.option(
        name,
        *decls,
        hidden=True,
        expose_value=False,
        is_flag=not takes_value,
        default=None if takes_value else False,
        callback=refuse,
    )
