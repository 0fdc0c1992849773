"""Conversions between plans and ROS messages.

* :func:`plan_to_msg` / :func:`msg_to_plan`: :class:`~tmkit_planner.planfile.Plan`
  <-> ``tmkit_msgs/TaskMotionPlan``.
* :func:`msg_assumed_world`: the world a ``TaskMotionPlan`` was made for.
* :func:`motion_to_trajectory` / :func:`trajectory_to_motion`:
  :class:`~tmkit_planner.planfile.MotionPlan` <-> ``trajectory_msgs/JointTrajectory``.
* :func:`trajectory_msg` / :func:`trajectory_arrays`: plain arrays <-> ``JointTrajectory``,
  the one builder and the one reader of that message (the two above, the executor's commands
  to a controller and the sim's controller use them).

A message point is a waypoint: positions, and for a timed motion its
``time_from_start``, velocities and accelerations.  An untimed motion (a plan
file's) has every ``time_from_start`` zero and no derivatives.  Both directions
are lossless: float64 values, and times as whole nanoseconds (the planner's
times are whole nanoseconds; :func:`quantize_times`).

The adapter between the ROS-free plan model and its messages (no node, no DDS).
"""

from __future__ import annotations

import array
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration, Time
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tmkit_msgs.msg import PlanOp, TaskMotionPlan
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.scene.world import WorldError, WorldState

from .interfaces import NS_PER_S, ns_to_stamp, stamp_to_ns
from .worldmsg import pose7, pose_msg

__all__ = [
    "TrajectoryArrays",
    "duration_to_seconds",
    "f64_array",
    "joint_state_to_dict",
    "motion_to_trajectory",
    "msg_assumed_world",
    "msg_to_plan",
    "plan_to_msg",
    "quantize_times",
    "seconds_to_duration",
    "trajectory_arrays",
    "trajectory_msg",
    "trajectory_times",
    "trajectory_to_motion",
]


def f64_array(values: np.ndarray) -> array.array:
    """A float64 ``array`` of ``values`` (what a message's float64[] field takes fastest)."""
    a = array.array("d")
    a.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return a


def seconds_to_duration(t: float) -> Duration:
    """``t`` seconds as a Duration, rounded to the nanosecond."""
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"time_from_start must be a finite non-negative number, got {t}")
    ns = int(round(t * 1e9))
    sec, nanosec = divmod(ns, NS_PER_S)
    return Duration(sec=sec, nanosec=nanosec)


def duration_to_seconds(d: Duration) -> float:
    """A Duration in seconds (the float nearest to its whole nanoseconds)."""
    return (int(d.sec) * NS_PER_S + int(d.nanosec)) / 1e9


def quantize_times(times: np.ndarray) -> np.ndarray:
    """Times rounded to whole nanoseconds (exactly what a message carries)."""
    return np.round(np.asarray(times, dtype=np.float64) * 1e9) / 1e9


def motion_to_trajectory(
    motion: MotionPlan,
    times: Sequence[float] | np.ndarray | None = None,
    velocities: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
    frame_id: str = "",
) -> JointTrajectory:
    """A ``JointTrajectory`` with one point per waypoint of ``motion``, with its timing.

    ``times``/``velocities``/``accelerations`` given here replace the motion's own.
    """
    if times is not None or velocities is not None or accelerations is not None:
        motion = MotionPlan(
            motion.variables,
            motion.waypoints,
            motion.times if times is None else times,
            motion.velocities if velocities is None else velocities,
            motion.accelerations if accelerations is None else accelerations,
        )
    return trajectory_msg(
        motion.variables,
        motion.waypoints,
        motion.times,
        motion.velocities,
        motion.accelerations,
        frame_id=frame_id,
    )


