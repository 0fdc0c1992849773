"""``tmkit tmsmt``: TMKit's ``tmsmt`` command line over this project's planner.

Arguments as TMKit takes them: input files in any order, dispatched on their
extension (``.urdf``/``package://...urdf`` and ``.robray``: the start scene,
merged in order; ``.pddl``: the domain and facts/goal; ``.py``: a domain
script), and TMKit's options ``-q START.tmp``, ``-g GOAL.robray``, ``-o
PLAN.tmp``, ``-t FILE.pddl``, ``-l SCRIPT``, ``-s SCENE``, ``--steps N``,
``-m SECONDS``, ``-r RESOLUTION``, ``--write-facts=FILE``, ``-v``.  Options
that need TMKit's GUI or renderer are refused by name, with what to use
instead.

TMKit's domain scripts import ``aminopy``/``tmsmtpy`` (TMKit's embedded
Python 2 runtime) and cannot run here.  Such a script is named in a message;
when the domain is TMKit's blocks world (actions pick-up, put-down, stack,
unstack over blocks and locations), the built-in blocks semantics stands in,
and the terminal says so.
"""

from __future__ import annotations

import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import click

# options that need TMKit's GUI, renderer or Lisp runtime, and what to use instead
_REFUSED = {
    "--gui": "TMKit's GUI is not part of this project; draw the plan with `tmkit render PLAN --scene ...` "
    "or stream it with `tmkit replay` (RViz/Foxglove read /tmkit/scene_markers)",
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
    "--load-plan": "to look at or check a plan, use `tmkit render`/`tmkit check PLAN --scene ...`",
}

_BLOCKS_ACTIONS = {"pick-up": 2, "put-down": 2, "stack": 2, "unstack": 2}

USAGE = """Usage: tmkit tmsmt [OPTIONS] INPUT...

Compute a task-motion plan, as TMKit's tmsmt does.

Inputs (any order, by extension):
  ROBOT.urdf | package://PKG/.../ROBOT.urdf   robot (example-robot-data, ament index)
  SCENE.robray                                start scene files, merged in order
  DOMAIN.pddl FACTS.pddl                      task domain, facts or goal (PDDL)
  SCRIPT.py                                   domain script (this project's semantics)

Options:
  -q PLAN.tmp            initial configuration (one-waypoint plan file)
  -g SCENE.robray        goal scene (may be partial: only the frames that move)
  -o PLAN.tmp            output plan file (default: stdout)
  -t FILE.pddl           task domain or facts file
  -l SCRIPT.py           load a domain script
  -s SCENE.robray        start scene file
  --steps N              maximum number of task steps (default 40)
  -m SECONDS             motion planning timeout per query (default 2)
  -r RESOLUTION          grid resolution of the blocks semantics, m (default 0.1)
  --timeout SECONDS      whole planning time limit (default 120)
  --seed N               random seed of the motion layer (default 0)
  --write-facts=FILE     write the initial task facts (PDDL problem) to FILE
  -v, --verbose          be verbose
  -h, --help             show this message

Refused (need TMKit's GUI or renderer): --gui, --render, --camera-tf, --render-*,
--encode-video, --python-shell, --load-plan.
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
    write_facts: str | None = None
    times_file: str | None = None
    verbose: bool = False


def parse_args(argv: list[str]) -> TmsmtArgs:
    """TMKit's tmsmt arguments; raises a usage error naming the problem."""
    a = TmsmtArgs()
    i = 0

    def value(opt: str) -> str:
        nonlocal i
        i += 1
        if i >= len(argv):
            raise _ArgError(f"option {opt} needs a value")
        return argv[i]

    def number(opt: str, text: str, kind=float):
        try:
            v = kind(text)
        except ValueError:
            raise _ArgError(f"option {opt} needs a number, got {text!r}") from None
        if not v > 0:
            raise _ArgError(f"option {opt} needs a positive number, got {text!r}")
        return v

    while i < len(argv):
        arg = argv[i]
        name = arg.split("=", 1)[0]
        if name in _REFUSED:
            raise _ArgError(f"{name} is not supported: {_REFUSED[name]}")
        if arg == "--":
            i += 1
            continue
        if arg in ("-q",):
            a.start = value(arg)
        elif arg == "-g":
            a.goals.append(value(arg))
        elif arg == "-o":
            a.output = value(arg)
        elif arg == "-t":
            a.pddl.append(value(arg))
        elif arg == "-l":
            a.scripts.append(value(arg))
        elif arg == "-s":
            a.scenes.append(value(arg))
        elif arg == "--steps":
            a.steps = number(arg, value(arg), int)
        elif arg in ("-m", "--motion-timeout"):
            a.motion_timeout = number(arg, value(arg))
        elif arg == "-r":
            a.resolution = number(arg, value(arg))
        elif arg == "-T":
            a.times_file = value(arg)
        elif arg == "--timeout":
            a.timeout = number(arg, value(arg))
        elif arg == "--seed":
            try:
                a.seed = int(value(arg))
            except ValueError:
                raise _ArgError("option --seed needs an integer") from None
        elif name == "--write-facts":
            if "=" not in arg or not arg.split("=", 1)[1]:
                raise _ArgError("--write-facts needs a file: --write-facts=FILE")
            a.write_facts = arg.split("=", 1)[1]
        elif arg in ("-v", "--verbose"):
            a.verbose = True
        elif arg.startswith("-") and arg != "-":
            raise _ArgError(f"unrecognized option {arg!r} (see tmkit tmsmt --help)")
        else:
            low = arg.lower()
            if low.endswith(".robray") or low.endswith(".urdf") or low.endswith(".urdf.xml"):
                a.scenes.append(arg)
            elif low.endswith(".pddl"):
                a.pddl.append(arg)
            elif low.endswith(".py"):
                a.scripts.append(arg)
            elif low.endswith(".lisp"):
                raise _ArgError(
                    f"{arg}: Lisp domain scripts need TMKit's Lisp runtime; write the semantics in Python "
                    "against tmkit_planner.semantics (README: Coming from TMKit)"
                )
            elif low.endswith(".tmp"):
                raise _ArgError(
                    f"{arg}: a plan file as input loads a plan into TMKit's GUI; "
                    "use `tmkit check`/`tmkit render`/`tmkit replay` with it, or -q for a start configuration"
                )
            else:
                raise _ArgError(f"unknown input type {arg!r} (expected .urdf, .robray, .pddl or .py)")
        i += 1
    return a


