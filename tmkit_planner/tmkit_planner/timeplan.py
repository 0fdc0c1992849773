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

__all__ = [
    "DEFAULT_MAX_STEP",
    "VERIFY_FINE_RESOLUTION",
    "VERIFY_RESOLUTION",
    "streamed_path_violation",
    "time_plan",
]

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
#: Resolution (rad) of the second pass where an end of a sampled interval is near an
#: object (the bounding spheres of some pair overlap): a tenth of the first.
VERIFY_FINE_RESOLUTION = 0.0002


def streamed_path_violation(
    scene: SceneModel,
    plan: Plan,
    checker: Checker | None = None,
    start_q: np.ndarray | None = None,
    start_state: SceneState | None = None,
    resolution: float = VERIFY_RESOLUTION,
    fine_resolution: float | None = VERIFY_FINE_RESOLUTION,
) -> str | None:
    """None when every timed motion of ``plan`` is collision-free along the
    interpolation the executor streams (ros2_control's rule, checked every
    ``resolution`` in configuration space, in each op's scene state), else the first
    violation, naming op and segment.  The planner's own checks sample the motions at
    other states; this is the check of what will actually move.

    Where the checker's bounding spheres cannot rule contact out at either end of a
    sampled interval (near an object), the interval is sampled again every
    ``fine_resolution`` (None: not refined): a finger clipping a block's edge can
    collide over a window thinner than ``resolution``, which an executor streaming
    at a few hundred hertz would now and then land in."""
    checker = checker if checker is not None else Checker(scene)
    for step in walk(scene, plan, start_q, start_state, checker):
        op = step.op
        if not isinstance(op, MotionPlan) or op.times is None or len(op) < 2:
            continue
        it = Interpolation(op.times - op.times[0], op.waypoints, op.velocities, op.accelerations)
        for j, t, q in it.iter_dense(resolution):
            states = scene.motion_states(op.variables, q, step.q_before)
            mc = checker.check_path(states, state=step.state_before, resolution=resolution)
            if not mc.ok:
                return f"op {step.index}: between waypoints {j} and {j + 1}: {'; '.join(mc.violations)}"
            if fine_resolution is None:
                continue
            bad = _refined_violation(scene, checker, step, it, t, q, states, fine_resolution)
            if bad is not None:
                return f"op {step.index}: between waypoints {j} and {j + 1}: {bad}"
    return None


def _refined_violation(scene, checker, step, it, t, q, states, fine_resolution) -> str | None:
    """The first violation on the interpolation between samples ``t`` where an
    end is near an object, sampled every ``fine_resolution``; None if none."""
    near = checker.near(states, state=step.state_before)
    idx = np.flatnonzero(near[:-1] | near[1:])
    if idx.size == 0:
        return None
    steps = np.maximum(1, np.ceil(np.max(np.abs(q[idx + 1] - q[idx]), axis=1) / fine_resolution - 1e-12)).astype(int)
    ts = np.concatenate([np.linspace(t[i], t[i + 1], m + 1)[1:-1] for i, m in zip(idx, steps, strict=True)])
    if ts.size == 0:
        return None
    fine_q, _, _ = it.sample(ts)
    full = scene.motion_states(step.op.variables, fine_q, step.q_before)
    ok = checker.states_valid(full, state=step.state_before)
    if ok.all():
        return None
    first = int(np.argmax(~ok))
    return "; ".join(checker.check(full[first], state=step.state_before).violations) or "invalid state"
