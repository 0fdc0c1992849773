"""TMKit's ``tmsmt`` arguments: what ``tmkit tmsmt`` accepts, refuses and how it reads them.

Input files in any order, dispatched on their extension, and TMKit's options; see
:data:`USAGE` and :func:`parse_args`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import click

__all__ = ["USAGE", "TmsmtArgs", "parse_args"]

# options that need TMKit's renderer or Lisp runtime, and what to use instead
_REFUSED = {
    "--render": "use `tmkit render PLAN --scene ... -o plan.gif` for an animation",
    "--camera-tf": "the renderer's camera is not configurable here; `tmkit render` draws a fixed view",
    "--render-options": "use `tmkit render` (see its --help)",
    "--render-include": "use `tmkit render` (see its --help)",
    "--render-time-scale": "use `tmkit render` (see its --help)",
    "--render-fast": "use `tmkit render` (see its --help)",
    "--render-medium": "use `tmkit render` (see its --help)",
    "--render-full-hd": "use `tmkit render` (see its --help)",
    "--render-4k": "use `tmkit render` (see its --help)",
    "--encode-video": "use `tmkit render PLAN --scene ... -o plan.gif`",
    "--python-shell": "TMKit's CLPython shell is not available; use python3 with `import tmkit_planner`",
}

#: a plan given to look at (``PLAN.tmp``, ``--load-plan=PLAN``) without --gui
_PLAN_WITHOUT_GUI = (
    "a plan file as input is loaded to be shown: add --gui (or give it with -i PLAN.tmp) to open the "
    "browser view, or use `tmkit check`/`tmkit render`/`tmkit replay` with it, or -q for a start configuration"
)

USAGE = """Usage: tmkit tmsmt [OPTIONS] INPUT...

Compute a task-motion plan, as TMKit's tmsmt does.

