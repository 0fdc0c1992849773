"""``tmkit tmsmt``: TMKit's ``tmsmt`` command line over this project's planner.

Arguments as TMKit takes them: input files in any order, dispatched on their
extension (``.urdf``/``package://...urdf`` and ``.robray``: the start scene,
merged in order; ``.pddl``: the domain and facts/goal; ``.py``: a domain
script), and TMKit's options ``-q START.tmp``, ``-g GOAL.robray``, ``-o
PLAN.tmp``, ``-t FILE.pddl``, ``-l SCRIPT``, ``-s SCENE``, ``--steps N``,
``-m SECONDS``, ``-r RESOLUTION``, ``--write-facts=FILE``, ``-v``, and those of
TMKit's command.md: ``-d DOMAIN.pddl`` (the task domain) and ``-i PLAN.tmp`` (load a
plan and show it).  TMKit's GUI is this project's browser view: ``--gui`` serves the
plan in it (``tmkit view``) on 127.0.0.1 once planned and prints its URL; ``-i``,
``--load-plan=PLAN`` or a ``PLAN.tmp`` input with ``--gui`` show a plan without
planning.  Options that need TMKit's renderer are refused by name, with what to use
instead.

TMKit's domain scripts import ``aminopy``/``tmsmtpy`` (TMKit's embedded
Python 2 runtime) and cannot run here.  Such a script is named in a message;
when the domain is TMKit's blocks world (actions pick-up, put-down, stack,
unstack over blocks and locations), the built-in blocks semantics stands in,
and the terminal says so.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import click

from tmkit_cli.tmsmt_args import USAGE, TmsmtArgs, parse_args

_BLOCKS_ACTIONS = {"pick-up": 2, "put-down": 2, "stack": 2, "unstack": 2}


def _pddl_kind(path: str) -> tuple[str, str]:
    from tmkit_planner import files

    try:  # a regular file within the PDDL size limit, UTF-8
        text = files.read_input(path, "PDDL file", files.MAX_PDDL_BYTES)
    except files.FileRefused as e:
        raise click.ClickException(str(e)) from None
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
    from tmkit_planner.semantics.blocks import BlocksSemantics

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
    from . import exit_now

    exit_now(run(args))


class _Fail(Exception):
    """Stop ``tmkit tmsmt`` with ``message`` on stderr and exit status ``code``."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code


def _say(message: str) -> None:
    click.echo(message, err=True)


def _pddl_files(args: TmsmtArgs) -> tuple[tuple[str | None, str | None], tuple[str | None, str | None]]:
    """``(domain path, text), (facts path, text)``: one domain, at most one facts/goal problem."""
    domains, problems = [], []
    for p in args.pddl:
        kind, text = _pddl_kind(p)
        (domains if kind == "domain" else problems).append((p, text))
    if len(domains) > 1:
        raise _Fail(f"error: several PDDL domains: {', '.join(p for p, _ in domains)}; give one")
    if len(problems) > 1:
        raise _Fail(f"error: several PDDL facts/goal files: {', '.join(p for p, _ in problems)}; give one")
    return (domains[0] if domains else (None, None)), (problems[0] if problems else (None, None))


def _domain_scripts(args: TmsmtArgs) -> tuple[str | None, list[tuple[str, str]]]:
    """The one semantics script of this project (or None) and TMKit's own scripts ``(path, import)``."""
    from tmkit_planner import files
    from tmkit_planner.semantics import tmkit_script_import

    semantics = None
    tmkit_scripts: list[tuple[str, str]] = []
    for s in args.scripts:
        try:
            files.read_input(s, "script")
        except files.FileRefused as e:
            raise _Fail(f"error: {e}") from None
        found = tmkit_script_import(s)
        if found:
            tmkit_scripts.append((s, found))
        elif semantics is None:
            semantics = s
        else:
            raise _Fail(f"error: several domain scripts ({semantics}, {s}); give one")
    return semantics, tmkit_scripts


def _stand_in_for_tmkit_scripts(tmkit_scripts: list[tuple[str, str]], semantics: str | None, dom) -> None:
    """TMKit's scripts cannot run here: the blocks semantics stands in for a blocks domain, else an error."""
    if not tmkit_scripts or semantics is not None:
        return
    where = "; ".join(w for _, w in tmkit_scripts)
    if dom is None or _is_blocks_domain(dom):
        _say(
            f"tmsmt: {where} -- TMKit's Python 2 runtime (aminopy/tmsmtpy), which cannot run here. "
            "The domain is TMKit's blocks world, so the built-in blocks semantics stands in "
            "(tmkit_planner/blocks.py: grid locations on surfaces, top-down grasps)."
        )
        return
    raise _Fail(
        f"error: {where} -- TMKit's Python 2 runtime (aminopy/tmsmtpy), which cannot run here, and the "
        f"domain{' ' + repr(str(dom.name)) if dom is not None else ''} is not TMKit's blocks world. Write its "
        "scene_objects/scene_state/goal_state/refine operators as a semantics plug-in "
        "(README: Coming from TMKit) and pass that .py instead."
    )


