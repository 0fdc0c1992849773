"""Timing a whole plan for execution: every motion timed and certified, in one walk.

:func:`time_plan` is what the planner does to a checked plan before returning
it: each motion is (optionally densified and) timed by
:func:`tmkit_planner.trajectory.timing.time_motion` under :func:`tmkit_planner.trajectory.limits.joint_limits`
times the speed scale, and the timed motion, exactly as a controller interpolates it
(ros2_control's rule, the rounded times the messages carry), is certified
collision-free by :class:`~tmkit_planner.checker.MotionCertifier` in the scene state
of that op.  A segment whose blend cannot be certified is made a stop at both ends
(there the motion is the exact straight line between its waypoints, which the plan
check certified), and the motion is timed again (:func:`time_certified`).
"""

from __future__ import annotations

import numpy as np

from .. import defaults
from ..checker import Checker, MotionCertifier, check_plan_with
from ..checker.walk import walk
from ..planfile.plan import MotionPlan, Plan
from ..scene import SceneModel, SceneState
from .limits import joint_limits
from .timing import DEFAULT_TOLERANCE, TimingError, time_motion
from .trajcheck import validate_timed_plan

__all__ = [
    "DEFAULT_MAX_STEP",
    "streamed_path_violation",
    "time_certified",
    "time_plan",
]

#: Largest joint step (rad or m) between the waypoints of a planned motion.
DEFAULT_MAX_STEP = 0.05


def time_certified(
    motion: MotionPlan,
    limits,
    certifier: MotionCertifier | None,
    q_before: np.ndarray,
    state: SceneState | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    max_step: float | None = DEFAULT_MAX_STEP,
) -> MotionPlan:
    """``motion`` timed (:func:`time_motion`) and certified along the interpolation a
    controller executes, from ``q_before`` in ``state``.  Segments that fail get stops
    at both ends and the motion is timed again; a segment between two stops is the
    straight line, so this ends, at worst with the rest-to-rest polyline.  Raises
    :class:`TimingError` when even a straight segment fails (the polyline itself was
    not collision-free).  ``certifier=None`` times without a collision check."""
    stops: set[int] = set()
    for _ in range(len(motion) * 4 + 4):
        timed = time_motion(motion, limits, tolerance=tolerance, max_step=max_step, stops=stops)
        if certifier is None:
            return timed
        cert = certifier.certify_motion(timed, q_before, state)
        if cert.ok:
            return timed
        j = int(cert.segment or 0)
        new = {j, j + 1} - stops
        if not new:
            raise TimingError(
                f"segment {j} -> {j + 1} is not collision-free even as the straight line: {cert.violation}"
            )
        stops |= new
    raise TimingError("timing did not converge")  # pragma: no cover - each round adds stops


def time_plan(
    scene: SceneModel,
    plan: Plan,
    checker: Checker | None = None,
    start_q: np.ndarray | None = None,
    start_state: SceneState | None = None,
    speed_scale: float = defaults.SPEED_SCALE,
    acceleration=None,
    jerk=None,
    tolerance: float = DEFAULT_TOLERANCE,
    max_step: float | None = DEFAULT_MAX_STEP,
) -> Plan:
    """``plan`` with every motion timed (see the module docstring).

    Raises :class:`~tmkit_planner.trajectory.timing.TimingError` naming the op when a motion
    cannot be timed, :class:`~tmkit_planner.trajectory.limits.LimitError` for a joint
    without limits, :class:`~tmkit_planner.checker.walk.WalkError` for a bad op.
    """
    checker = checker if checker is not None else Checker(scene)
    certifier = MotionCertifier.for_checker(checker)
    ops = []
    for step in walk(scene, plan, start_q, start_state, checker):
        op = step.op
        if not isinstance(op, MotionPlan):
            ops.append(op)
            continue
        lim = joint_limits(scene, op.variables, acceleration, jerk).scaled(speed_scale)
        try:
            timed = time_certified(op, lim, certifier, step.q_before, step.state_before, tolerance, max_step)
        except TimingError as e:
            raise TimingError(f"op {step.index}: {e}") from None
        ops.append(timed)
    plan_out = Plan(ops)
    # what the executor will check before streaming it holds by construction; verify anyway
    why = validate_timed_plan(scene, plan_out)
    if why is not None:  # pragma: no cover - a bug in the timing
        raise TimingError(f"the timed plan fails the execution checks: {why.message}")
    return plan_out


def streamed_path_violation(
    scene: SceneModel,
    plan: Plan,
    checker: Checker | None = None,
    start_q: np.ndarray | None = None,
    start_state: SceneState | None = None,
) -> str | None:
    """None when every motion of ``plan`` is certified collision-free along what a
    controller executes (ros2_control's interpolation of timed motions, straight lines
    of untimed ones) in each op's scene state, else the first violation, naming op,
    segment, pair and depth."""
    checker = checker if checker is not None else Checker(scene)
    rep = check_plan_with(checker, plan, start=start_q, state=start_state, clearance="none")
    if rep.ok:
        return None
    where = (
        ""
        if rep.waypoint_index is None
        else (f": between waypoints {rep.waypoint_index} and {rep.waypoint_index + 1} at {rep.parameter or 0.0:.6f}")
    )
    op = "start" if rep.op_index is None else f"op {rep.op_index}"
    return f"{op}{where}: {'; '.join(rep.violations)}"