def _pddl_kind(path: str) -> tuple[str, str]:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise click.ClickException(f"{path}: cannot read: {e.strerror or e}") from None
    stripped = re.sub(r";[^\n]*", "", text)
    m = re.search(r"\(\s*define\s*\(\s*(domain|problem)\b", stripped, re.IGNORECASE)
    if m is None:
        raise click.ClickException(
            f"{path}: neither a PDDL domain nor a problem: no '(define (domain ...' or '(define (problem ...'"
        )
    return m.group(1).lower(), text


def _is_blocks_domain(domain) -> bool:
    """TMKit's blocks world: its four actions (others, like tm-blocks-safety's
    enable-motion, may come on top) and its predicates."""
    acts = {str(a.name).lower(): len(a.parameters) for a in domain.actions}
    preds = {str(p.name).lower() for p in domain.predicates}
    return (
        all(acts.get(k) == n for k, n in _BLOCKS_ACTIONS.items())
        and {"on", "ontable", "clear", "holding", "handempty"} <= preds
    )


def _symbolic_actions(domain) -> list[str]:
    return sorted(str(a.name) for a in domain.actions if str(a.name).lower() not in _BLOCKS_ACTIONS)


def _blocks_with_symbolic(scene, cell: float, symbolic: list[str]):
    """The blocks semantics; actions outside its four refine to no motion at all."""
    from tmkit_planner.blocks import BlocksSemantics

    names = {n.lower() for n in symbolic}

    class _Blocks(BlocksSemantics):
        def refine(self, action, world):
            if action.name.lower() in names:
                return []
            return super().refine(action, world)

    return _Blocks(scene, cell=cell)


def _facts_text(domain, objects: dict[str, str], init, goal_text: str | None) -> str:
    by_type: dict[str, list[str]] = {}
    for o, t in objects.items():
        by_type.setdefault(t, []).append(o)
    objs = "\n    ".join(" ".join(names) + f" - {t}" for t, names in by_type.items())
    atoms = "\n    ".join("(" + " ".join(a) + ")" for a in sorted(init))
    goal = f"\n  (:goal {goal_text})" if goal_text else ""
    return (
        f"(define (problem tmsmt-facts)\n  (:domain {domain.name})\n  (:objects\n    {objs})\n"
        f"  (:init\n    {atoms}){goal})\n"
    )


