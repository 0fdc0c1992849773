"""The motion planner: IK and OMPL in the planning group's joint space of one scene."""

from __future__ import annotations

import itertools
import math
import time
import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from .. import defaults
from ..checker.certify import MotionCertifier
from ..checker.core import Checker, bisection_order
from ..scene.errors import ConfigurationError
from ..scene.model import SceneModel
from ..scene.state import SceneState
from ..trajectory.limits import LimitError, joint_limits
from .ik import IKOptions, IKSolution, IKSolver, MotionPlanningError
from .ompl import DEFAULT_PLANNER, MotionValidator, check_timeout, planner_class, seed_ompl
from .paths import PathProcessing
from .results import MotionResult, PlanStats

#: Default sample period (s) of timed trajectories.
DEFAULT_SAMPLE_PERIOD = 0.02
#: Default spacing (rad) at which paths are subdivided for shortcutting.
DEFAULT_SHORTCUT_STEP = 0.5
#: OMPL's bounds (rad) of a continuous joint, about the query's start reduced to [-pi, pi]:
#: one and a half turns each way.
CONTINUOUS_WINDOW = 3.0 * math.pi
#: Distance (rad per joint) within which a point counts as lying on a certified edge
#: (:meth:`MotionPlanner._within_certified`): floating-point round-off of interpolation.
ON_EDGE = 1e-9
#: Joint step (rad) at which a lazy search samples its edges and shortcuts: the step of the
#: sampled first pass of the certifier's path check (the re-check then certifies the path).
SAMPLE_STEP = 0.05


class _Edges:
    """Straight edges in joint space, kept in arrays that grow; which of them a line lies on."""

    def __init__(self, k: int):
        self._A = np.empty((16, k))  # starts
        self._D = np.empty((16, k))  # end - start
        self._dd = np.empty(16)  # |end - start|^2
        self.n = 0

    def clear(self) -> None:
        self.n = 0

    def add(self, a: np.ndarray, b: np.ndarray) -> None:
        n = self.n
        if n == self._dd.shape[0]:
            self._A = np.concatenate([self._A, np.empty_like(self._A)])
            self._D = np.concatenate([self._D, np.empty_like(self._D)])
            self._dd = np.concatenate([self._dd, np.empty_like(self._dd)])
        self._A[n] = a
        d = self._D[n] = b - a
        self._dd[n] = float(d @ d)
        self.n = n + 1

    def covers(self, a: np.ndarray, b: np.ndarray, tol: float) -> bool:
        """Whether ``a`` and ``b`` both lie on one edge (within ``tol`` per coordinate)."""
        n = self.n
        if n == 0:
            return False
        A, D, dd = self._A[:n], self._D[:n], self._dd[:n]
        ok = dd > 0.0
        den = np.where(ok, dd, 1.0)
        for q in (a, b):
            R = q - A
            t = (R * D).sum(axis=1) / den
            ok &= (t >= -1e-12) & (t <= 1.0 + 1e-12) & (np.abs(R - t[:, None] * D).max(axis=1) <= tol)
            if not ok.any():
                return False
        return True


