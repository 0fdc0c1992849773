"""Building the schedule of a plan (ROS-free): :func:`build_schedule` walks a
:class:`~tmkit_planner.planfile.Plan` (timed or not) from a start and times each motion to
stream (see the timing model in :mod:`tmkit_executor.stream`); the states are computed when
asked for (:class:`~.schedule.Schedule`)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from tmkit_planner.checker import Checker, MotionCertifier
from tmkit_planner.checker.walk import WalkError, walk
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import SceneModel, SceneState
from tmkit_planner.trajectory.limits import LimitError, joint_limits
from tmkit_planner.trajectory.timeplan import time_certified
from tmkit_planner.trajectory.timing import DEFAULT_TOLERANCE, TimingError, time_waypoints

from .schedule import DEFAULT_RATE, MAX_TICKS, EventKind, MotionSpan, Schedule, ScheduleError, StreamEvent

__all__ = ["build_schedule"]


def build_schedule(
    scene: SceneModel,
    plan: Plan,
    rate: float = DEFAULT_RATE,
    start_q: np.ndarray | None = None,
    start_state: SceneState | None = None,
    speed_scale: float = 1.0,
    checker: Checker | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    resolution: float | None = 0.01,
    stop: Callable[[int], None] | None = None,
) -> Schedule:
    """The :class:`Schedule` of ``plan`` (see the timing model in :mod:`tmkit_executor.stream`).

    ``start_q`` (full configuration; default the scene's start) and
    ``start_state`` (default the scene's initial state) are where the plan
    begins.  Timed motions keep their timing; untimed ones are timed under the
    joint limits times ``speed_scale`` within ``tolerance`` of their polyline,
    blends checked for collisions at ``resolution`` (None: not checked).
    ``checker`` is used for reparent poses and those checks (a new one by default).

    Raises :class:`ScheduleError` naming the op for unknown joints, unknown or
    fixed frames, joints without limits, and a bad ``rate``/``speed_scale``.
    The streamed path is not checked here (:func:`check_schedule_path`).
    ``stop(op_index)`` (optional, e.g. a :class:`tmkit_planner.checker.budget.CheckBudget`)
    is called before each op and may raise to end the build there (the exception propagates).
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ScheduleError(None, f"rate must be a positive number of Hz, got {rate}")
    if not (math.isfinite(speed_scale) and 0 < speed_scale <= 1):
        raise ScheduleError(None, f"speed_scale must be in (0, 1], got {speed_scale}")
    checker = checker if checker is not None else Checker(scene)
    q = scene.start_q.copy() if start_q is None else scene.check_q(start_q).copy()
    st0 = scene.initial_state if start_state is None else start_state
    states: list[SceneState] = [st0]
    events: list[StreamEvent] = []
    motions: list[MotionSpan] = []
    n_ticks = 0
    action: tuple[int, str] | None = None  # the action being carried out: (op index, text)
    op_actions: list[str] = []

    def event_time() -> float:
        return max(n_ticks - 1, 0) / rate

    def add_event(kind: EventKind, op: int, **kw) -> None:
        events.append(StreamEvent(kind, op, n_ticks, event_time(), len(states) - 1, **kw))

    try:
        for step in walk(scene, plan, q, st0, checker):
            i, op = step.index, step.op
            if stop is not None:
                stop(i)
            if isinstance(op, Action):
                if action is not None:
                    add_event(EventKind.ACTION_FINISHED, action[0], action=action[1])
                add_event(EventKind.ACTION_STARTED, i, action=op.text)
            elif isinstance(op, Reparent):
                st = step.state_after
                states.append(st)
                add_event(
                    EventKind.REPARENT,
                    i,
                    action=step.action,
                    frame=op.frame,
                    new_parent=op.new_parent,
                    pose=tuple(st.poses[st.index(op.frame)]),
                )
            elif isinstance(op, MotionPlan):
                timed = _streamed_motion(scene, step, speed_scale, checker, tolerance, resolution)
                it = (
                    Interpolation(timed.times, timed.waypoints, timed.velocities, timed.accelerations)
                    if timed.times is not None
                    else Interpolation(np.zeros(1), timed.waypoints[:1])
                )
                m = max(1, int(math.ceil(it.duration * rate - 1e-9)) + 1) if it.n_segments else 1
                if n_ticks + m > MAX_TICKS:
                    raise ScheduleError(i, f"the plan would stream more than {MAX_TICKS} states at {rate:g} Hz")
                named = set(step.indices.tolist())
                mims = [mm for mm in scene.mimics if mm.index not in named]
                mimic = (
                    np.array([mm.index for mm in mims], dtype=np.intp),
                    np.array([mm.master for mm in mims], dtype=np.intp),
                    np.array([mm.multiplier for mm in mims], dtype=np.float64),
                    np.array([mm.offset for mm in mims], dtype=np.float64),
                )
                motions.append(
                    MotionSpan(
                        i,
                        n_ticks,
                        n_ticks + m - 1,
                        timed,
                        it,
                        step.indices,
                        step.q_before.copy(),
                        len(states) - 1,
                        float(rate),
                        mimic,
                    )
                )
                n_ticks += m
            op_actions.append(step.action)
            action = (step.action_index, step.action) if step.action_index is not None else None
            q = step.q_after
    except WalkError as e:
        raise ScheduleError(e.op_index, e.message) from None
    if action is not None:
        add_event(EventKind.ACTION_FINISHED, action[0], action=action[1])
    return Schedule(
        rate=float(rate),
        joint_names=scene.joint_names,
        states=states,
        events=events,
        motions=motions,
        start_q=(scene.start_q.copy() if start_q is None else np.array(start_q, dtype=np.float64)),
        final_q=np.array(q, dtype=np.float64),
        n_ops=len(plan.ops),
        op_actions=op_actions,
        scene=scene,
    )


def _streamed_motion(scene, step, speed_scale, checker, tolerance, resolution) -> MotionPlan:
    """The timed motion to stream for a walk step's motion (times from 0).

    A timed motion is slowed down by ``speed_scale`` (times / s, velocities x s,
    accelerations x s^2: the same path); an untimed one is timed under the limits
    times ``speed_scale``, certified collision-free along the interpolation
    (:func:`tmkit_planner.trajectory.timeplan.time_certified`) unless ``resolution`` is None."""
    op: MotionPlan = step.op
    if len(op) == 1:
        return op
    if op.times is not None:
        if op.times[0] == 0.0 and speed_scale == 1.0:
            return op
        s = float(speed_scale)
        return MotionPlan(
            op.variables,
            op.waypoints,
            (op.times - op.times[0]) / s,
            None if op.velocities is None else op.velocities * s,
            None if op.accelerations is None else op.accelerations * (s * s),
        )
    try:
        lim = joint_limits(scene, op.variables).scaled(speed_scale)
    except LimitError as e:
        raise ScheduleError(step.index, str(e)) from None
    certifier = MotionCertifier.for_checker(checker) if resolution is not None else None
    try:
        if certifier is None and resolution is not None:

            def valid(j: int, q: np.ndarray) -> bool:
                full = scene.motion_states(op.variables, q, step.q_before)
                return checker.check_path(full, state=step.state_before, resolution=resolution).ok

            tw = time_waypoints(op.waypoints, lim, tolerance=tolerance, valid=valid, strict=False)
            return MotionPlan(op.variables, op.waypoints, tw.times, tw.velocities, tw.accelerations)
        try:
            return time_certified(op, lim, certifier, step.q_before, step.state_before, tolerance, max_step=None)
        except TimingError:
            # the polyline itself collides: stream it rest to rest, and let the pre-check name the collision
            tw = time_waypoints(op.waypoints, lim, tolerance=tolerance, stops=set(range(len(op))))
            return MotionPlan(op.variables, op.waypoints, tw.times, tw.velocities, tw.accelerations)
    except TimingError as e:
        raise ScheduleError(step.index, f"timing failed: {e}") from None
