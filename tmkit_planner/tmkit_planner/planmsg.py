"""Conversions between plan files and ROS messages.

* :func:`plan_to_msg` / :func:`msg_to_plan`: :class:`~tmkit_planner.planfile.Plan`
  <-> ``tmkit_msgs/TaskMotionPlan`` (lossless: float64 both ways).
* :func:`motion_to_trajectory` / :func:`trajectory_to_motion`:
  :class:`~tmkit_planner.planfile.MotionPlan` <-> ``trajectory_msgs/JointTrajectory``.

This is the one core module that imports ROS message types (no node, no DDS).
"""

from __future__ import annotations

import array
import math
from typing import Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from builtin_interfaces.msg import Time
from tmkit_msgs.msg import PlanOp, TaskMotionPlan
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .planfile import Action, MotionPlan, Plan, Reparent

__all__ = [
    "plan_to_msg",
    "msg_to_plan",
    "motion_to_trajectory",
    "trajectory_to_motion",
    "duration_to_seconds",
    "seconds_to_duration",
    "trajectory_times",
]


def _f64(values: np.ndarray) -> array.array:
    a = array.array("d")
    a.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return a


def seconds_to_duration(t: float) -> Duration:
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"time_from_start must be a finite non-negative number, got {t}")
    sec = int(math.floor(t))
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Duration(sec=sec, nanosec=nsec)


def duration_to_seconds(d: Duration) -> float:
    return d.sec + d.nanosec * 1e-9


def motion_to_trajectory(
    motion: MotionPlan,
    times: Sequence[float] | np.ndarray | None = None,
    velocities: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
    frame_id: str = "",
) -> JointTrajectory:
    """A ``JointTrajectory`` with one point per waypoint.

    ``times`` (seconds from start, non-decreasing), ``velocities`` and
    ``accelerations`` (arrays shaped like the waypoints) are optional: an untimed
    plan-file motion has all ``time_from_start`` zero and no derivatives.
    """
    n, k = motion.waypoints.shape
    if times is not None and len(times) != n:
        raise ValueError(f"{len(times)} times for {n} waypoints")
    for name, arr in (("velocities", velocities), ("accelerations", accelerations)):
        if arr is not None and np.shape(arr) != (n, k):
            raise ValueError(f"{name} must have shape {(n, k)}, got {np.shape(arr)}")
    traj = JointTrajectory()
    traj.header.frame_id = frame_id
    traj.joint_names = list(motion.variables)
    points = []
    for i in range(n):
        pt = JointTrajectoryPoint()
        pt.positions = _f64(motion.waypoints[i])
        if velocities is not None:
            pt.velocities = _f64(velocities[i])
        if accelerations is not None:
            pt.accelerations = _f64(accelerations[i])
        if times is not None:
            pt.time_from_start = seconds_to_duration(float(times[i]))
        points.append(pt)
    traj.points = points
    return traj


def trajectory_to_motion(traj: JointTrajectory) -> MotionPlan:
    """The waypoints of a ``JointTrajectory`` as a plan-file motion (times dropped).

    Raises ValueError naming the problem for an empty trajectory, a point whose
    width differs from ``joint_names``, or non-finite positions.
    """
    names = tuple(traj.joint_names)
    if not traj.points:
        raise ValueError(f"trajectory over {list(names)} has no points")
    k = len(names)
    flat = np.empty((len(traj.points), k), dtype=np.float64)
    for i, pt in enumerate(traj.points):
        pos = pt.positions
        if len(pos) != k:
            raise ValueError(f"trajectory point {i} has {len(pos)} positions for {k} joint names")
        flat[i] = np.frombuffer(pos, dtype=np.float64) if isinstance(pos, array.array) else pos
    return MotionPlan(names, flat)


def trajectory_times(traj: JointTrajectory) -> np.ndarray:
    """``time_from_start`` of every point, in seconds."""
    return np.array([duration_to_seconds(p.time_from_start) for p in traj.points], dtype=np.float64)


def plan_to_msg(
    plan: Plan,
    trajectories: Mapping[int, JointTrajectory] | None = None,
    stamp: Time | None = None,
    frame_id: str = "world",
) -> TaskMotionPlan:
    """A ``TaskMotionPlan`` for ``plan``.

    ``trajectories`` maps op indices of motion plans to timed trajectories to use
    instead of the untimed waypoints (their positions must be the same path).
    """
    msg = TaskMotionPlan()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    ops = []
    for i, op in enumerate(plan.ops):
        m = PlanOp()
        if isinstance(op, Action):
            m.type = PlanOp.ACTION
            m.action = op.text
        elif isinstance(op, MotionPlan):
            m.type = PlanOp.MOTION_PLAN
            if trajectories is not None and i in trajectories:
                m.motion = trajectories[i]
            else:
                m.motion = motion_to_trajectory(op)
        elif isinstance(op, Reparent):
            m.type = PlanOp.REPARENT
            m.frame = op.frame
            m.new_parent = op.new_parent
        ops.append(m)
    msg.ops = ops
    return msg


def msg_to_plan(msg: TaskMotionPlan) -> Plan:
    """The plan of a ``TaskMotionPlan``; ValueError names the first bad op."""
    ops = []
    for i, m in enumerate(msg.ops):
        try:
            if m.type == PlanOp.ACTION:
                ops.append(Action(m.action))
            elif m.type == PlanOp.MOTION_PLAN:
                ops.append(trajectory_to_motion(m.motion))
            elif m.type == PlanOp.REPARENT:
                ops.append(Reparent(m.frame, m.new_parent))
            else:
                raise ValueError(f"unknown op type {m.type} (expected ACTION=0, MOTION_PLAN=1, REPARENT=2)")
        except ValueError as e:
            raise ValueError(f"op {i}: {e}") from None
    return Plan(ops)