def _make_semantics(args: TmsmtArgs, semantics: str | None, dom, scene):
    from tmkit_planner.semantics.loader import load_semantics

    try:
        if semantics is not None:
            return load_semantics(semantics, scene)
        symbolic = _symbolic_actions(dom) if dom is not None else []
        if symbolic:
            _say(
                f"tmsmt: {', '.join(symbolic)}: no motion in the blocks semantics; planned as symbolic "
                "actions (plan lines without motion), as in TMKit when a script binds no operator for them"
            )
        return _blocks_with_symbolic(scene, args.resolution or 0.1, symbolic)
    except (ValueError, RuntimeError) as e:
        raise _Fail(f"error: {e}") from None


def _combined_goal(scene, sem, dom, goal_scene, problem_path: str | None, problem_text: str, note) -> str | None:
    """A goal scene and a PDDL goal together: both must hold (TMKit's safety demo)."""
    from tmkit_planner import task
    from tmkit_planner.checker import Checker
    from tmkit_planner.semantics import World

    try:
        d = dom or task.parse_domain(sem.domain_text())
        w0 = World(scene, Checker(scene), scene.start_q, scene.initial_state)
        prob = task.parse_problem_text(d, problem_text, problem_path or "<problem>", sem.objects(w0))
        task.check_problem_against_scene(prob, sem.objects(w0), sem.initial_state(w0), problem_path or "<problem>")
    except (task.TaskError, ValueError) as e:
        raise _Fail(f"error: {e}") from None
    if prob.goal is None:
        return None
    goal_text = f"(and {sem.goal_from_scene(w0, goal_scene)} {prob.goal})"
    note(f"goal: the goal scene and {problem_path}: {goal_text}")
    return goal_text


def _write_facts(path: str, scene, sem, dom, goal_scene) -> None:
    from tmkit_planner import task
    from tmkit_planner.checker import Checker
    from tmkit_planner.semantics import World

    try:
        w = World(scene, Checker(scene), scene.start_q, scene.initial_state)
        gtext = sem.goal_from_scene(w, goal_scene) if goal_scene is not None else None
        Path(path).write_text(
            _facts_text(dom or task.parse_domain(sem.domain_text()), sem.objects(w), sem.initial_state(w), gtext)
        )
    except (OSError, ValueError) as e:
        raise _Fail(f"error: --write-facts={path}: {e}") from None


def _progress(args: TmsmtArgs, note) -> Callable[[str, dict], None]:
    def progress(kind: str, d: dict) -> None:
        if not args.verbose:
            return
        if kind == "horizon":
            note(f"task horizon {d['horizon']}")
        elif kind == "candidate":
            note(f"task plan {d['n']}: {', '.join(d.get('actions', []))}")
        elif kind == "learned":
            note(f"learned: {d['constraint']}")

    return progress


def _append_times(path: str, res) -> None:
    try:
        with open(path, "a", encoding="utf-8") as f:
            f.write(f"{res.stats.total_time:.6f} {res.stats.task_time:.6f} {res.stats.motion_time:.6f}\n")
    except OSError as e:
        _say(f"warning: -T {path}: {e.strerror or e}")


def run(args: TmsmtArgs) -> int:
    """Plan as TMKit's tmsmt does; the exit status (0 planned, 1 no plan, 2 bad input)."""
    try:
        return _run(args)
    except _Fail as e:
        _say(str(e))
        return e.code


def _serve_view(scene, plan, port: int, what: str) -> int:
    """TMKit's GUI: the plan in the browser view (``tmkit view``), served on 127.0.0.1 until
    Ctrl-C or SIGTERM; its URL is printed first.  Exit status 0, 1 when the plan cannot be
    streamed on the scene."""
    import signal
    import threading

    from tmkit_executor.stream import DEFAULT_RATE, ScheduleError, build_schedule
    from tmkit_executor.view.model import ViewModel
    from tmkit_executor.view.timeline import Player, timeline_from_schedule
    from tmkit_executor.view.viewer import Viewer, add_player_controls
    from tmkit_planner.planfile.start import plan_start

    start = plan_start(plan)
    try:
        q0 = scene.q_from_dict(start) if start else None
        schedule = build_schedule(scene, plan, rate=DEFAULT_RATE, start_q=q0)
    except (ScheduleError, ValueError) as e:
        raise _Fail(f"error: --gui: {what}: {e}", 1) from None
    timeline = timeline_from_schedule(scene, schedule, source=what)
    model = ViewModel(scene)
    viewer = Viewer(model, host="127.0.0.1", port=port, title=f"tmkit tmsmt: {what}")
    player = Player(timeline, model)
    player.loop = True
    add_player_controls(viewer, player, 1.0 / DEFAULT_RATE)
    model.set_paths(timeline.paths)
    stop = threading.Event()
    old = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    viewer.start()
    try:
        _say(f"tmsmt: view at {viewer.url}  ({what}, {timeline.duration:.2f} s; Ctrl-C stops)")
        player.play()
        stop.wait()
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        player.close()
        viewer.stop()
    return 0


