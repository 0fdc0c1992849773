"""The task-motion planning loop (TMKit's IDTMP), ROS-free.

1. The semantics give the PDDL objects and initial state of the scene; the goal
   comes from a PDDL formula, a PDDL problem (its goal) or a goal scene.
2. The task planner proposes a task plan consistent with everything learned
   so far: Fast Downward with the learned constraints compiled in by default
   (:mod:`tmkit_planner.task.fd`), or the incremental SMT planner, which proposes
   the shortest one (``TampOptions.optimal``; by default the SMT planner on
   small problems, Fast Downward on large ones).
3. Its actions are refined in order: the semantics turn each action into
   end-effector targets and reparents, the motion layer plans the motions
   (IK + OMPL, every path re-checked), reparents are applied to the scene graph.
   Refinements are cached by task-plan prefix, so a new candidate that shares a
   prefix with an earlier one reuses its motions.
4. When an action cannot be refined, the failure becomes a constraint on the
   task level -- "not this action in this symbolic state" -- added to the same
   solver, and the solver is asked again.
5. The loop stops on success (the assembled plan must pass the checker against
   the start scene), on the time limit, or when the solver proves that no plan
   up to the maximum horizon is left; the result says which.

Soundness of learned constraints: a constraint is sound when the symbolic
state determines the geometry the refinement depends on.  For the blocks
semantics (blocks on grid cells or on each other) it does, up to the yaw of the
blocks.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import defaults
from .checker import Checker, check_plan_with, start_configuration
from .motion import MotionPlanner
from .planfile.model import Action, MotionPlan, Op, Plan, Reparent
from .scene import ReparentError, SceneModel, SceneState
from .semantics import Attach, MoveTo, RefinementError, SemanticsPlugin, World
from .semantics.gripper import GripError, Gripper, gripper_of, holds
from .semantics.loader import load_semantics
from .task.fd import make_task_planner
from .task.grounding import ground
from .task.model import TaskError
from .task.parsing import _parse_problem_text, parse_domain
from .task.problems import check_problem_against_scene, make_problem
from .task.smt import SmtPlanner
from .trajectory.timeplan import DEFAULT_MAX_STEP, time_plan

__all__ = ["STATUSES", "TampOptions", "TampResult", "TampSession", "TampStats", "plan_tamp"]

#: Result statuses: success, or why there is no plan.
STATUSES = ("success", "timeout", "infeasible", "unreachable", "invalid_request")


@dataclass
class TampOptions:
    """Knobs of :func:`plan_tamp`."""

    timeout: float = defaults.TIMEOUT  # s, the whole call
    seed: int = defaults.SEED
    planner: str = defaults.MOTION_PLANNER
    max_horizon: int = defaults.MAX_HORIZON
    motion_timeout: float = defaults.MOTION_TIMEOUT  # s, one motion query
    resolution: float = defaults.CHECK_RESOLUTION  # rad, sampled fallback only (models the certifier cannot bound)
    speed_scale: float = defaults.SPEED_SCALE
    sample_period: float = defaults.SAMPLE_PERIOD  # s, unused (motions are timed at their waypoints)
    max_step: float | None = DEFAULT_MAX_STEP  # rad, largest joint step between returned waypoints
    # True: the SMT task planner (shortest task plans); False: Fast Downward with
    # the learned constraints compiled in (much faster on long plans, not always
    # shortest); None: the SMT planner for small problems (at most
    # fd.AUTO_SMT_ACTIONS ground actions), Fast Downward for larger ones
    optimal: bool | None = None
    # True: bound the motion layer by work, not wall time (OMPL iterations, IK attempts), so
    # that the same request on the same world gives the same plan on any machine load; the
    # timeout still bounds the call (reaching it is a timeout, never a different plan)
    deterministic: bool = False
    # True: where the robot has finger joints, the fingers close on an object before it is
    # grasped and open before it is placed (motions of their own, :mod:`tmkit_planner.semantics.gripper`);
    # False: kinematic grasps only, as in TMKit (the fingers never move)
    gripper_motions: bool = True


@dataclass
class TampStats:
    task_time: float = 0.0
    motion_time: float = 0.0
    check_time: float = 0.0
    total_time: float = 0.0
    horizon: int = 0
    candidates: int = 0
    motion_attempts: int = 0
    motion_failures: int = 0
    constraints: int = 0
    cache_hits: int = 0

    def to_dict(self) -> dict[str, float | int]:
        return dict(self.__dict__)


@dataclass
class TampResult:
    """Outcome of :func:`plan_tamp`; ``status`` is one of :data:`STATUSES`."""

    ok: bool
    status: str
    message: str
    plan: Plan | None = None
    trajectories: dict[int, MotionPlan] = field(default_factory=dict)  # op index -> the timed motion of plan
    task_plan: list[str] = field(default_factory=list)
    learned: list[str] = field(default_factory=list)  # human-readable constraints
    stats: TampStats = field(default_factory=TampStats)
    start_q: np.ndarray | None = None


@dataclass
class _Prefix:
    """Refinement of a task-plan prefix: the ops so far and the world after them."""

    ops: list[Op]
    q: np.ndarray
    state: SceneState


ProgressFn = Callable[[str, dict[str, Any]], None]


@dataclass
class _Refiner:
    """Refines one action after a refined prefix: the semantics' steps, motions planned, frames reparented."""

    scene: SceneModel
    checker: Checker
    sem: SemanticsPlugin
    mp: MotionPlanner
    opts: TampOptions
    deadline: float
    stats: TampStats
    emit: ProgressFn
    motion_seed: int
    gripper: Gripper | None = None

    def refine(self, act: Any, pre: _Prefix) -> tuple[_Prefix | None, str | None, str]:
        """(the prefix extended by ``act``, None, "") or (None, the error, its reason)."""
        ops: list[Op] = [Action(act.text)]
        q, state = pre.q.copy(), pre.state
        try:
            for step in self.sem.refine(act, World(self.scene, self.checker, pre.q, pre.state)):
                if isinstance(step, MoveTo):
                    res, error, reason = self._move(act, step, q, state)
                    if error is not None:
                        return None, error, reason
                    ops.append(res.motion)
                    q = res.q_goal.copy()
                elif isinstance(step, Attach):
                    grip = self._grip(step, q, state)
                    if grip is not None:
                        ops.append(grip[0])
                        q = grip[1]
                    state = self.checker.reparent(state, q, step.frame, step.new_parent)
                    ops.append(Reparent(step.frame, step.new_parent))
        except RefinementError as e:
            return None, str(e), e.reason
        except ReparentError as e:
            return None, str(e), "reparent"
        return _Prefix(pre.ops + ops, q, state), None, ""

    def _grip(self, step: Attach, q: np.ndarray, state: SceneState) -> tuple[MotionPlan, np.ndarray] | None:
        """The finger motion before ``step`` (closing on a grasp, opening on a release) and the
        configuration after it; None without one.  Raises :class:`RefinementError`."""
        g = self.gripper
        if g is None:
            return None
        grasp = holds(self.scene, state, step.new_parent)  # the new parent hangs from the robot
        if grasp == holds(self.scene, state, step.frame):
            return None  # the same holder: a restack under the hand, a move between surfaces
        try:
            q_to = g.close_on(self.checker, q, state, step.frame) if grasp else g.opened(q)
        except GripError as e:
            raise RefinementError("grasp", str(e)) from None
        m = g.motion(q, q_to)
        if m is None:
            return None
        ok, where = self.mp.line_ok(np.stack([q, q_to]), state)
        if not ok:
            what = "closing on" if grasp else "opening around"
            raise RefinementError("grasp", f"the fingers {what} {step.frame} collide: {where}")
        return m, q_to

    def _move(self, act: Any, step: MoveTo, q: np.ndarray, state: SceneState) -> tuple[Any, str | None, str]:
        """(the motion result, None, "") or (None, the error, its reason)."""
        self.stats.motion_attempts += 1
        remaining = self.deadline - time.monotonic()
        if remaining <= 0:
            return None, "time limit reached", "refinement"
        tm = time.perf_counter()
        # deterministic: the motion layer is bounded by iterations; the call's deadline is a hard stop
        to = remaining if self.opts.deterministic else min(self.opts.motion_timeout, remaining)
        if step.configuration is not None:
            res = self.mp.plan_to_configuration(
                q, np.asarray(step.configuration), state, timeout=to, seed=self.motion_seed
            )
        else:
            res = self.mp.plan_to_pose(q, list(step.poses), state, timeout=to, seed=self.motion_seed)
        self.motion_seed += 1
        self.stats.motion_time += time.perf_counter() - tm
        self.emit("motion", {"action": act.text, "target": step.label, "ok": res.ok, "reason": res.reason})
        if not res.ok:
            self.stats.motion_failures += 1
            return None, f"{step.label or 'motion'}: {res.reason}: {res.message}", res.reason or "no_path"
        assert res.motion is not None and res.q_goal is not None
        return res, None, ""


