"""Inverse kinematics of end-effector poses with Pinocchio (ROS-free).

:class:`IKSolver` solves ``frame pose == target`` for the planning group's
joints of a :class:`~tmkit_planner.scene.SceneModel` by damped least squares
on the SE(3) error ``log6(oMf^-1 * target)`` (frame Jacobian in the LOCAL
frame, ``Jlog6`` for the exact error derivative), clamping every iterate to
the joint limits.  The first attempt starts from a seed configuration (the
current one, so that solutions stay near it); further attempts start from
random configurations drawn with a seeded generator, so results are
reproducible.  A solution is returned only when it is within the tolerances
*and* collision-free in the given :class:`~tmkit_planner.scene.SceneState`
(objects the robot holds included), as judged by the scene's
:class:`~tmkit_planner.checker.Checker`.

Failures raise :class:`MotionPlanningError` with ``reason``
``"unreachable_pose"`` (no attempt converged) or ``"goal_invalid"`` (the pose is
reachable but every solution found collides; the message names the pair).

Joints outside the planning group (fingers) keep their seed values.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..checker.core import Checker
from ..scene.joints import nearest_turn
from ..scene.model import SceneModel
from ..scene.state import SceneState

__all__ = [
    "FAILURE_REASONS",
    "IKOptions",
    "IKSolution",
    "IKSolver",
    "MotionPlanningError",
    "format_pose",
]

#: The ``reason`` values of :class:`MotionPlanningError`.
FAILURE_REASONS = ("unreachable_pose", "start_invalid", "goal_invalid", "timeout", "no_path")


class MotionPlanningError(RuntimeError):
    """IK or motion planning failed.

    ``reason`` is one of :data:`FAILURE_REASONS`:

    * ``unreachable_pose`` -- no IK solution within tolerance for the pose;
    * ``start_invalid`` -- the start configuration is outside the joint
      limits or in collision (``pair`` names the colliding pair);
    * ``goal_invalid`` -- the goal configuration (or every IK solution of a
      goal pose) is outside the limits or in collision (``pair``);
    * ``timeout`` -- the planner found no path within the time limit;
    * ``no_path`` -- the planner gave up, or a planned path failed the final
      re-check (never returned as a path).

    ``message`` says what failed in terms a user can act on.
    """

    def __init__(self, reason: str, message: str, pair: tuple[str, str] | None = None):
        if reason not in FAILURE_REASONS:
            raise ValueError(f"unknown failure reason {reason!r}; expected one of {', '.join(FAILURE_REASONS)}")
        self.reason = reason
        self.message = message
        self.pair = pair
        super().__init__(f"{reason}: {message}")


def format_pose(pose: pin.SE3) -> str:
    """``xyz (x, y, z) rpy (r, p, y)`` of a pose, for messages."""
    p = pose.translation
    r = pin.rpy.matrixToRpy(pose.rotation)
    return f"xyz ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) rpy ({r[0]:.4f}, {r[1]:.4f}, {r[2]:.4f})"


@dataclass(frozen=True)
class IKOptions:
    """Tuning of :class:`IKSolver`.

    Tolerances are on the translation error (m) and the rotation angle of the
    orientation error (rad).  ``attempts`` bounds the number of starts (the
    seed plus random restarts); ``timeout`` (s, None: no limit) bounds the
    total time of one :meth:`IKSolver.solve`.
    """

    position_tolerance: float = 1e-5
    orientation_tolerance: float = 1e-5
    max_iterations: int = 150
    damping: float = 1e-6
    max_step: float = 0.4
    attempts: int = 40
    timeout: float | None = 1.0
    stall_iterations: int = 12
    hopeless_residual: float = 0.05
    hopeless_after: int = 12

    def __post_init__(self) -> None:
        for name in ("position_tolerance", "orientation_tolerance", "max_step"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"IKOptions.{name} must be positive, got {v!r}")
        if self.damping < 0:
            raise ValueError(f"IKOptions.damping must be >= 0, got {self.damping!r}")
        if self.max_iterations < 1 or self.attempts < 1 or self.stall_iterations < 1:
            raise ValueError("IKOptions.max_iterations, attempts and stall_iterations must be >= 1")
        if self.timeout is not None and not self.timeout > 0:
            raise ValueError(f"IKOptions.timeout must be positive or None, got {self.timeout!r}")


@dataclass
class IKSolution:
    """A collision-free IK solution.

    ``q`` is the full configuration (non-group joints from the seed);
    ``position_error`` (m) and ``orientation_error`` (rad) are the residuals;
    ``attempts`` counts the starts used (1: converged from the seed) and
    ``checker_calls`` the validity checks spent.
    """

    q: np.ndarray
    position_error: float
    orientation_error: float
    iterations: int
    attempts: int
    checker_calls: int
    target_index: int = 0
    elapsed: float = 0.0


class IKSolver:
    """Damped-least-squares IK on the planning group of a scene.

    Build once per scene (and thread) and call :meth:`solve` many times.
    ``checker`` defaults to a new :class:`Checker` of ``scene``; ``frame``
    defaults to the scene's end effector.
    """

    def __init__(
        self,
        scene: SceneModel,
        checker: Checker | None = None,
        frame: str | None = None,
        options: IKOptions | None = None,
    ):
        self.scene = scene
        self.checker = checker if checker is not None else Checker(scene)
        if self.checker.scene is not scene:
            raise ValueError("the checker belongs to another scene model")
        self.model = scene.model
        self.data = scene.model.createData()
        self.options = options if options is not None else IKOptions()
        self.frame = scene.end_effector if frame is None else frame
        self._fid = scene.robot_frame_id(self.frame)
        gj = scene.group_joints
        self._qidx, self._vidx, self._lo, self._hi = gj.q, gj.v, gj.lower, gj.upper
        self._mimic_from_group = gj.mimic_from_group
        # continuous joints: random starts within half a turn of the seed, solutions moved
        # by whole turns to the seed's nearest (the motion to them takes the shortest way)
        self._cont = gj.continuous
        self._slo, self._shi = gj.sample_lower, gj.sample_upper

    # ------------------------------------------------------------------ pose

    def frame_pose(self, q: np.ndarray, frame: str | None = None) -> pin.SE3:
        """World pose of a robot frame (default: the IK frame) at ``q``."""
        fid = self._fid if frame is None else self.scene.robot_frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self.scene.check_q(q))
        return pin.updateFramePlacement(self.model, self.data, fid).copy()

    # ------------------------------------------------------------------ one start

    def _descend(self, q: np.ndarray, target: pin.SE3, fid: int) -> tuple[np.ndarray, float, float, int]:
        """Damped least squares from ``q`` (modified in place); returns (q, pos err, rot err, iterations)."""
        o = self.options
        model, data = self.model, self.data
        qi, vi, lo, hi = self._qidx, self._vidx, self._lo, self._hi
        eye6 = np.eye(6)
        best = math.inf
        since_best = 0
        pe = re = math.inf
        it = 0
        for it in range(1, o.max_iterations + 1):
            pin.computeJointJacobians(model, data, q)
            oMf = pin.updateFramePlacement(model, data, fid)
            iMd = oMf.actInv(target)
            err = pin.log6(iMd).vector
            pe = float(np.linalg.norm(target.translation - oMf.translation))
            re = float(np.linalg.norm(pin.log3(iMd.rotation)))
            if pe <= o.position_tolerance and re <= o.orientation_tolerance:
                return q, pe, re, it
            score = pe + 0.1 * re
            if score < best * (1.0 - 1e-4):
                best, since_best = score, 0
            else:
                since_best += 1
                if since_best >= o.stall_iterations:
                    break
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL)[:, vi]
            J = pin.Jlog6(iMd.inverse()) @ J
            # err(q + dq) ~ err - J dq: minimise |err - J dq|^2 + lambda |dq|^2
            lam = o.damping + 1e-3 * float(err @ err)
            dq = J.T @ np.linalg.solve(J @ J.T + lam * eye6, err)
            m = float(np.max(np.abs(dq)))
            if m > o.max_step:
                dq *= o.max_step / m
            q[qi] = np.clip(q[qi] + dq, lo, hi)
            if self._mimic_from_group:
                self.scene.apply_mimics(q)
        return q, pe, re, it

    def _start(self, q0: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """A start for the descent: ``q0`` within the limits, or random (``rng``) group values;
        a continuous joint's within half a turn of its value in ``q0``."""
        q = q0.copy()
        if rng is None:
            q[self._qidx] = np.clip(q[self._qidx], self._lo, self._hi)
            return q
        g0 = q0[self._qidx]
        lo = np.where(self._cont, g0 + self._slo, self._slo)
        hi = np.where(self._cont, g0 + self._shi, self._shi)
        q[self._qidx] = rng.uniform(lo, hi)
        if self._mimic_from_group:
            self.scene.apply_mimics(q)
        return q

    def _nearest_turn(self, q: np.ndarray, q0: np.ndarray) -> None:
        """Continuous group joints of ``q`` (in place) by whole turns to within half a turn of ``q0``."""
        if self._cont.any():
            q[self._qidx] = nearest_turn(q[self._qidx], q0[self._qidx], self._cont)
            if self._mimic_from_group:
                self.scene.apply_mimics(q)

    # ------------------------------------------------------------------ solve

    def solve(
        self,
        target: pin.SE3 | Sequence[pin.SE3],
        q_seed: np.ndarray | None = None,
        state: SceneState | None = None,
        seed: int = 0,
        frame: str | None = None,
        collision_free: bool = True,
    ) -> IKSolution:
        """A collision-free configuration placing ``frame`` at ``target``.

        ``target`` may be one pose or a sequence of alternatives (e.g. the yaw
        choices of a grasp); alternatives are tried round-robin per start, and
        ``IKSolution.target_index`` says which one was reached.  ``q_seed``
        (default: the scene's start) is the first start and supplies the
        non-group joints; later starts are random (``seed``).
        Raises :class:`MotionPlanningError` (``unreachable_pose`` or
        ``goal_invalid``).
        """
        sols = self.solve_many(target, q_seed, state, seed=seed, frame=frame, count=1, collision_free=collision_free)
        return sols[0]

    def solve_many(
        self,
        target: pin.SE3 | Sequence[pin.SE3],
        q_seed: np.ndarray | None = None,
        state: SceneState | None = None,
        seed: int = 0,
        frame: str | None = None,
        count: int = 4,
        collision_free: bool = True,
    ) -> list[IKSolution]:
        """Up to ``count`` distinct solutions, closest to ``q_seed`` first.

        Stops when ``count`` solutions are found or the attempts/time budget
        is used; raises :class:`MotionPlanningError` when none is found.
        """
        targets = [target] if isinstance(target, pin.SE3) else list(target)
        if not targets:
            raise ValueError("IK needs at least one target pose")
        if count < 1:
            raise ValueError(f"count must be >= 1, got {count}")
        o = self.options
        scene = self.scene
        fid = self._fid if frame is None else scene.robot_frame_id(frame)
        fname = self.frame if frame is None else frame
        q0 = scene.start_q.copy() if q_seed is None else scene.check_q(q_seed).astype(np.float64, copy=True)
        if state is not None:
            self.checker.set_state(state)
        rng = np.random.default_rng(seed)
        t0 = time.perf_counter()
        found: list[IKSolution] = []
        collisions: Counter[tuple[str, str]] = Counter()
        limit_msgs: list[str] = []
        best_err = (math.inf, math.inf)
        checks = 0
        converged = 0
        attempt = 0
        for attempt in range(1, o.attempts + 1):
            ti = (attempt - 1) % len(targets)
            q = self._start(q0, rng if attempt > len(targets) else None)
            q, pe, re, iters = self._descend(q, targets[ti], fid)
            self._nearest_turn(q, q0)
            if (pe, re) < best_err:
                best_err = (pe, re)
            if pe <= o.position_tolerance and re <= o.orientation_tolerance:
                converged += 1
                ok = True
                if collision_free:
                    checks += 1
                    ok = self.checker.is_valid(q)
                    if not ok:
                        pairs = self.checker.collisions(q)
                        collisions.update(tuple(p) for p in pairs)
                        if not pairs:
                            limit_msgs = scene.limit_violations(q)
                if ok and all(float(np.max(np.abs(s.q - q))) > 1e-3 for s in found):
                    found.append(IKSolution(q.copy(), pe, re, iters, attempt, checks, ti, time.perf_counter() - t0))
                    if len(found) >= count:
                        break
            if o.timeout is not None and time.perf_counter() - t0 > o.timeout:
                break
            if not converged and attempt >= o.hopeless_after and best_err[0] > o.hopeless_residual:
                break
        if found:
            g0 = q0[self._qidx]
            found.sort(key=lambda s: float(np.linalg.norm(s.q[self._qidx] - g0)))
            for s in found:
                s.checker_calls = checks
            return found
        what = format_pose(targets[0]) + (f" (and {len(targets) - 1} alternatives)" if len(targets) > 1 else "")
        if converged:
            if collisions:
                (a, b), n = collisions.most_common(1)[0]
                raise MotionPlanningError(
                    "goal_invalid",
                    f"{fname} at {what} is reachable but all {converged} IK solutions found are in collision "
                    f"(most often {a} <-> {b}, {n}x); move the target or clear the obstacle",
                    pair=(a, b),
                )
            raise MotionPlanningError(
                "goal_invalid",
                f"{fname} at {what}: IK solutions violate joint limits: {'; '.join(limit_msgs) or 'invalid'}",
            )
        raise MotionPlanningError(
            "unreachable_pose",
            f"no IK solution for {fname} at {what} after {attempt} attempts "
            f"(best residual {best_err[0]:.4g} m, {best_err[1]:.4g} rad; tolerance "
            f"{o.position_tolerance:g} m, {o.orientation_tolerance:g} rad): the pose is out of reach "
            f"of the planning group {', '.join(scene.group)}",
        )