def _run_view_only(args: TmsmtArgs) -> int:
    """``-i PLAN.tmp`` (``--load-plan``, a PLAN.tmp input with ``--gui``): show a plan, no planning."""
    from tmkit_cli.startconf import start_or_exit
    from tmkit_planner import planfile
    from tmkit_planner.scene import SceneError, load_scene_args
    from tmkit_planner.scene.robray import RobrayError

    if not args.scenes:
        raise _Fail(f"error: {args.load_plan}: showing a plan needs its scene (a URDF and .robray files)")
    try:
        plan = planfile.parse_file(args.load_plan)
    except planfile.PlanFileError as e:
        raise _Fail(f"error: {e}", 1) from None
    except OSError as e:
        raise _Fail(f"error: {args.load_plan}: {e.strerror or e}", 1) from None
    start_values = start_or_exit(plan, args.start, code=2)
    try:
        scene = load_scene_args(args.scenes, start=start_values, warn=lambda m: _say(f"warning: {m}"))
    except (SceneError, RobrayError) as e:
        raise _Fail(f"error: {e}") from None
    return _serve_view(scene, plan, args.gui_port, f"plan {args.load_plan}")


def _run(args: TmsmtArgs) -> int:
    if args.load_plan is not None:
        return _run_view_only(args)
    (domain_path, domain_text), (problem_path, problem_text) = _pddl_files(args)
    if not args.scenes:
        # a pure task plan, as `tmsmt ops.pddl facts.pddl -o plan.tmp`
        if args.goals or args.start:
            raise _Fail("error: -g and -q need a scene (a URDF and .robray files)")
        if args.gui:
            raise _Fail("error: --gui shows the plan over its scene: give a URDF and .robray files")
        if not (domain_path and problem_path):
            raise _Fail("error: without a scene, give a PDDL domain and a facts file (pure task planning)")
        from tmkit_cli.taskplan import plan_task_only

        return plan_task_only(domain_path, problem_path, args.output, args.timeout, args.steps)

    # a scene: the motion layer (imported only here: a pure task plan above needs none of it)
    from tmkit_cli.startconf import start_or_exit
    from tmkit_cli.tamp_cli import call_plan_tamp, write_result
    from tmkit_planner import task
    from tmkit_planner.scene import SceneError, load_goal_scene, load_scene_args
    from tmkit_planner.scene.robray import RobrayError
    from tmkit_planner.tamp import TampOptions

    note = (lambda m: _say(f"tmsmt: {m}")) if args.verbose else (lambda m: None)
    semantics, tmkit_scripts = _domain_scripts(args)
    try:
        dom = task.parse_domain(domain_text, domain_path) if domain_text else None
    except task.TaskError as e:
        raise _Fail(f"error: {e}") from None
    _stand_in_for_tmkit_scripts(tmkit_scripts, semantics, dom)
    start_values = start_or_exit(None, args.start, code=2)

    try:
        scene = load_scene_args(args.scenes, start=start_values, warn=lambda m: _say(f"warning: {m}"))
        goal_scene = load_goal_scene(args.scenes, args.goals, start=start_values) if args.goals else None
    except (SceneError, RobrayError) as e:
        raise _Fail(f"error: {e}") from None
    note(
        f"scene: {len(scene.frames)} frames, robot {Path(scene.spec.robot.urdf).name}, "
        f"planning group {', '.join(scene.group)} (the chain of {scene.end_effector})"
    )
    sem = _make_semantics(args, semantics, dom, scene)
    if goal_scene is None and problem_text is None:
        raise _Fail("error: no goal: give a goal scene (-g GOAL.robray) or a PDDL goal file")
    goal_text = None
    if goal_scene is not None and problem_text is not None:
        goal_text = _combined_goal(scene, sem, dom, goal_scene, problem_path, problem_text, note)
    if args.write_facts:
        _write_facts(args.write_facts, scene, sem, dom, goal_scene)
        note(f"facts written to {args.write_facts}")

    opts = TampOptions(
        timeout=args.timeout,
        seed=args.seed,
        max_horizon=args.steps,
        motion_timeout=args.motion_timeout,
        deterministic=args.deterministic,
    )
    res = call_plan_tamp(
        scene,
        goal=goal_text,
        problem_text=problem_text if goal_scene is None else None,
        goal_scene=goal_scene if goal_text is None else None,
        domain_text=domain_text,
        semantics=sem,
        options=opts,
        progress=_progress(args, note),
        problem_filename=problem_path or "<problem>",
        domain_filename=domain_path or "<domain>",
    )
    if args.times_file:
        _append_times(args.times_file, res)
    write_result(res, scene, args.output, f"tmkit tmsmt: {res.message}; the first motion is the start configuration")
    # the counts of Plan.summary and one planning time, the figure the plan file's header gives
    _say(
        f"tmsmt: {res.plan.summary()} in {res.stats.total_time:.2f} s"
        + (f" -> {args.output}" if args.output and args.output != "-" else "")
    )
    if args.gui:
        from tmkit_planner.planfile.start import with_start_header

        start = res.start_q if res.start_q is not None else scene.start_q
        return _serve_view(scene, with_start_header(res.plan, scene.joint_names, start), args.gui_port, "the plan")
    return 0