def _goal_text(
    sem: SemanticsPlugin,
    world: World,
    domain: Any,
    goal: str | None,
    problem_text: str | None,
    goal_scene: SceneModel | None,
    problem_filename: str,
) -> tuple[str | None, Any]:
    """(goal formula text or None, parsed goal formula or None)."""
    given = [x is not None and x != "" for x in (goal, problem_text, goal_scene)]
    if sum(given) != 1:
        raise TaskError("give exactly one of a goal formula, a PDDL problem or a goal scene")
    if goal:
        return goal, None
    if goal_scene is not None:
        return sem.goal_from_scene(world, goal_scene), None
    prob = _parse_problem_text(domain, problem_text or "", problem_filename, sem.objects(world))
    if prob.goal is None:
        raise TaskError(f"{problem_filename}: problem has no :goal")
    check_problem_against_scene(
        prob,
        sem.objects(world),
        sem.initial_state(world),
        problem_filename,
        hint=" (examples/panda_blocks_sussman.pddl fits the bundled panda_blocks scene)",
    )
    return None, prob.goal


def plan_tamp(
    scene: SceneModel,
    *,
    goal: str | None = None,
    problem_text: str | None = None,
    goal_scene: SceneModel | None = None,
    domain_text: str | None = None,
    semantics: SemanticsPlugin | str | None = None,
    start: Any = None,
    start_state: SceneState | None = None,
    options: TampOptions | None = None,
    progress: ProgressFn | None = None,
    problem_filename: str = "<problem>",
    domain_filename: str = "<domain>",
) -> TampResult:
    """Plan a task-motion plan for ``goal`` (or ``problem_text``'s goal, or ``goal_scene``).

    ``start``: None (the scene's start), a full configuration, a joint-name dict
    or a one-waypoint plan (see :func:`checker.start_configuration`).
    ``start_state``: the scene-graph state to start from (None: the scene's initial
    state); the symbolic initial state is derived from it and ``start``.
    Bad input raises ``TaskError``/``ValueError`` with a message naming it;
    planning outcomes (timeout, infeasible, unreachable) come back as a result.

    Every motion of the plan returned is certified collision-free between its
    samples along the interpolation a controller executes (the motion layer, the plan
    check and the timing all judge motions with :class:`checker.MotionCertifier`), so
    no plan is ever re-planned for a graze.  ``options.timeout`` bounds the whole call,
    set-up included.  A one-shot :class:`TampSession`; keep a session to plan many
    goals on one scene.
    """
    opts = replace(options or TampOptions())
    deadline = time.monotonic() + opts.timeout
    session = TampSession(scene, semantics=semantics, domain_text=domain_text, domain_filename=domain_filename)
    return session.solve(
        goal=goal,
        problem_text=problem_text,
        goal_scene=goal_scene,
        start=start,
        start_state=start_state,
        options=opts,
        progress=progress,
        problem_filename=problem_filename,
        deadline=deadline,
    )


