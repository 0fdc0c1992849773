"""Timing a whole plan for execution: every motion timed, checked densely, in one walk.

:func:`time_plan` is what the planner does to a checked plan before returning
it: each motion is (optionally densified and) timed by
:func:`tmkit_planner.timing.time_motion` under :func:`tmkit_planner.limits.joint_limits`
times the speed scale, and each timed segment is checked for collisions
along its interpolation (``resolution`` in configuration space) in the scene
state of that op; a segment whose blend collides becomes the exact straight
line between its waypoints.
"""

from __future__ import annotations

import numpy as np

from . import defaults
from .checker import Checker
from .interp import Interpolation
from .limits import joint_limits
from .planfile.model import MotionPlan, Plan
from .scene import SceneModel, SceneState
from .timing import DEFAULT_TOLERANCE, TimingError, time_motion
from .trajcheck import validate_timed_plan
from .walk import walk

__all__ = ["DEFAULT_MAX_STEP", "VERIFY_RESOLUTION", "streamed_path_violation", "time_plan"]

#: Largest joint step (rad or m) between the waypoints of a planned motion.
DEFAULT_MAX_STEP = 0.05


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
    resolution: float = defaults.RESOLUTION,
    max_step: float | None = DEFAULT_MAX_STEP,
) -> Plan:
    """``plan`` with every motion timed (see the module docstring).

    Raises :class:`~tmkit_planner.timing.TimingError` naming the op when a motion
    cannot be timed, :class:`~tmkit_planner.limits.LimitError` for a joint
    without limits, :class:`~tmkit_planner.walk.WalkError` for a bad op.
    """
    checker = checker if checker is not None else Checker(scene)
    ops = []
    for step in walk(scene, plan, start_q, start_state, checker):
        op = step.op
        if not isinstance(op, MotionPlan):
            ops.append(op)
            continue
        lim = joint_limits(scene, op.variables, acceleration, jerk).scaled(speed_scale)

        def valid(j: int, q: np.ndarray, step=step) -> bool:
            states = scene.motion_states(step.op.variables, q, step.q_before)
            return checker.check_path(states, state=step.state_before, resolution=resolution).ok

        # The densified polyline is checked at other states than the planner's check of the
        # original one; where the checker's own rule finds a (grazing) contact there, keep the
        # waypoints that passed, whose straight segments are that checked path.
        timed = None
        if max_step is not None:
            try:
                timed = time_motion(op, lim, tolerance=tolerance, valid=valid, max_step=max_step)
            except TimingError:
                timed = None
            if timed is not None and len(timed) != len(op):
                mc = checker.check_motion(
                    timed.geometry(), step.q_before, state=step.state_before, resolution=resolution
                )
                timed = timed if mc.ok else None
        if timed is None:
            try:
                timed = time_motion(op, lim, tolerance=tolerance, valid=valid, strict=False)
            except TimingError as e:
                raise TimingError(f"op {step.index}: {e}") from None
        ops.append(timed)
    plan_out = Plan(ops)
    # what the executor will check before streaming it holds by construction; verify anyway
    why = validate_timed_plan(scene, plan_out)
    if why is not None:  # pragma: no cover - a bug in the timing
        raise TimingError(f"the timed plan fails the execution checks: {why.message}")
    return plan_out


#: Joint step (rad or m) at which the planner re-checks the interpolation it returns:
#: a fifth of the executor's default ``check_resolution``, so that a state streamed
#: between two checked states is very close to one of them.
VERIFY_RESOLUTION = 0.002


def streamed_path_violation(
    scene: SceneModel,
    plan: Plan,
    checker: Checker | None = None,
    start_q: np.ndarray | None = None,
    start_state: SceneState | None = None,
    resolution: float = VERIFY_RESOLUTION,
) -> str | None:
    """None when every timed motion of ``plan`` is collision-free along the
    interpolation the executor streams (ros2_control's rule, checked every
    ``resolution`` in configuration space, in each op's scene state), else the first
    violation, naming op and segment.  The planner's own checks sample the motions at
    other states; this is the check of what will actually move."""
    checker = checker if checker is not None else Checker(scene)
    for step in walk(scene, plan, start_q, start_state, checker):
        op = step.op
        if not isinstance(op, MotionPlan) or op.times is None or len(op) < 2:
            continue
        it = Interpolation(op.times - op.times[0], op.waypoints, op.velocities, op.accelerations)
        for j, _, q in it.iter_dense(resolution):
            states = scene.motion_states(op.variables, q, step.q_before)
            mc = checker.check_path(states, state=step.state_before, resolution=resolution)
            if not mc.ok:
                return f"op {step.index}: between waypoints {j} and {j + 1}: {'; '.join(mc.violations)}"
    return None
