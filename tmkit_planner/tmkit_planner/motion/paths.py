"""After a search: simplification of OMPL paths, the final re-check, the result, and timing."""

from __future__ import annotations

import time

import numpy as np
from ompl import geometric as og

from ..planfile import MotionPlan
from ..scene.state import SceneState
from ..trajectory import timing
from ..trajectory.timeplan import time_certified
from .results import MotionResult, PlanStats, path_length


class PathProcessing:
    """The path post-processing of :class:`~.planner.MotionPlanner` (a base class: it uses the planner's set-up)."""

    def _path_array(self, path: og.PathGeometric) -> np.ndarray:
        n = path.getStateCount()
        G = np.empty((n, self._k))
        for i in range(n):
            G[i] = self._group(path.getState(i))
        return G

    def _simplify(self, path: og.PathGeometric) -> list[np.ndarray]:
        """OMPL path simplification, most simplified first.

        1. ``reduceVertices`` (shortcuts between vertices, each checked by the
           motion validator) and ``collapseCloseVertices``;
        2. the path interpolated at ``shortcut_step`` and reduced again, which
           shortcuts from the middle of segments: much shorter paths (most of its
           checks are lines on an edge judged before: they take its answer).
        A lazy search's motion validator samples every shortcut (the re-check certifies
        the path); the certified search's certifies each.
        (OMPL's B-spline smoothing is not used: it adds many waypoints, and a
        timed motion stops at every waypoint.)
        """
        self._simplifying = True
        try:
            ps = og.PathSimplifier(self._si)
            for _ in range(3):
                if not ps.reduceVertices(path, 0, 0, 1.0):
                    break
            ps.collapseCloseVertices(path)
            reduced = self._path_array(path)
            n = int(path.length() / self.shortcut_step) + 1
            if n <= path.getStateCount():
                return [reduced]
            path.interpolate(n)
            for _ in range(4):
                if not ps.reduceVertices(path, 0, 0, 0.5):
                    break
            ps.collapseCloseVertices(path)
            return [self._path_array(path), reduced]
        finally:
            self._simplifying = False

    def _take_counts(self, stats: PlanStats) -> None:
        stats.state_checks += self._counts[0]
        stats.motion_checks += self._counts[1]
        stats.motion_states += self._counts[2]
        stats.motion_reused += self._counts[3]
        stats.sampled_motions += self._counts[4]
        stats.sampled_states += self._counts[5]
        self._counts[:] = [0, 0, 0, 0, 0, 0]

    def _success(self, W: np.ndarray, name: str, direct: bool, stats: PlanStats, t0: float) -> MotionResult:
        if direct:
            # the direct check is the re-check: same path, same resolution
            stats.recheck = 0.0
        else:
            t1 = time.perf_counter()
            ok, n_states, why = self._path_ok(W)
            stats.recheck += time.perf_counter() - t1
            stats.recheck_states += n_states
            if not ok:
                return self._fail("no_path", f"{name}'s path failed the re-check: {why}", name, stats, t0, None)
        G = W[:, self._qi]
        stats.total = time.perf_counter() - t0
        return MotionResult(
            True,
            None,
            f"{'direct connection' if direct else name}: {W.shape[0]} waypoints, length {path_length(G):.4g} rad",
            name,
            direct=direct,
            path=W,
            motion=MotionPlan(self.variables, G),
            q_goal=W[-1].copy(),
            path_length=path_length(G),
            stats=stats,
        )

    def time_parameterize(
        self,
        motion: MotionResult | MotionPlan,
        speed_scale: float | None = None,
        state: SceneState | None = None,
        q_base: np.ndarray | None = None,
        max_step: float | None = None,
        tolerance: float = timing.DEFAULT_TOLERANCE,
    ) -> MotionPlan:
        """``motion`` timed at its waypoints (a timed :class:`MotionPlan`) under the
        limits times the speed scale; every timed segment is checked for
        collisions along its interpolation in ``state`` with the joints the motion
        does not name at ``q_base`` (default: the scene's start).  ``max_step``:
        densify the polyline first (:func:`tmkit_planner.trajectory.timing.densify`)."""
        if isinstance(motion, MotionResult):
            motion.raise_if_failed()
            assert motion.motion is not None
            motion = motion.motion
        if tuple(motion.variables) != self.variables:
            idx = {v: i for i, v in enumerate(self.variables)}
            unknown = [v for v in motion.variables if v not in idx]
            if unknown:
                raise ValueError(f"motion variables not in the planning group: {', '.join(unknown)}")
            lim = self.limits.select([idx[v] for v in motion.variables])
        else:
            lim = self.limits
        lim = lim.scaled(self.speed_scale if speed_scale is None else speed_scale)
        base = self.scene.start_q if q_base is None else q_base
        if self.certifier is None:
            checker = self.checker

            def valid(j: int, q: np.ndarray) -> bool:
                states = self.scene.motion_states(motion.variables, q, base)
                return checker.check_path(states, state=state, resolution=self.resolution).ok

            return timing.time_motion(motion.geometry(), lim, tolerance=tolerance, valid=valid, max_step=max_step)
        return time_certified(motion.geometry(), lim, self.certifier, base, state, tolerance, max_step)