@click.command(
    "tmsmt",
    context_settings={"ignore_unknown_options": True, "allow_extra_args": True, "help_option_names": []},
    add_help_option=False,
)
@click.argument("argv", nargs=-1, type=click.UNPROCESSED)
def tmsmt(argv: tuple[str, ...]) -> None:
    """TMKit's tmsmt command line: plan from URDF, robray, PDDL and script files."""
    if not argv or any(x in ("-h", "-?", "--help") for x in argv):
        click.echo(USAGE)
        raise SystemExit(0 if argv else 2)
    if "--version" in argv:
        from . import __version__

        click.echo(f"tmkit tmsmt {__version__}")
        raise SystemExit(0)
    try:
        args = parse_args(list(argv))
    except click.UsageError as e:
        click.echo(f"tmkit tmsmt: {e.message}\nTry 'tmkit tmsmt --help' for more information.", err=True)
        raise SystemExit(2) from None
    raise SystemExit(run(args))


def run(args: TmsmtArgs) -> int:
    from tmkit_planner import planfile, task
    from tmkit_planner.planstart import with_start_header
    from tmkit_planner.robray import RobrayError
    from tmkit_planner.scene import SceneError
    from tmkit_planner.semantics import tmkit_script_import

    say = lambda m: click.echo(m, err=True)  # noqa: E731
    note = (lambda m: click.echo(f"tmsmt: {m}", err=True)) if args.verbose else (lambda m: None)

    # PDDL: one domain, at most one facts/goal problem
    domains, problems = [], []
    for p in args.pddl:
        kind, text = _pddl_kind(p)
        (domains if kind == "domain" else problems).append((p, text))
    if len(domains) > 1:
        say(f"error: several PDDL domains: {', '.join(p for p, _ in domains)}; give one")
        return 2
    if len(problems) > 1:
        say(f"error: several PDDL facts/goal files: {', '.join(p for p, _ in problems)}; give one")
        return 2
    domain_path, domain_text = domains[0] if domains else (None, None)
    problem_path, problem_text = problems[0] if problems else (None, None)

    if not args.scenes:
        # a pure task plan, as `tmsmt ops.pddl facts.pddl -o plan.tmp`
        if args.goals or args.start:
            say("error: -g and -q need a scene (a URDF and .robray files)")
            return 2
        if not (domain_path and problem_path):
            say("error: without a scene, give a PDDL domain and a facts file (pure task planning)")
            return 2
        from tmkit_cli.plan_cmd import plan_task_only

        return plan_task_only(domain_path, problem_path, args.output, args.timeout, args.steps)

    # domain scripts
    semantics = None
    tmkit_scripts: list[tuple[str, str]] = []
    for s in args.scripts:
        try:
            text = Path(s).read_text(encoding="utf-8")
        except OSError as e:
            say(f"error: {s}: cannot read: {e.strerror or e}")
            return 2
        found = tmkit_script_import(s)
        if found:
            tmkit_scripts.append((s, found))
        elif semantics is None:
            semantics = s
        else:
            say(f"error: several domain scripts ({semantics}, {s}); give one")
            return 2

    try:
        dom = task.parse_domain(domain_text, domain_path) if domain_text else None
    except task.TaskError as e:
        say(f"error: {e}")
        return 2
    if tmkit_scripts:
        where = "; ".join(w for _, w in tmkit_scripts)
        if semantics is None and (dom is None or _is_blocks_domain(dom)):
            say(
                f"tmsmt: {where} -- TMKit's Python 2 runtime (aminopy/tmsmtpy), which cannot run here. "
                "The domain is TMKit's blocks world, so the built-in blocks semantics stands in "
                "(tmkit_planner/blocks.py: grid locations on surfaces, top-down grasps)."
            )
        elif semantics is None:
            say(
                f"error: {where} -- TMKit's Python 2 runtime (aminopy/tmsmtpy), which cannot run here, and the "
                f"domain{' ' + repr(str(dom.name)) if dom is not None else ''} is not TMKit's blocks world. Write its "
                "scene_objects/scene_state/goal_state/refine operators as a semantics plug-in "
                "(README: Coming from TMKit) and pass that .py instead."
            )
            return 2

    # start configuration
    start_values = None
    if args.start:
        try:
            start_values = planfile.parse_file(args.start).configuration()
        except planfile.PlanFileError as e:
            say(f"{e.filename}:{e.line}:{e.column}: error: {e.message}")
            return 2
        except (OSError, ValueError) as e:
            say(f"{args.start}: error: {getattr(e, 'strerror', None) or e}")
            return 2

    from tmkit_planner.checker import Checker
    from tmkit_planner.scene import load_goal_scene, load_scene_args
    from tmkit_planner.semantics import World
    from tmkit_planner.semantics_loader import load_semantics
    from tmkit_planner.tamp import TampOptions, plan_tamp

    t0 = time.perf_counter()
    try:
        scene = load_scene_args(args.scenes, start=start_values, warn=lambda m: say(f"warning: {m}"))
        goal_scene = load_goal_scene(args.scenes, args.goals, start=start_values) if args.goals else None
    except (SceneError, RobrayError) as e:
        say(f"error: {e}")
        return 2
    note(
        f"scene: {len(scene.frames)} frames, robot {Path(scene.spec.robot.urdf).name}, "
        f"planning group {', '.join(scene.group)} (the chain of {scene.end_effector})"
    )
    try:
        if semantics is None:
            symbolic = _symbolic_actions(dom) if dom is not None else []
            if symbolic:
                say(
                    f"tmsmt: {', '.join(symbolic)}: no motion in the blocks semantics; planned as symbolic "
                    "actions (plan lines without motion), as in TMKit when a script binds no operator for them"
                )
            sem = _blocks_with_symbolic(scene, args.resolution or 0.1, symbolic)
        else:
            sem = load_semantics(semantics, scene)
    except (ValueError, RuntimeError) as e:
        say(f"error: {e}")
        return 2

    if goal_scene is None and problem_text is None:
        say("error: no goal: give a goal scene (-g GOAL.robray) or a PDDL goal file")
        return 2
    # a goal scene and a PDDL goal together: both must hold (TMKit's safety demo)
    goal_text = None
    if goal_scene is not None and problem_text is not None:
        try:
            d = dom or task.parse_domain(sem.domain_text())
            w0 = World(scene, Checker(scene), scene.start_q, scene.initial_state)
            prob = task._parse_problem_text(d, problem_text, problem_path or "<problem>", sem.objects(w0))
            task.check_problem_against_scene(prob, sem.objects(w0), sem.initial_state(w0), problem_path or "<problem>")
            if prob.goal is not None:
                goal_text = f"(and {sem.goal_from_scene(w0, goal_scene)} {prob.goal})"
                note(f"goal: the goal scene and {problem_path}: {goal_text}")
        except (task.TaskError, ValueError) as e:
            say(f"error: {e}")
            return 2

    if args.write_facts:
        try:
            chk = Checker(scene)
            w = World(scene, chk, scene.start_q, scene.initial_state)
            gtext = sem.goal_from_scene(w, goal_scene) if goal_scene is not None else None
            Path(args.write_facts).write_text(
                _facts_text(dom or task.parse_domain(sem.domain_text()), sem.objects(w), sem.initial_state(w), gtext)
            )
            note(f"facts written to {args.write_facts}")
        except (OSError, ValueError) as e:
            say(f"error: --write-facts={args.write_facts}: {e}")
            return 2

    def progress(kind: str, d: dict) -> None:
        if not args.verbose:
            return
        if kind == "horizon":
            note(f"task horizon {d['horizon']}")
        elif kind == "candidate":
            note(f"task plan {d['n']}: {', '.join(d.get('actions', []))}")
        elif kind == "learned":
            note(f"learned: {d['constraint']}")

    opts = TampOptions(timeout=args.timeout, seed=args.seed, max_horizon=args.steps, motion_timeout=args.motion_timeout)
    try:
        res = plan_tamp(
            scene,
            goal=goal_text,
            problem_text=problem_text if goal_scene is None else None,
            goal_scene=goal_scene if goal_text is None else None,
            domain_text=domain_text,
            semantics=sem,
            options=opts,
            progress=progress,
            problem_filename=problem_path or "<problem>",
            domain_filename=domain_path or "<domain>",
        )
    except (task.TaskError, ValueError) as e:
        say(f"error: {e}")
        return 2
    elapsed = time.perf_counter() - t0
    if args.times_file:
        try:
            with open(args.times_file, "a", encoding="utf-8") as f:
                f.write(f"{res.stats.total_time:.6f} {res.stats.task_time:.6f} {res.stats.motion_time:.6f}\n")
        except OSError as e:
            say(f"warning: -T {args.times_file}: {e.strerror or e}")
    if not res.ok:
        say(f"error: {res.status}: {res.message}")
        return 1
    plan = with_start_header(res.plan, scene.joint_names, res.start_q if res.start_q is not None else scene.start_q)
    header = f"tmkit tmsmt: {res.message}; the first motion is the start configuration"
    if args.output and args.output != "-":
        planfile.write_file(plan, args.output, header=header)
    else:
        planfile.write(plan, sys.stdout, header=header)
    s = res.plan.summary()
    say(
        f"tmsmt: {s.actions} actions, {s.motion_plans} motions, {s.waypoints} waypoints in {elapsed:.2f} s"
        + (f" -> {args.output}" if args.output and args.output != "-" else "")
    )
    return 0