def trajectory_msg(
    joint_names: Sequence[str],
    positions,
    times=None,
    velocities=None,
    accelerations=None,
    *,
    start_ns: int = 0,
    frame_id: str = "",
) -> JointTrajectory:
    """A ``JointTrajectory`` of plain arrays: one point per row of ``positions`` (``(n, k)`` for
    the ``k`` joint names) with its ``time_from_start`` (``times[i]`` seconds; None: every one
    zero, an untimed motion) and its velocities and accelerations where they are given (each
    ``(n, k)``).  ``header.stamp`` is ``start_ns`` (0: left zero, "start on arrival").

    Raises ValueError for an array whose shape does not fit, or a negative or non-finite time.
    """
    names = list(joint_names)
    k = len(names)
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != k:
        raise ValueError(f"positions must have shape (n, {k}) for {k} joint names, got {pos.shape}")
    n = pos.shape[0]
    t = None if times is None else np.asarray(times, dtype=np.float64).reshape(-1)
    if t is not None and t.shape != (n,):
        raise ValueError(f"{t.shape[0]} times for {n} points")
    fields = []
    for name, a in (("velocities", velocities), ("accelerations", accelerations)):
        if a is not None:
            a = np.asarray(a, dtype=np.float64)
            if a.shape != pos.shape:
                raise ValueError(f"{name} must have shape {pos.shape}, got {a.shape}")
        fields.append(a)
    vel, acc = fields
    traj = JointTrajectory()
    traj.header.frame_id = frame_id
    if start_ns:
        traj.header.stamp = ns_to_stamp(int(start_ns))
    traj.joint_names = names
    points = []
    for i in range(n):
        pt = JointTrajectoryPoint()
        pt.positions = f64_array(pos[i])
        if vel is not None:
            pt.velocities = f64_array(vel[i])
        if acc is not None:
            pt.accelerations = f64_array(acc[i])
        if t is not None:
            pt.time_from_start = seconds_to_duration(float(t[i]))
        points.append(pt)
    traj.points = points
    return traj


@dataclass(frozen=True)
class TrajectoryArrays:
    """A ``JointTrajectory`` as plain arrays: ``times`` ``(n,)`` (each point's ``time_from_start``,
    seconds), ``positions`` ``(n, k)`` in the order of ``joint_names``, ``velocities`` and
    ``accelerations`` the same shape or None, ``stamp_ns`` its ``header.stamp`` (0: none)."""

    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray | None
    accelerations: np.ndarray | None
    stamp_ns: int


def trajectory_arrays(traj: JointTrajectory, drop_partial: bool = False) -> TrajectoryArrays:
    """The arrays of a ``JointTrajectory``, as they are (no point is required, no value judged).

    Raises ValueError naming the point for positions that do not match ``joint_names``, and for
    velocities or accelerations that are neither empty nor one per joint.  A field given at some
    points only is a ValueError too, or with ``drop_partial`` read as absent (a controller that
    interpolates with a derivative only where every point has it)."""
    names = tuple(traj.joint_names)
    k = len(names)
    flat = np.empty((len(traj.points), k), dtype=np.float64)
    for i, pt in enumerate(traj.points):
        pos = pt.positions
        if len(pos) != k:
            raise ValueError(f"trajectory point {i} has {len(pos)} positions for {k} joint names")
        flat[i] = np.frombuffer(pos, dtype=np.float64) if isinstance(pos, array.array) else pos
    vel = _field(traj, "velocities", k, drop_partial)
    acc = _field(traj, "accelerations", k, drop_partial)
    return TrajectoryArrays(names, trajectory_times(traj), flat, vel, acc, stamp_to_ns(traj.header.stamp))


def _field(traj: JointTrajectory, name: str, k: int, drop_partial: bool = False) -> np.ndarray | None:
    """One field of every point as an (n, k) array, None when no point has it (with
    ``drop_partial``, also when some point has none)."""
    lens = [len(getattr(p, name)) for p in traj.points]
    if not any(lens):
        return None
    if drop_partial and all(ln in (0, k) for ln in lens) and 0 in lens:
        return None
    out = np.empty((len(traj.points), k))
    for i, (p, ln) in enumerate(zip(traj.points, lens, strict=True)):
        if ln != k:
            raise ValueError(
                f"trajectory point {i} has {ln} {name} for {k} joint names (give {name} for every point or for none)"
            )
        v = getattr(p, name)
        out[i] = np.frombuffer(v, dtype=np.float64) if isinstance(v, array.array) else v
    return out


