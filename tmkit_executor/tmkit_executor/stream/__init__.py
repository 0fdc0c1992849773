"""Streaming a task-motion plan as a fixed-rate schedule of robot states (ROS-free).

Its modules, all free of ROS: :mod:`.schedule` (the model; its lazy per-tick columns in
:mod:`.columns`), :mod:`.build` (a plan's schedule), :mod:`.loop` (the real-time loop),
:mod:`.pathcheck` (checks along the streamed path).

* :func:`build_schedule` turns a :class:`~tmkit_planner.planfile.Plan` (timed
  or not), a scene, a start configuration and a rate into a :class:`Schedule`:
  one full-robot state per tick (joint names and order from the model, joints a
  motion does not name hold their value, mimic joints follow their master) and
  the plan's events (action started/finished, reparents with the pose of the
  frame in its new parent) in plan order.  States are computed when asked for
  (lazily): a schedule's memory grows with the plan's points, never with its
  duration.  :meth:`Schedule.from_execution` makes a schedule of a recorded run.
* A schedule is the executor's one plan in time: :meth:`Schedule.state_at`
  gives the full joint state, the scene state in force and the running op,
  motion and waypoint (:meth:`Schedule.step_at`) at any time, interpolated as
  the stream samples it; :meth:`Schedule.sample` at many times.  The pictures
  and the browser view show schedules.
* :func:`run_stream` plays a schedule in real time: absolute monotonic
  deadlines (``t0 + k / rate``, no accumulated ``sleep(dt)`` drift), every state
  checked with :meth:`Checker.is_valid` before it is handed to a
  :class:`StreamSink` (a non-finite state is never handed on), events emitted
  between the states they separate, and cancellation seen within one period.

Timing model
------------
Tick ``k`` is at ``k / rate`` seconds after the stream start.  Each motion
occupies consecutive ticks: its first tick is the tick after the last tick of
the previous motion (the robot holds its state for one period at each
boundary) and is at the motion's first point; tick ``j`` of the motion is at
motion time ``min(j / rate, duration)``, so its last tick is exactly its last
point.  Between points the state follows ros2_control's
joint_trajectory_controller rule (:mod:`tmkit_planner.planfile.interp`: quintic,
cubic or linear by what the points carry):

* timed motions (``MotionPlan.times``, e.g. from a ``JointTrajectory``) keep
  their times (relative to their first point);
* untimed motions (plan files) are timed through their waypoints by
  :func:`tmkit_planner.trajectory.timing.time_waypoints` under
  :func:`tmkit_planner.trajectory.limits.joint_limits` times ``speed_scale``; a blend whose
  interpolation collides (checked at ``resolution``) follows the straight line.

An event that happens between motions is emitted before tick ``event.tick``
and is timed at ``event.time``, the time of the state the robot is at when it
happens (the last tick before it; 0 before the first tick).
"""

from __future__ import annotations

from .build import build_schedule
from .loop import (
    MAX_LATENESS_SAMPLES,
    StreamProgress,
    StreamResult,
    StreamSink,
    StreamStatus,
    run_stream,
    set_realtime_priority,
)
from .pathcheck import PathCheck, check_schedule_path
from .schedule import (
    DEFAULT_RATE,
    MAX_TICKS,
    EventKind,
    MotionSpan,
    RecordedTicks,
    Samples,
    Schedule,
    ScheduleError,
    ScheduleState,
    ScheduleStep,
    StreamEvent,
    tick_offset_ns,
)

__all__ = [
    "DEFAULT_RATE",
    "MAX_LATENESS_SAMPLES",
    "MAX_TICKS",
    "EventKind",
    "MotionSpan",
    "PathCheck",
    "RecordedTicks",
    "Samples",
    "Schedule",
    "ScheduleError",
    "ScheduleState",
    "ScheduleStep",
    "StreamEvent",
    "StreamProgress",
    "StreamResult",
    "StreamSink",
    "StreamStatus",
    "build_schedule",
    "check_schedule_path",
    "run_stream",
    "set_realtime_priority",
    "tick_offset_ns",
]