class TampSession:
    """What task-motion planning sets up once for one scene, semantics and domain: the
    checker (and its certifier's tables per scene state), the motion planners (one per
    set of motion options, OMPL set up once), the semantics and the parsed domain.

    :meth:`solve` plans one goal; it builds only that goal's problem, grounding and task
    planner, whose learned constraints hold for its whole loop.  A planner worker keeps
    one session per scene and domain across requests.  Not thread-safe: one per thread.
    """

    def __init__(
        self,
        scene: SceneModel,
        *,
        semantics: SemanticsPlugin | str | None = None,
        domain_text: str | None = None,
        domain_filename: str = "<domain>",
    ):
        self.scene = scene
        self.checker = Checker(scene)
        self.semantics = (
            semantics
            if (semantics is not None and not isinstance(semantics, str))
            else load_semantics(semantics, scene)
        )
        self.domain = parse_domain(domain_text if domain_text else self.semantics.domain_text(), domain_filename)
        self._planners: dict[tuple, MotionPlanner] = {}

    def motion_planner(self, opts: TampOptions) -> MotionPlanner:
        """The session's motion planner for these options (built on first use)."""
        key = (
            opts.planner,
            opts.resolution,
            opts.motion_timeout,
            opts.speed_scale,
            opts.sample_period,
            opts.deterministic,
        )
        mp = self._planners.get(key)
        if mp is None:
            mp = self._planners[key] = MotionPlanner(
                self.scene,
                self.checker,
                planner=opts.planner,
                resolution=opts.resolution,
                timeout=opts.motion_timeout,
                speed_scale=opts.speed_scale,
                sample_period=opts.sample_period,
                iterations=defaults.MOTION_ITERATIONS if opts.deterministic else None,
            )
        return mp

    def solve(
        self,
        *,
        goal: str | None = None,
        problem_text: str | None = None,
        goal_scene: SceneModel | None = None,
        start: Any = None,
        start_state: SceneState | None = None,
        options: TampOptions | None = None,
        progress: ProgressFn | None = None,
        problem_filename: str = "<problem>",
        deadline: float | None = None,
    ) -> TampResult:
        """Plan one goal (see :func:`plan_tamp`); ``deadline`` (``time.monotonic()``)
        defaults to now plus ``options.timeout``."""
        return _solve(
            self,
            goal,
            problem_text,
            goal_scene,
            start,
            start_state,
            options or TampOptions(),
            progress,
            problem_filename,
            deadline,
        )