def trajectory_to_motion(traj: JointTrajectory) -> MotionPlan:
    """The motion of a ``JointTrajectory``: its points as waypoints, with their timing.

    A trajectory whose ``time_from_start`` are all zero (and has no
    derivatives) is an untimed motion.  Raises ValueError naming the problem for
    an empty trajectory, a point whose width differs from ``joint_names``,
    non-finite values, or times that are not strictly increasing.
    """
    a = trajectory_arrays(traj)
    names, flat, vel, acc, t = a.joint_names, a.positions, a.velocities, a.accelerations, a.times
    if not len(t):
        raise ValueError(f"trajectory over {list(names)} has no points")
    bad = np.argwhere(~np.isfinite(flat))
    if bad.size:
        i, j = (int(x) for x in bad[0])
        raise ValueError(f"trajectory point {i}: position of {names[j]} is not finite ({flat[i, j]})")
    if not t.any() and vel is None and acc is None:
        return MotionPlan(names, flat)
    if len(t) == 1 and vel is None and acc is None and t[0] == 0:
        return MotionPlan(names, flat)
    if acc is not None and vel is None:
        raise ValueError("trajectory has accelerations but no velocities")
    for name, arr in (("velocity", vel), ("acceleration", acc)):
        if arr is not None:
            bad = np.argwhere(~np.isfinite(arr))
            if bad.size:
                i, j = (int(x) for x in bad[0])
                raise ValueError(f"trajectory point {i}: {name} of {names[j]} is not finite ({arr[i, j]})")
    d = np.diff(t)
    if (d <= 0).any():
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        raise ValueError(
            f"trajectory point {i}: time_from_start {t[i]:.9g} s is not after point {i - 1}'s {t[i - 1]:.9g} s "
            "(times must be strictly increasing)"
        )
    return MotionPlan(names, flat, t, vel, acc)


def trajectory_times(traj: JointTrajectory) -> np.ndarray:
    """``time_from_start`` of every point, in seconds."""
    return np.array([duration_to_seconds(p.time_from_start) for p in traj.points], dtype=np.float64)


def plan_to_msg(
    plan: Plan,
    trajectories: Mapping[int, JointTrajectory] | None = None,
    stamp: Time | None = None,
    frame_id: str = "world",
    assumed: WorldState | None = None,
) -> TaskMotionPlan:
    """A ``TaskMotionPlan`` for ``plan`` (timed motions carry their timing).

    ``trajectories`` optionally maps op indices of motion plans to trajectories
    to use instead; their positions must be the motion's waypoints.  ``assumed``:
    the world the plan was made for (:mod:`tmkit_planner.scene.assumed`), as
    ``world_version``, ``world_scene``, ``world_frames``, ``world_parents`` and ``world_poses``.
    """
    msg = TaskMotionPlan()
    msg.header.frame_id = frame_id
    if assumed is not None:
        msg.world_version = int(assumed.version)
        msg.world_scene = assumed.scene
        msg.world_frames = list(assumed.frames)
        msg.world_parents = list(assumed.parents)
        msg.world_poses = [pose_msg(x) for x in assumed.poses]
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
                tr = trajectories[i]
                if trajectory_to_motion(tr).geometry() != op.geometry():
                    raise ValueError(f"op {i}: the trajectory given for the motion has other waypoints")
                m.motion = tr
            else:
                m.motion = motion_to_trajectory(op, frame_id=frame_id)
        elif isinstance(op, Reparent):
            m.type = PlanOp.REPARENT
            m.frame = op.frame
            m.new_parent = op.new_parent
        ops.append(m)
    msg.ops = ops
    return msg


def msg_to_plan(msg: TaskMotionPlan) -> Plan:
    """The plan of a ``TaskMotionPlan`` (with timing); ValueError names the first bad op."""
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


def msg_assumed_world(msg: TaskMotionPlan) -> WorldState | None:
    """The world a ``TaskMotionPlan`` was made for, or None when it states none (version 0
    and no frames); raises :class:`~tmkit_planner.scene.world.WorldError` for misaligned arrays."""
    if int(msg.world_version) == 0 and not msg.world_frames and not msg.world_parents and not msg.world_poses:
        return None
    if not (len(msg.world_frames) == len(msg.world_parents) == len(msg.world_poses)):
        raise WorldError(
            f"the plan's world: {len(msg.world_frames)} frames, {len(msg.world_parents)} parents and "
            f"{len(msg.world_poses)} poses; they must be aligned"
        )
    return WorldState(
        version=int(msg.world_version),
        scene=msg.world_scene,
        joint_names=(),
        positions=(),
        frames=tuple(msg.world_frames),
        parents=tuple(msg.world_parents),
        poses=tuple(pose7(p) for p in msg.world_poses),
    )


def joint_state_to_dict(js) -> dict[str, float]:
    """The positions of a ``sensor_msgs/JointState`` by joint name (a request's start state);
    ValueError when names and positions differ in number."""
    if len(js.name) != len(js.position):
        raise ValueError(f"start: {len(js.name)} joint names but {len(js.position)} positions")
    return dict(zip(js.name, (float(x) for x in js.position), strict=True))