Inputs (any order, by extension):
  ROBOT.urdf | package://PKG/.../ROBOT.urdf   robot (example-robot-data, ament index)
  SCENE.robray                                start scene files, merged in order
  DOMAIN.pddl FACTS.pddl                      task domain, facts or goal (PDDL)
  SCRIPT.py                                   domain script (this project's semantics)

Options:
  -q PLAN.tmp            initial configuration (one-waypoint plan file)
  -i PLAN.tmp            load and show PLAN.tmp in the browser view (no planning)
  -g SCENE.robray        goal scene (may be partial: only the frames that move)
  -o PLAN.tmp            output plan file (default: stdout)
  -t FILE.pddl           task domain or facts file
  -d DOMAIN.pddl         task domain file
  -l SCRIPT.py           load a domain script
  -s SCENE.robray        start scene file
  --steps N              maximum number of task steps (default 40)
  -m SECONDS             motion planning timeout per query (default 2)
  -r RESOLUTION          grid resolution of the blocks semantics, m (default 0.1)
  --timeout SECONDS      whole planning time limit (default 120)
  --seed N               random seed of the motion layer (default 0)
  --deterministic        bound planning by work, not wall time: the same plan on any
                         machine load (as tmkit plan --deterministic)
  --write-facts=FILE     write the initial task facts (PDDL problem) to FILE
  --gui                  after planning, serve the plan in the browser view (tmkit view)
                         on 127.0.0.1 and print its URL; Ctrl-C stops
  --gui-port PORT        port of that view (default 8080; taken: the next free one; 0: any)
  --load-plan=PLAN.tmp   with --gui: show PLAN.tmp instead of planning (as -i)
  -v, --verbose          be verbose
  -h, --help             show this message

Refused (need TMKit's renderer or Lisp runtime): --render, --camera-tf, --render-*,
--encode-video, --python-shell.
"""


class _ArgError(click.UsageError):
    pass


@dataclass
class TmsmtArgs:
    scenes: list[str] = field(default_factory=list)
    pddl: list[str] = field(default_factory=list)
    scripts: list[str] = field(default_factory=list)
    goals: list[str] = field(default_factory=list)
    start: str | None = None
    output: str | None = None
    steps: int = 40
    motion_timeout: float = 2.0
    resolution: float | None = None
    timeout: float = 120.0
    seed: int = 0
    deterministic: bool = False
    write_facts: str | None = None
    times_file: str | None = None
    verbose: bool = False
    gui: bool = False
    gui_port: int = 8080
    #: a plan to show instead of planning (-i, --load-plan, a PLAN.tmp input)
    load_plan: str | None = None


def _number(opt: str, text: str, kind=float):
    try:
        v = kind(text)
    except ValueError:
        raise _ArgError(f"option {opt} needs a number, got {text!r}") from None
    if not v > 0:
        raise _ArgError(f"option {opt} needs a positive number, got {text!r}")
    return v


def _integer(opt: str, text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise _ArgError(f"option {opt} needs an integer") from None


def _port(opt: str, text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise _ArgError(f"option {opt} needs a port number, got {text!r}") from None
    if not 0 <= v <= 65535:
        raise _ArgError(f"option {opt} needs a port in 0..65535, got {text!r}")
    return v


# options with a value: option -> (TmsmtArgs field, how to read the value; None: the text itself)
_VALUED: dict[str, tuple[str, Callable[[str, str], object] | None]] = {
    "-q": ("start", None),
    "-i": ("load_plan", None),
    "-d": ("pddl", None),
    "--gui-port": ("gui_port", lambda o, t: _port(o, t)),
    "-g": ("goals", None),
    "-o": ("output", None),
    "-t": ("pddl", None),
    "-l": ("scripts", None),
    "-s": ("scenes", None),
    "--steps": ("steps", lambda o, t: _number(o, t, int)),
    "-m": ("motion_timeout", _number),
    "--motion-timeout": ("motion_timeout", _number),
    "-r": ("resolution", _number),
    "-T": ("times_file", None),
    "--timeout": ("timeout", _number),
    "--seed": ("seed", _integer),
}

# inputs by extension: suffix -> TmsmtArgs list they go to, or the reason they are refused
_INPUTS: tuple[tuple[tuple[str, ...], str | None, str], ...] = (
    ((".robray", ".urdf", ".urdf.xml"), "scenes", ""),
    ((".pddl",), "pddl", ""),
    ((".py",), "scripts", ""),
    (
        (".lisp",),
        None,
        "Lisp domain scripts need TMKit's Lisp runtime; write the semantics in Python "
        "against tmkit_planner.semantics (README: Coming from TMKit)",
    ),
    ((".tmp",), "load_plan", ""),
)


def _input(a: TmsmtArgs, arg: str) -> None:
    low = arg.lower()
    for suffixes, where, refused in _INPUTS:
        if low.endswith(suffixes):
            if where is None:
                raise _ArgError(f"{arg}: {refused}")
            if isinstance(getattr(a, where), list):
                getattr(a, where).append(arg)
            else:
                setattr(a, where, arg)
            return
    raise _ArgError(f"unknown input type {arg!r} (expected .urdf, .robray, .pddl or .py)")


def _set(a: TmsmtArgs, opt: str, text: str) -> None:
    where, read = _VALUED[opt]
    value = text if read is None else read(opt, text)
    if isinstance(getattr(a, where), list):
        getattr(a, where).append(value)
    else:
        setattr(a, where, value)


def parse_args(argv: list[str]) -> TmsmtArgs:
    """TMKit's tmsmt arguments; raises a usage error naming the problem."""
    a = TmsmtArgs()
    i = 0
    while i < len(argv):
        arg = argv[i]
        name = arg.split("=", 1)[0]
        if name in _REFUSED:
            raise _ArgError(f"{name} is not supported: {_REFUSED[name]}")
        if arg in _VALUED:
            i += 1
            if i >= len(argv):
                raise _ArgError(f"option {arg} needs a value")
            _set(a, arg, argv[i])
            if arg == "-i":
                a.gui = True  # TMKit's command.md: -i loads a plan and shows it
        elif name == "--write-facts":
            if "=" not in arg or not arg.split("=", 1)[1]:
                raise _ArgError("--write-facts needs a file: --write-facts=FILE")
            a.write_facts = arg.split("=", 1)[1]
        elif name == "--load-plan":
            if "=" not in arg or not arg.split("=", 1)[1]:
                raise _ArgError("--load-plan needs a file: --load-plan=PLAN.tmp")
            a.load_plan = arg.split("=", 1)[1]
        elif arg == "--gui":
            a.gui = True
        elif arg == "--deterministic":
            a.deterministic = True
        elif arg in ("-v", "--verbose"):
            a.verbose = True
        elif arg.startswith("-") and arg not in ("-", "--"):
            raise _ArgError(f"unrecognized option {arg!r} (see tmkit tmsmt --help)")
        elif arg != "--":
            _input(a, arg)
        i += 1
    if a.load_plan is not None and not a.gui:
        raise _ArgError(f"{a.load_plan}: {_PLAN_WITHOUT_GUI}")
    return a