class MotionPlanner(PathProcessing):
    """IK and OMPL planning for the planning group of one scene.

    Build once and query many times; not thread-safe (use one per thread).

    ``checker``: the :class:`Checker` to use (default: a new one).
    ``planner``: default OMPL planner name.  ``resolution``: maximum joint
    step between checked states (rad or m).  ``timeout``: default planning
    time limit (s).  ``simplify``: run OMPL's path simplifier (see
    :meth:`_simplify`; ``shortcut_step`` in rad).  ``try_direct``: try the straight line first.
    ``acceleration``/``jerk``: limits for timing (scalar or per group joint;
    default :data:`timing.DEFAULT_ACCELERATION`/``DEFAULT_JERK``);
    ``speed_scale`` in (0, 1]; ``sample_period`` (s) of timed trajectories.
    ``ik_options``: see :class:`IKOptions`.  ``ompl_log_level``: OMPL's
    (process-global) log level, warnings and errors by default.  ``certified``:
    judge motions with :class:`~tmkit_planner.checker.MotionCertifier` (default);
    False samples them every ``resolution`` instead (a benchmark baseline; also what
    happens for models the certifier cannot bound).  ``lazy`` (certified planning): the
    search and the simplifier sample motions every :data:`SAMPLE_STEP` rad and only the
    path found is certified (the re-check); a refused path is recertified from the search's
    own edges, else planned again with every edge certified (False: that search only).  ``iterations``: deterministic
    mode: each OMPL query stops after this many planner iterations instead of at its
    time limit (which remains a hard stop, reported as ``timeout``), and IK is bounded
    by its attempts only, so that results do not depend on the machine's load.
    """

    def __init__(
        self,
        scene: SceneModel,
        checker: Checker | None = None,
        *,
        planner: str = DEFAULT_PLANNER,
        resolution: float = defaults.CHECK_RESOLUTION,
        timeout: float = 1.0,
        simplify: bool = True,
        shortcut_step: float = DEFAULT_SHORTCUT_STEP,
        try_direct: bool = True,
        acceleration: float | Sequence[float] | None = None,
        jerk: float | Sequence[float] | None = None,
        speed_scale: float = 1.0,
        sample_period: float = DEFAULT_SAMPLE_PERIOD,
        ik_options: IKOptions | None = None,
        ompl_log_level: Any = ou.LOG_WARN,
        certified: bool = True,
        lazy: bool = True,
        iterations: int | None = None,
    ):
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError(f"resolution must be a positive number, got {resolution!r}")
        check_timeout(timeout)
        if not (sample_period > 0 and math.isfinite(sample_period)):
            raise ValueError(f"sample_period must be positive, got {sample_period!r}")
        planner_class(planner)
        self.scene = scene
        self.checker = checker if checker is not None else Checker(scene)
        if self.checker.scene is not scene:
            raise ValueError("the checker belongs to another scene model")
        self.planner_name = planner
        self.resolution = float(resolution)
        self.timeout = float(timeout)
        self.simplify = simplify
        if not (shortcut_step > 0 and math.isfinite(shortcut_step)):
            raise ValueError(f"shortcut_step must be positive, got {shortcut_step!r}")
        self.shortcut_step = float(shortcut_step)
        self.try_direct = try_direct
        self.sample_period = float(sample_period)
        # the one judge of a motion (None: a model it cannot bound; sampled at the resolution)
        self.certifier = MotionCertifier.for_checker(self.checker) if certified else None
        self.lazy = bool(lazy)
        if iterations is not None and iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {iterations!r}")
        self.iterations = iterations
        if ik_options is None and iterations is not None:
            ik_options = IKOptions(timeout=None)  # attempts bound the work
        self.ik = IKSolver(scene, self.checker, options=ik_options)
        self.variables: tuple[str, ...] = tuple(scene.group)
        gj = scene.group_joints
        self._qi, self._lo, self._hi = gj.q, gj.lower, gj.upper
        self._k = len(self._qi)
        self._range = range(self._k)
        self._mimic_from_group = gj.mimic_from_group

        # timing limits (group joints): the one source of joint limits
        try:
            self.limits = joint_limits(
                scene,
                self.variables,
                None if acceleration is None else np.asarray(acceleration, dtype=np.float64),
                None if jerk is None else np.asarray(jerk, dtype=np.float64),
            )
        except LimitError as e:
            raise ValueError(str(e)) from None
        self.speed_scale = float(speed_scale)
        self.limits.scaled(self.speed_scale)  # validates

        ou.setLogLevel(ompl_log_level)
        # OMPL: the state space, space information and setup, built once.  A continuous
        # joint is an unbounded real, not SO2: the motion that runs is the straight way in
        # angle, and OMPL's straight lines must be those.  OMPL searches it within
        # CONTINUOUS_WINDOW of zero, each query shifted by whole turns so that its start
        # lies in [-pi, pi] (the pose does not change; _group adds the turns back).
        self._cont = gj.continuous
        self._shift = np.zeros(self._k)
        space = ob.RealVectorStateSpace(self._k)
        bounds = ob.RealVectorBounds(self._k)
        for i in range(self._k):
            lo, hi = (-CONTINUOUS_WINDOW, CONTINUOUS_WINDOW) if self._cont[i] else (self._lo[i], self._hi[i])
            bounds.setLow(i, float(lo))
            bounds.setHigh(i, float(hi))
            space.setDimensionName(i, self.variables[i])
        space.setBounds(bounds)
        self._space = space
        self._ss = og.SimpleSetup(space)
        self._si = self._ss.getSpaceInformation()
        # per-query scratch used by the callbacks
        self._base = scene.start_q.copy()
        self._qbuf = scene.start_q.copy()
        # state checks, motion checks, motion states (certified motions), motions answered from
        # the memo, motions sampled and their states
        self._counts = [0, 0, 0, 0, 0, 0]
        self._lazy = False  # set for a lazy search
        self._lazy_raw: og.PathGeometric | None = None  # the lazy search's raw path (for _recertify)
        self._simplifying = False  # set by the simplifier (its shortcuts may lie on edges judged)
        # the query's judged motions, both ways: (end, end) -> valid.  OMPL's simplifier asks
        # about the same edges again and again (about two thirds of its checks on the bundled
        # benchmark); one query has one scene state and one base, so an answer stands for it
        self._memo: dict[bytes, bool] = {}
        self._edges = _Edges(self._k)  # the query's certified edges
        self._ss.setStateValidityChecker(self._make_state_validity())
        me = weakref.proxy(self)
        self._mv = MotionValidator(self._si, lambda s1, s2: me._motion_valid(s1, s2))
        self._si.setMotionValidator(self._mv)
        # OMPL's own interpolation (path simplification) at no more than the
        # resolution: an L2 step <= resolution keeps every joint step <= resolution
        self._si.setStateValidityCheckingResolution(self.resolution / space.getMaximumExtent())
        self._si.setup()  # before any seeded query: setup draws random numbers once
        self._start = space.allocState()
        self._goal = space.allocState()

    # ------------------------------------------------------------------ callbacks

    def _make_state_validity(self):
        k = self._k
        qi = self._qi
        qbuf = self._qbuf
        counts = self._counts
        checker = self.checker
        scene = self.scene
        mimic = self._mimic_from_group
        gbuf = np.empty(k)

        def valid(s: ob.State) -> bool:
            counts[0] += 1
            for i in range(k):
                gbuf[i] = s[i]
            qbuf[qi] = gbuf
            if mimic:
                scene.apply_mimics(qbuf)
            return checker.is_valid(qbuf)

        return valid

    def _group(self, s: ob.State) -> np.ndarray:
        """The group values of an OMPL state (the query's whole turns of continuous joints added back)."""
        return np.array(list(map(s.__getitem__, self._range))) + self._shift

    def _motion_valid(self, s1: ob.State, s2: ob.State) -> bool:
        counts = self._counts
        counts[1] += 1
        return self._edge_valid(self._group(s1), self._group(s2))

    def _edge_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """The motion validator's answer for the line between group values ``a`` and ``b``:
        from the query's memo, or judged (and remembered)."""
        counts = self._counts
        ab, ba = a.tobytes(), b.tobytes()
        known = self._memo.get(ab + ba)
        if known is None and self._simplifying and self._within_certified(a, b):
            known = True
        if known is not None:
            counts[3] += 1
            return known
        ok = self._judge_motion(a, b)
        self._memo[ab + ba] = self._memo[ba + ab] = ok
        if ok and self.certifier is not None:
            self._edges.add(a, b)
        return ok

    def _sample(self, a: np.ndarray, b: np.ndarray) -> bool:
        """A motion judged by its states every :data:`SAMPLE_STEP` rad (counted)."""
        ok, steps = self._sampled_line(a, b, SAMPLE_STEP)
        self._counts[4] += 1
        self._counts[5] += steps
        return ok

    def _within_certified(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the line from ``a`` to ``b`` lies on an edge certified in this search (a
        lazy search: accepted).

        Every configuration of such a line is one of the certified edge's, so it is
        collision-free as well (the simplifier's shortcuts between points it interpolated
        on one edge are most of its checks).  On the line means within
        :data:`ON_EDGE` rad of it per joint: a body point moves by far less than the
        certifier's margin above its floor.  (The sampled fallback has no such
        guarantee between its samples, so it judges every motion.)"""
        return self._edges.covers(a, b, ON_EDGE)

    def _judge_motion(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the straight line between group values ``a`` and ``b`` is valid (certified,
        or sampled at the resolution for models the certifier cannot bound)."""
        counts = self._counts
        if self.certifier is not None and self._lazy:
            return self._sample(a, b)  # a lazy search: the path it finds is certified after
        if self.certifier is not None:
            qa = self._base.copy()
            qa[self._qi] = a
            qb = self._base.copy()
            qb[self._qi] = b
            if self._mimic_from_group:
                self.scene.apply_mimics(qa)
                self.scene.apply_mimics(qb)
            counts[2] += 1
            return self.certifier.segment_valid(qa, qb)
        ok, steps = self._sampled_line(a, b, self.resolution)
        counts[2] += steps
        return ok

    def _sampled_line(self, a: np.ndarray, b: np.ndarray, step: float) -> tuple[bool, int]:
        """Whether the states every ``step`` (rad per joint) on the line from group values
        ``a`` to ``b`` are valid, ``b`` included (``a`` is); (ok, states)."""
        d = float(np.max(np.abs(b - a)))
        steps = max(1, int(math.ceil(d / step - 1e-12)))
        ts = np.arange(1, steps + 1, dtype=np.float64) / steps
        seg = np.repeat(self._base[None, :], steps, axis=0)
        seg[:, self._qi] = a[None, :] + ts[:, None] * (b - a)[None, :]
        seg[-1, self._qi] = b
        if self._mimic_from_group:
            self.scene.apply_mimics(seg)
        # one batch: the bounding-volume filter passes most states at once, the
        # rest get the full-mesh check in bisection order (a collision in the
        # middle of the motion is found early)
        return self.checker.all_valid(seg, order=bisection_order(steps)), steps

    # ------------------------------------------------------------------ helpers

    def _solve(self, timeout: float) -> tuple[Any, float]:
        """Run OMPL: until ``timeout`` s, or (deterministic) for ``iterations`` iterations
        with the timeout as a hard stop; (status, the hard stop's ``time.monotonic()``)."""
        hard = time.monotonic() + timeout
        if self.iterations is None:
            # OMPL's solve(seconds) watches a limit of 1 s or more from a thread of its own,
            # started and joined on every query (on a busy machine the join waits for that
            # thread to be scheduled: milliseconds); the clock is read in the loop instead
            return self._ss.solve(ob.timedPlannerTerminationCondition(timeout)), hard
        count = [0]
        limit = self.iterations

        def stop() -> bool:
            count[0] += 1
            return count[0] > limit or time.monotonic() > hard

        return self._ss.solve(ob.PlannerTerminationCondition(stop)), hard

    def _why_no_path(self, st: str, name: str, timeout: float, hard: float) -> tuple[str, str]:
        """(reason, message) of a search that found no exact path."""
        if self.iterations is not None and time.monotonic() <= hard:
            return "no_path", f"{name} found no path in {self.iterations} iterations (OMPL status: {st})"
        if "timeout" in st.lower() or "approximate" in st.lower():
            return "timeout", f"{name} found no path within {timeout:g} s (OMPL status: {st}); raise the timeout"
        return "no_path", f"{name} found no path (OMPL status: {st})"

    def line_ok(self, W: np.ndarray, state: SceneState) -> tuple[bool, str]:
        """Whether the straight lines joining the full configurations ``W`` are valid in
        ``state`` (certified, as every path this planner returns); (ok, what failed and where)."""
        self.checker.set_state(state)
        ok, _, where = self._path_ok(np.asarray(W, dtype=np.float64))
        return ok, where

    def _line_valid(self, qa: np.ndarray, qb: np.ndarray) -> tuple[bool, int]:
        """Whether the straight line between full configurations ``qa`` and ``qb`` is valid,
        judged as :meth:`_path_ok` judges the path of these two (the certifier's segment
        check: its sampled pass, then its certification; no report of what failed, which
        the straight line does not need); (ok, configurations evaluated, at least 1)."""
        if self.certifier is not None:
            return self.certifier.segment_valid(qa, qb), 1
        ok, n, _ = self._path_ok(np.stack([qa, qb]))
        return ok, n

    def _path_ok(self, W: np.ndarray) -> tuple[bool, int, str]:
        """Judge full configurations ``W`` joined by straight lines: certified (the
        sampled fallback at the resolution for models the certifier cannot bound);
        (ok, configurations evaluated, what failed and where)."""
        if self.certifier is not None:
            c = self.certifier.path_valid(W)
            return c.ok, c.evaluations, "" if c.ok else c.message
        mc = self.checker.check_path(W, resolution=self.resolution)
        where = "" if mc.ok else f"waypoint {mc.waypoint_index} + {mc.parameter:.3g}: {'; '.join(mc.violations)}"
        return mc.ok, mc.states_checked, where

    def full(self, group_values: Sequence[float], base: np.ndarray) -> np.ndarray:
        """The full configuration with the group joints set (mimics follow)."""
        return self.scene.q_from_group(group_values, base=base)

    def _endpoint(self, q: np.ndarray, what: str, stats: PlanStats) -> tuple[str, tuple[str, str] | None] | None:
        """None when valid, else (message, pair)."""
        stats.endpoint_checks += 1
        if self.checker.is_valid(q):  # the fast boolean check; the full one names what is wrong
            return None
        sc = self.checker.check(q)
        if sc.ok:
            return None
        pairs = self.checker.collisions(q)
        pair = tuple(pairs[0]) if pairs else None
        return f"{what} configuration is invalid: {'; '.join(sc.violations)}", pair  # type: ignore[return-value]

    def _fail(self, reason: str, message: str, planner: str, stats: PlanStats, t0: float, pair=None) -> MotionResult:
        stats.total = time.perf_counter() - t0
        return MotionResult(False, reason, message, planner, pair=pair, stats=stats)

    # ------------------------------------------------------------------ queries

    def plan_to_configuration(
        self,
        q_start: np.ndarray,
        q_goal: np.ndarray,
        state: SceneState | None = None,
        timeout: float | None = None,
        seed: int = 0,
        planner: str | None = None,
    ) -> MotionResult:
        """Plan from ``q_start`` to ``q_goal`` (full configurations) in ``state``
        (default: the scene's initial state).

        Only the planning group moves: the other joints of ``q_goal`` must
        equal those of ``q_start`` (:class:`ConfigurationError` otherwise).  ``timeout`` (s)
        defaults to the planner's; ``seed`` makes the result reproducible; ``planner`` names an OMPL planner
        (:class:`UnknownPlannerError` lists the known ones).
        """
        return self._plan(q_start, q_goal, state, timeout, seed, planner, PlanStats(), time.perf_counter())

    def _plan(
        self,
        q_start: np.ndarray,
        q_goal: np.ndarray,
        state: SceneState | None,
        timeout: float | None,
        seed: int,
        planner: str | None,
        stats: PlanStats,
        t0: float,
        check_start: bool = True,
    ) -> MotionResult:
        scene = self.scene
        name = self.planner_name if planner is None else planner
        cls = planner_class(name)
        timeout = self.timeout if timeout is None else float(timeout)
        check_timeout(timeout)
        qs = scene.check_q(q_start).astype(np.float64, copy=True)
        qg = scene.check_q(q_goal).astype(np.float64, copy=True)
        others = np.ones(scene.nq, dtype=bool)
        others[self._qi] = False
        if self._mimic_from_group:
            for m in scene.mimics:
                others[m.index] = False
        diff = np.flatnonzero(others & (np.abs(qs - qg) > 1e-9))
        if diff.size:
            names = ", ".join(scene.joint_names[i] for i in diff)
            raise ConfigurationError(
                f"goal differs from the start in joints outside the planning group ({names}); "
                f"only {', '.join(self.variables)} move"
            )
        self.checker.set_state(scene.initial_state if state is None else state)

        if check_start:
            bad = self._endpoint(qs, "start", stats)
            if bad is not None:
                return self._fail("start_invalid", bad[0], name, stats, t0, bad[1])
        bad = self._endpoint(qg, "goal", stats)
        if bad is not None:
            return self._fail("goal_invalid", bad[0], name, stats, t0, bad[1])

        # 1. the straight line
        if self.try_direct:
            t1 = time.perf_counter()
            ok, n_states = self._line_valid(qs, qg)
            stats.direct = time.perf_counter() - t1
            stats.direct_states = n_states
            if ok:
                return self._success(np.stack([qs, qg]), "direct", True, stats, t0)

        # 2. OMPL
        self._base[:] = qs
        self._qbuf[:] = qs
        gs, gg = qs[self._qi], qg[self._qi]
        self._shift[:] = np.where(self._cont, 2.0 * math.pi * np.round(gs / (2.0 * math.pi)), 0.0)
        far = np.flatnonzero(self._cont & (np.abs(gg - self._shift) > CONTINUOUS_WINDOW))
        if far.size:
            j = int(far[0])
            return self._fail(
                "no_path",
                f"continuous joint {self.variables[j]}: the goal is {abs(gg[j] - gs[j]) / (2 * math.pi):.3g} turns "
                f"from the start and the straight line is blocked; the search covers +-{CONTINUOUS_WINDOW:.4g} rad",
                name,
                stats,
                t0,
            )
        for i in range(self._k):
            self._start[i] = float(gs[i] - self._shift[i])
            self._goal[i] = float(gg[i] - self._shift[i])
        t_search = time.perf_counter()
        if self.lazy and self.certifier is not None:
            res = self._search(cls, name, qs, gs, gg, timeout, seed, stats, t0, lazy=True)
            if res is not None and (res.ok or res.reason not in ("timeout", "no_path")):
                return res
            # the lazy path was refused (or none was found): the lazy search's own path with its
            # edges certified, simplified as the certified search does; else the search again,
            # every edge certified
            stats.lazy_refused += 1
            if res is None:
                res = self._recertify(name, qs, gs, gg, stats, t0)
                if res is not None and res.ok:
                    stats.lazy_recertified += 1
                    return res
            left = timeout - (time.perf_counter() - t_search)
            if left <= 0:
                if res is None:
                    return self._fail(
                        "timeout", f"{name} found no certified path within {timeout:g} s", name, stats, t0
                    )
                return res
            timeout = left
        res = self._search(cls, name, qs, gs, gg, timeout, seed, stats, t0, lazy=False)
        assert res is not None
        return res

    def _search(
        self,
        cls: type,
        name: str,
        qs: np.ndarray,
        gs: np.ndarray,
        gg: np.ndarray,
        timeout: float,
        seed: int,
        stats: PlanStats,
        t0: float,
        lazy: bool,
    ) -> MotionResult | None:
        """One OMPL search from the start to the goal states set, its simplification and the
        re-check of its candidates.  ``lazy``: the motion validator samples every edge and
        only the most simplified candidate is re-checked (certified); None when that fails."""
        ss = self._ss
        self._counts[:] = [0, 0, 0, 0, 0, 0]
        self._memo.clear()
        self._edges.clear()
        self._lazy = lazy
        self._lazy_raw = None
        if self.try_direct:  # the straight line failed: neither OMPL nor the simplifier tries it again
            a, b = self._group(self._start).tobytes(), self._group(self._goal).tobytes()
            self._memo[a + b] = self._memo[b + a] = False
        try:
            ss.clear()
            seed_ompl(seed)
            p = cls(self._si)
            ss.setPlanner(p)
            # a goal reached within the resolution (L2, so every joint too) is joined
            # to the exact goal by one step that checks only the (valid) goal
            ss.setStartAndGoalStates(self._start, self._goal, self.resolution)
            t1 = time.perf_counter()
            status, hard = self._solve(timeout)
            stats.ompl += time.perf_counter() - t1
            exact = ss.haveExactSolutionPath()
            if not exact:
                self._take_counts(stats)
                return self._fail(*self._why_no_path(str(status), name, timeout, hard), name, stats, t0)
            path = ss.getSolutionPath()
            stats.waypoints_raw = path.getStateCount()
            if lazy:
                self._lazy_raw = og.PathGeometric(path)  # a copy: the simplifier changes the path
            candidates = [self._path_array(path)]
            if self.simplify:
                t1 = time.perf_counter()
                candidates = self._simplify(path) + candidates
                stats.simplify += time.perf_counter() - t1
            self._take_counts(stats)
        finally:
            self._lazy = False
        res = self._first_certified(candidates[:1] if lazy else candidates, name, qs, gs, gg, stats, t0)
        return None if lazy and (res is None or not res.ok) else res

    def _recertify(
        self, name: str, qs: np.ndarray, gs: np.ndarray, gg: np.ndarray, stats: PlanStats, t0: float
    ) -> MotionResult | None:
        """After a refused lazy path: the lazy search's raw path, each edge certified, then
        simplified and re-checked as the certified search does (the certified search's
        candidates, from this path); None when one of its edges is refused."""
        path, self._lazy_raw = self._lazy_raw, None
        if path is None:
            return None
        self._counts[:] = [0, 0, 0, 0, 0, 0]
        self._memo.clear()
        self._edges.clear()
        if self.try_direct:
            a, b = self._group(self._start).tobytes(), self._group(self._goal).tobytes()
            self._memo[a + b] = self._memo[b + a] = False
        G = self._path_array(path)
        if not all(self._edge_valid(a, b) for a, b in itertools.pairwise(G)):
            self._take_counts(stats)
            return None
        candidates = [G]
        if self.simplify:
            t1 = time.perf_counter()
            candidates = self._simplify(path) + candidates
            stats.simplify += time.perf_counter() - t1
        self._take_counts(stats)
        res = self._first_certified(candidates, name, qs, gs, gg, stats, t0)
        return res if res is not None and res.ok else None

    def _first_certified(
        self,
        candidates: list[np.ndarray],
        name: str,
        qs: np.ndarray,
        gs: np.ndarray,
        gg: np.ndarray,
        stats: PlanStats,
        t0: float,
    ) -> MotionResult | None:
        """The first of the candidate paths (group values) that passes the re-check, as a
        result; the last refusal when none does (None: no candidates)."""
        scene = self.scene
        last: MotionResult | None = None
        for G in candidates:
            # the ends are the query's, exactly
            if float(np.max(np.abs(G[0] - gs))) > 1e-6 or float(np.linalg.norm(G[-1] - gg)) > self.resolution + 1e-9:
                return self._fail(
                    "no_path", f"{name} returned a path that does not join start and goal", name, stats, t0
                )
            G[0] = gs
            if float(np.max(np.abs(G[-1] - gg))) <= 1e-9:
                G[-1] = gg
            else:
                G = np.vstack([G, gg[None, :]])
            keep = np.ones(G.shape[0], dtype=bool)
            keep[1:] = np.any(np.diff(G, axis=0) != 0.0, axis=1)
            keep[-1] = True
            G = G[keep]
            if G.shape[0] == 1:
                G = np.vstack([G, G])
            W = np.repeat(qs[None, :], G.shape[0], axis=0)
            W[:, self._qi] = G
            if self._mimic_from_group:
                scene.apply_mimics(W)
            last = self._success(W, name, False, stats, t0)
            if last.ok:
                return last
            stats.recheck_failures += 1
        return last

    def solve_ik(
        self,
        pose: pin.SE3 | Sequence[pin.SE3],
        q_seed: np.ndarray,
        state: SceneState | None = None,
        seed: int = 0,
        frame: str | None = None,
    ) -> IKSolution:
        """A collision-free IK solution near ``q_seed`` in ``state`` (default:
        the scene's initial state); see :meth:`IKSolver.solve`."""
        self.checker.set_state(self.scene.initial_state if state is None else state)
        return self.ik.solve(pose, q_seed, seed=seed, frame=frame)

    def plan_to_pose(
        self,
        q_start: np.ndarray,
        pose: pin.SE3 | Sequence[pin.SE3],
        state: SceneState | None = None,
        timeout: float | None = None,
        seed: int = 0,
        planner: str | None = None,
        frame: str | None = None,
        goal_candidates: int = 3,
    ) -> MotionResult:
        """Plan from ``q_start`` to a configuration placing ``frame`` (default:
        the end effector) at ``pose`` (or at one of several alternative poses).

        IK first (seeded from ``q_start``, so the goal stays near it), then
        :meth:`plan_to_configuration`; when that finds no path, up to
        ``goal_candidates`` other IK solutions are tried within the overall
        ``timeout``.  Failures: ``start_invalid``, ``unreachable_pose``,
        ``goal_invalid`` (every IK solution collides), ``timeout``, ``no_path``.
        """
        t0 = time.perf_counter()
        stats = PlanStats()
        name = self.planner_name if planner is None else planner
        planner_class(name)
        timeout = self.timeout if timeout is None else float(timeout)
        check_timeout(timeout)
        qs = self.scene.check_q(q_start).astype(np.float64, copy=True)
        self.checker.set_state(self.scene.initial_state if state is None else state)
        bad = self._endpoint(qs, "start", stats)
        if bad is not None:
            return self._fail("start_invalid", bad[0], name, stats, t0, bad[1])
        deadline = t0 + timeout
        tried: list[np.ndarray] = []
        last: MotionResult | None = None
        det = self.iterations is not None  # deterministic: the deadline is a hard stop, not a branch
        for round_ in range(2 if goal_candidates > 1 else 1):
            if round_ and time.perf_counter() >= deadline:
                if det:
                    return self._fail("timeout", f"no path within {timeout:g} s", name, stats, t0)
                break
            t1 = time.perf_counter()
            try:
                # the nearest solution first; more only when planning to it fails
                sols = self.ik.solve_many(
                    pose, qs, seed=seed + round_, frame=frame, count=1 if round_ == 0 else goal_candidates
                )
            except MotionPlanningError as e:
                stats.ik += time.perf_counter() - t1
                if last is not None:
                    break
                return self._fail(e.reason, e.message, name, stats, t0, e.pair)
            stats.ik += time.perf_counter() - t1
            stats.ik_checks += sols[0].checker_calls
            stats.ik_attempts += max(s.attempts for s in sols)
            for sol in sols:
                if any(float(np.max(np.abs(sol.q - q))) <= 1e-3 for q in tried):
                    continue
                remaining = deadline - time.perf_counter()
                if remaining <= 0 and last is not None:
                    if det:
                        return self._fail("timeout", f"no path within {timeout:g} s", name, stats, t0)
                    break
                tried.append(sol.q)
                res = self._plan(qs, sol.q, state, max(remaining, 1e-3), seed, name, stats, t0, check_start=False)
                if res.ok or res.reason not in ("timeout", "no_path"):
                    return res
                last = res
        assert last is not None
        return last
