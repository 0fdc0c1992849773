"""Safety checks of a timed motion before it is executed (ROS-free).

:func:`check_timed_motion` is what the executor (and anyone replaying a
trajectory from an outside source) runs on every timed motion before a single
state is streamed.  It refuses, with a message naming the joint, the point and
the limit:

* non-finite positions, velocities or accelerations (also refused when a
  message is read, :mod:`tmkit_ros.planmsg`);
* ``time_from_start`` not strictly increasing, or above
  :data:`MAX_TIME_FROM_START`;
* a joint velocity above its limit x :data:`VELOCITY_TOLERANCE`, implied by
  consecutive points (``|dq| / dt``), given at a point, or reached anywhere along
  the interpolation between points (ros2_control's rule, sampled
  :data:`SAMPLES_PER_SEGMENT` times per segment plus the ends).

Accelerations are not refused (the scene's acceleration limits are planning
defaults, not hardware limits).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..planfile.interp import Interpolation
from ..planfile.plan import MotionPlan, Plan
from .limits import LimitError, Limits, joint_limits

__all__ = [
    "MAX_TIME_FROM_START",
    "SAMPLES_PER_SEGMENT",
    "VELOCITY_TOLERANCE",
    "TimedPlanRefusal",
    "check_timed_motion",
    "validate_timed_plan",
]

#: Largest ``time_from_start`` (s) of any point of an executed motion (one hour).
MAX_TIME_FROM_START = 3600.0
#: An executed joint velocity may exceed the URDF limit by this factor at most.
VELOCITY_TOLERANCE = 1.05
#: Samples per segment at which the interpolated velocity is checked.
SAMPLES_PER_SEGMENT = 32


def check_timed_motion(
    motion: MotionPlan,
    limits: Limits,
    max_time: float = MAX_TIME_FROM_START,
    velocity_tolerance: float = VELOCITY_TOLERANCE,
) -> tuple[int | None, str | None]:
    """``(None, None)`` when ``motion`` may be executed, else ``(point index, message)``.

    ``limits`` are those of ``motion.variables`` (unscaled: the check is about
    the robot, not the plan's speed).
    """
    names = motion.variables
    w = motion.waypoints
    if not np.isfinite(w).all():
        i, j = (int(x) for x in np.argwhere(~np.isfinite(w))[0])
        return i, f"point {i}: position of {names[j]} is not finite ({w[i, j]})"
    for label, arr in (("velocity", motion.velocities), ("acceleration", motion.accelerations)):
        if arr is not None and not np.isfinite(arr).all():
            i, j = (int(x) for x in np.argwhere(~np.isfinite(arr))[0])
            return i, f"point {i}: {label} of {names[j]} is not finite ({arr[i, j]})"
    t = motion.times
    if t is None or len(t) < 2:
        return None, None
    if not np.isfinite(t).all():
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        return i, f"point {i}: time_from_start is not finite"
    d = np.diff(t)
    if (d <= 0).any():
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        return i, f"point {i}: time_from_start {t[i]:.9g} s is not after point {i - 1}'s {t[i - 1]:.9g} s"
    if t[-1] > max_time:
        i = int(np.flatnonzero(t > max_time)[0])
        return i, f"point {i}: time_from_start {t[i]:.6g} s is above the maximum {max_time:g} s"
    vmax = limits.velocity * velocity_tolerance
    # implied by consecutive points
    implied = np.abs(np.diff(w, axis=0)) / d[:, None]
    bad = np.argwhere(implied > vmax)
    if bad.size:
        s, j = (int(x) for x in bad[0])
        return s + 1, (
            f"point {s + 1}: {names[j]} moves {abs(w[s + 1, j] - w[s, j]):.6g} in {d[s]:.6g} s after point {s} "
            f"({implied[s, j]:.6g}/s), above its velocity limit {limits.velocity[j]:g}/s x {velocity_tolerance:g}"
        )
    it = Interpolation(t, w, motion.velocities, motion.accelerations)
    if motion.velocities is not None:
        bad = np.argwhere(np.abs(motion.velocities) > vmax)
        if bad.size:
            i, j = (int(x) for x in bad[0])
            return i, (
                f"point {i}: velocity of {names[j]} is {motion.velocities[i, j]:.6g}/s, above its limit "
                f"{limits.velocity[j]:g}/s x {velocity_tolerance:g}"
            )
        for s in range(it.n_segments):
            _, _, qd, _ = it.segment_samples(s, SAMPLES_PER_SEGMENT)
            peak = np.max(np.abs(qd), axis=0)
            over = np.flatnonzero(peak > vmax)
            if over.size:
                j = int(over[0])
                return s + 1, (
                    f"between points {s} and {s + 1}: {names[j]} reaches {peak[j]:.6g}/s on the {it.kind} "
                    f"interpolation, above its velocity limit {limits.velocity[j]:g}/s x {velocity_tolerance:g}"
                )
    return None, None


@dataclass(frozen=True)
class TimedPlanRefusal:
    """Why a plan may not be executed: ``message`` names op, point, joint and limit."""

    op_index: int
    waypoint_index: int | None
    message: str


def validate_timed_plan(
    scene,
    plan: Plan,
    max_time: float = MAX_TIME_FROM_START,
    velocity_tolerance: float = VELOCITY_TOLERANCE,
) -> TimedPlanRefusal | None:
    """The first timed motion of ``plan`` that :func:`check_timed_motion` refuses (or whose
    joints have no limits), as a :class:`TimedPlanRefusal`; None when every timed motion may run."""
    for i, op in enumerate(plan.ops):
        if not isinstance(op, MotionPlan) or op.times is None:
            continue
        try:
            lim = joint_limits(scene, op.variables)
        except LimitError as e:
            return TimedPlanRefusal(i, None, f"op {i}: {e}")
        point, why = check_timed_motion(op, lim, max_time, velocity_tolerance)
        if why is not None:
            return TimedPlanRefusal(i, point, f"op {i}: {why}")
    return None


def step_violations(
    names: tuple[str, ...] | list[str],
    q_prev: np.ndarray | None,
    q: np.ndarray,
    dt: float,
    velocity_limits: np.ndarray,
    velocity_tolerance: float = VELOCITY_TOLERANCE,
) -> list[str]:
    """Violations of one received state ``q`` after ``q_prev`` (``dt`` s earlier): non-finite
    values, and joint velocities implied by the step above the limit x tolerance (a monitor's
    check of a stream it does not produce; ``dt <= 0`` skips the velocity check)."""
    bad = np.flatnonzero(~np.isfinite(q))
    if bad.size:
        return [f"non-finite position of {', '.join(names[j] for j in bad)}"]
    if q_prev is None or not (dt > 0):
        return []
    v = np.abs(q - q_prev) / dt
    over = np.flatnonzero(v > velocity_limits * velocity_tolerance)
    return [
        f"velocity: {names[j]} moves {abs(q[j] - q_prev[j]):.6g} in {dt:.6g} s ({v[j]:.6g}/s), "
        f"above its limit {velocity_limits[j]:g}/s x {velocity_tolerance:g}"
        for j in over
    ]