def _solve(
    session: TampSession,
    goal: str | None,
    problem_text: str | None,
    goal_scene: SceneModel | None,
    start: Any,
    start_state: SceneState | None,
    opts: TampOptions,
    progress: ProgressFn | None,
    problem_filename: str,
    deadline: float | None,
) -> TampResult:
    """The task-motion loop of :meth:`TampSession.solve`."""
    t_start = time.perf_counter()
    deadline = time.monotonic() + opts.timeout if deadline is None else deadline
    stats = TampStats()
    emit = progress or (lambda kind, info: None)

    scene, checker, sem, dom = session.scene, session.checker, session.semantics, session.domain
    q0 = start_configuration(scene, start)
    state0 = scene.initial_state if start_state is None else start_state
    world0 = World(scene, checker, q0, state0)
    bad = checker.check(q0, state0)
    if not bad.ok:
        return TampResult(
            False, "invalid_request", f"the start configuration is invalid: {'; '.join(bad.violations)}", stats=stats
        )

    objects = sem.objects(world0)
    init = sem.initial_state(world0)
    gtext, gformula = _goal_text(sem, world0, dom, goal, problem_text, goal_scene, problem_filename)
    far = getattr(sem, "unreachable_in", lambda g: [])(gtext if gtext is not None else str(gformula))
    if far:
        return TampResult(
            False,
            "unreachable",
            f"the goal needs {', '.join(far)}, out of the robot's reach (no IK solution there)",
            stats=stats,
        )
    if gtext is not None:
        prob = make_problem(dom, objects, init, gtext)
    else:
        prob = ground(dom, objects, init, gformula, filename=problem_filename)

    smt = make_task_planner(prob, optimal=opts.optimal, max_horizon=opts.max_horizon)
    mp = session.motion_planner(opts)
    gripper = gripper_of(scene) if opts.gripper_motions else None
    refiner = _Refiner(scene, checker, sem, mp, opts, deadline, stats, emit, opts.seed, gripper)
    cache: dict[tuple[str, ...], _Prefix] = {(): _Prefix([], q0.copy(), state0)}
    learned: list[str] = []
    reasons: dict[str, int] = {}

    while True:
        if time.monotonic() > deadline:
            stats.total_time = time.perf_counter() - t_start
            return TampResult(
                False,
                "timeout",
                f"no plan within {opts.timeout:g} s "
                f"({stats.candidates} task plans tried, {stats.constraints} constraints learned)",
                learned=learned,
                stats=stats,
            )
        t0 = time.perf_counter()
        try:
            cand = smt.next_plan(deadline=deadline, on_horizon=lambda h: emit("horizon", {"horizon": h}))
        except TimeoutError:
            stats.task_time += time.perf_counter() - t0
            continue
        stats.task_time += time.perf_counter() - t0
        stats.horizon = smt.stats.horizon
        if cand is None:
            stats.total_time = time.perf_counter() - t_start
            if stats.constraints:
                top = ", ".join(f"{k} x{v}" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1]))
                why = f"{stats.constraints} constraints learned from the motion layer: {top}; last: {learned[-1]}"
            else:
                why = "by the task layer alone"
            return TampResult(
                False,
                "infeasible",
                (
                    f"no task plan of {opts.max_horizon} actions or fewer"
                    if isinstance(smt, SmtPlanner)
                    else "no task plan"
                )
                + f" can be refined into motion ({why})",
                learned=learned,
                stats=stats,
            )
        stats.candidates += 1
        texts = [a.text for a in cand.actions]
        emit("candidate", {"n": stats.candidates, "actions": texts})
        failed = False
        for i, act in enumerate(cand.actions):
            key = tuple(texts[: i + 1])
            if key in cache:
                stats.cache_hits += 1
                continue
            pre = cache[tuple(texts[:i])]
            done, error, reason = refiner.refine(act, pre)
            if done is None:
                if time.monotonic() > deadline:
                    break  # the outer loop reports the timeout
                # the symbolic situation the failure depends on (the whole state unless
                # the semantics know better, e.g. an unreachable fixed place)
                narrow = getattr(sem, "failure_context", None)
                context = narrow(act, cand.states[i], reason) if narrow else cand.states[i]
                smt.forbid(context, act)
                stats.constraints += 1
                where = "in any state" if not context else f"in state #{i} of candidate {stats.candidates}"
                note = f"not {act} {where}: {error}"
                reasons[reason] = reasons.get(reason, 0) + 1
                learned.append(note)
                emit("learned", {"constraint": note})
                failed = True
                break
            cache[key] = done
        if failed or time.monotonic() > deadline:
            continue
        final = cache[tuple(texts)]
        plan = Plan(list(final.ops))
        tc = time.perf_counter()
        # validity only (every interpolated state, full meshes); no clearance distances
        report = check_plan_with(checker, plan, start=q0, state=state0, resolution=opts.resolution, clearance="none")
        stats.check_time += time.perf_counter() - tc
        if not report.ok:
            # map the failing op back to its action and learn from it
            idx = report.op_index or 0
            n_actions = sum(1 for op in plan.ops[: idx + 1] if isinstance(op, Action))
            ai = max(0, n_actions - 1)
            smt.forbid(cand.states[ai], cand.actions[ai])
            stats.constraints += 1
            learned.append(
                f"not {cand.actions[ai]}: the assembled plan fails the check: {'; '.join(report.violations)}"
            )
            for k in [k for k in cache if len(k) > ai and k[: ai + 1] == tuple(texts[: ai + 1])]:
                del cache[k]
            continue
        # the plan returned is timed: the same waypoints in the plan file and the messages
        tc = time.perf_counter()
        plan = time_plan(
            scene,
            plan,
            checker,
            start_q=q0,
            start_state=state0,
            speed_scale=opts.speed_scale,
            max_step=opts.max_step,
        )
        stats.check_time += time.perf_counter() - tc
        trajectories = {i: op for i, op in enumerate(plan.ops) if isinstance(op, MotionPlan)}
        stats.total_time = time.perf_counter() - t_start
        s = plan.summary()
        return TampResult(
            True,
            "success",
            f"found a plan with {s.actions} actions, {s.motion_plans} motions and {s.waypoints} waypoints "
            # deterministic: the same bytes on any load, so no wall time in the text (it is in the stats)
            + ("" if opts.deterministic else f"in {stats.total_time:.2f} s ")
            + f"({stats.candidates} task plans tried, {stats.constraints} constraints learned)",
            plan=plan,
            trajectories=trajectories,
            task_plan=texts,
            learned=learned,
            stats=stats,
            start_q=q0,
        )
