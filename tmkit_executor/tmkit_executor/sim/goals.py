"""Action goals of the simulated controllers, judged state by state (ROS-free).

:class:`TrajectoryGoal` is one ``control_msgs/action/FollowJointTrajectory`` goal as
ros2_control's ``joint_trajectory_controller`` runs it:

* **tolerances** (:func:`resolve_tolerances`): each joint's path and goal tolerance
  (position, velocity) is the goal's entry for it, where the goal gives one; an entry of 0
  keeps the controller's default, -1 removes the check; a tolerance for a joint the
  trajectory does not name is an ``INVALID_GOAL``.  ``goal_time_tolerance`` 0 keeps the
  controller's default, whose 0 means "no limit".  The default goal velocity tolerance is
  the controller's ``stopped_velocity_tolerance``.
* **while the trajectory runs** every joint within its path tolerance of the desired state,
  else ``PATH_TOLERANCE_VIOLATED``;
* **after its end** every joint within its goal tolerance of the last point (``SUCCESSFUL``),
  by the end plus the goal time tolerance where that is not 0, else
  ``GOAL_TOLERANCE_VIOLATED``.

The acceleration tolerances are accepted and not checked (the sim measures no
accelerations, as a controller without acceleration state interfaces).

:class:`GripGoal` is one ``control_msgs/action/GripperCommand`` goal as ros2_control's
``GripperActionController`` runs it: done when the finger is within
:data:`GRIP_GOAL_TOLERANCE` of the goal (``reached_goal``), or when it has not moved faster
than :data:`STALL_VELOCITY` for :data:`STALL_TIMEOUT` seconds (``stalled``: the fingers
hold something); a stalled goal succeeds, as with the controller's ``allow_stalling``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CODES",
    "GOAL_TOLERANCE_VIOLATED",
    "GRIP_GOAL_TOLERANCE",
    "INVALID_GOAL",
    "INVALID_JOINTS",
    "OLD_HEADER_TIMESTAMP",
    "PATH_TOLERANCE_VIOLATED",
    "STALL_TIMEOUT",
    "STALL_VELOCITY",
    "SUCCESSFUL",
    "ControllerTolerances",
    "GoalError",
    "GoalOutcome",
    "GripGoal",
    "GripStatus",
    "TrajectoryGoal",
    "joint_values",
    "resolve_tolerances",
    "start_goal",
]

#: FollowJointTrajectory's result codes (control_msgs/action/FollowJointTrajectory)
SUCCESSFUL = 0
INVALID_GOAL = -1
INVALID_JOINTS = -2
OLD_HEADER_TIMESTAMP = -3
PATH_TOLERANCE_VIOLATED = -4
GOAL_TOLERANCE_VIOLATED = -5
CODES = {
    "SUCCESSFUL": SUCCESSFUL,
    "INVALID_GOAL": INVALID_GOAL,
    "INVALID_JOINTS": INVALID_JOINTS,
    "OLD_HEADER_TIMESTAMP": OLD_HEADER_TIMESTAMP,
    "PATH_TOLERANCE_VIOLATED": PATH_TOLERANCE_VIOLATED,
    "GOAL_TOLERANCE_VIOLATED": GOAL_TOLERANCE_VIOLATED,
}

#: The gripper's goal is reached this close (m or rad).
GRIP_GOAL_TOLERANCE = 1e-3
#: The finger stalls when it moves slower than this (m/s or rad/s) ...
STALL_VELOCITY = 1e-3
#: ... for this long (s).
STALL_TIMEOUT = 1.0


@dataclass(frozen=True)
class ControllerTolerances:
    """The controller's defaults (ros2_control's ``constraints`` parameters): per joint path and
    goal position tolerances (0: not checked), the goal velocity tolerance
    (``stopped_velocity_tolerance``) and ``goal_time`` (s; 0: no limit)."""

    path_position: Mapping[str, float]
    goal_position: Mapping[str, float]
    stopped_velocity: float = 0.01
    goal_time: float = 0.0


@dataclass(frozen=True)
class GoalOutcome:
    """How a goal ended: ``status`` ``succeeded``, ``aborted`` or ``canceled``; the result's
    ``error_code`` and ``error_string``."""

    status: str
    code: int
    message: str = ""


class GoalError(ValueError):
    """A goal the controller does not run; ``code`` is its result code."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Tolerances:
    """Resolved tolerances of one goal, per joint of its trajectory (0: not checked)."""

    path_position: np.ndarray
    path_velocity: np.ndarray
    goal_position: np.ndarray
    goal_velocity: np.ndarray
    goal_time: float


def _pick(given: float, default: float) -> float:
    if given == 0.0:
        return default
    if given < 0.0:
        return 0.0  # -1: erased, no check
    return given


def resolve_tolerances(
    joint_names: Sequence[str],
    defaults: ControllerTolerances,
    path: Sequence[tuple[str, float, float, float]] = (),
    goal: Sequence[tuple[str, float, float, float]] = (),
    goal_time: float = 0.0,
) -> Tolerances:
    """The goal's tolerances (``(name, position, velocity, acceleration)`` entries) over the
    controller's defaults; raises :class:`GoalError` (``INVALID_GOAL``) for an entry naming a
    joint the trajectory does not move, or a value that is not a number."""
    names = list(joint_names)
    k = len(names)
    pp = np.array([float(defaults.path_position.get(n, 0.0)) for n in names])
    pv = np.zeros(k)
    gp = np.array([float(defaults.goal_position.get(n, 0.0)) for n in names])
    gv = np.full(k, float(defaults.stopped_velocity))
    for what, entries, pos, vel in (("path", path, pp, pv), ("goal", goal, gp, gv)):
        for name, p, v, _a in entries:
            if name not in names:
                raise GoalError(
                    INVALID_GOAL, f"{what}_tolerance names joint {name!r}, which the trajectory does not move"
                )
            if not (math.isfinite(p) and math.isfinite(v)):
                raise GoalError(INVALID_GOAL, f"{what}_tolerance of {name} is not a number")
            j = names.index(name)
            pos[j] = _pick(p, pos[j])
            vel[j] = _pick(v, vel[j])
    if not math.isfinite(goal_time) or goal_time < 0:
        raise GoalError(INVALID_GOAL, f"goal_time_tolerance {goal_time} s is not a duration")
    return Tolerances(pp, pv, gp, gv, float(goal_time) if goal_time > 0 else float(defaults.goal_time))


class TrajectoryGoal:
    """One FollowJointTrajectory goal on a running trajectory (see the module docstring).

    ``joint_names``/``indices``: the trajectory's joints and their scene indices;
    ``end_time``: simulated time of its last point; ``final``: its last point."""

    def __init__(self, joint_names: Sequence[str], indices, end_time: float, final, tol: Tolerances):
        self.joint_names = tuple(joint_names)
        self.indices = np.asarray(indices, dtype=np.intp)
        self.end_time = float(end_time)
        self.final = np.asarray(final, dtype=np.float64)
        self.tol = tol
        self.outcome: GoalOutcome | None = None

    def _worst(self, err: np.ndarray, tol: np.ndarray) -> tuple[int, float, float] | None:
        bad = (tol > 0) & (err > tol)
        if not bad.any():
            return None
        j = int(np.argmax(np.where(bad, err / np.where(tol > 0, tol, 1.0), -1.0)))
        return j, float(err[j]), float(tol[j])

    def update(self, t: float, q, v, q_des, v_des) -> GoalOutcome | None:
        """Judge the measured state (``q``, ``v``: full configuration) at simulated time ``t``
        against the desired one; the outcome once the goal ends, else None."""
        if self.outcome is not None:
            return self.outcome
        i = self.indices
        qm, vm = np.asarray(q)[i], np.asarray(v)[i]
        if t < self.end_time:
            for what, err, tol in (
                ("position", np.abs(np.asarray(q_des)[i] - qm), self.tol.path_position),
                ("velocity", np.abs(np.asarray(v_des)[i] - vm), self.tol.path_velocity),
            ):
                w = self._worst(err, tol)
                if w is not None:
                    j, e, lim = w
                    self.outcome = GoalOutcome(
                        "aborted",
                        PATH_TOLERANCE_VIOLATED,
                        f"Aborted due to path tolerance violation: {self.joint_names[j]} {what} error {e:.6g} "
                        f"exceeds the tolerance {lim:g} at {t - self.end_time:+.3f} s from the trajectory's end",
                    )
                    return self.outcome
            return None
        perr = np.abs(self.final - qm)
        late = t - self.end_time
        w = self._worst(perr, self.tol.goal_position) or self._worst(np.abs(vm), self.tol.goal_velocity)
        if w is None:
            self.outcome = GoalOutcome("succeeded", SUCCESSFUL, "Goal successfully reached!")
            return self.outcome
        if self.tol.goal_time > 0 and late > self.tol.goal_time:
            j, e, lim = w
            what = "position" if self._worst(perr, self.tol.goal_position) is not None else "velocity"
            self.outcome = GoalOutcome(
                "aborted",
                GOAL_TOLERANCE_VIOLATED,
                f"Aborted due to goal tolerance violation: {self.joint_names[j]} {what} error {e:.6g} exceeds "
                f"the tolerance {lim:g} {late:.3f} s after the trajectory's end (goal_time_tolerance "
                f"{self.tol.goal_time:g} s)",
            )
            return self.outcome
        return None


@dataclass(frozen=True)
class GripStatus:
    """A GripperCommand feedback or result."""

    position: float
    effort: float
    stalled: bool
    reached_goal: bool


class GripGoal:
    """One GripperCommand goal (see the module docstring); ``target`` is where the finger goes."""

    def __init__(self, target: float, started: float):
        self.target = float(target)
        self.last_moving = float(started)
        self.done = False

    def update(self, t: float, position: float, velocity: float, effort: float, moving: bool) -> GripStatus:
        """The status at simulated time ``t``; ``moving``: the commanded motion is not over yet.
        Sets ``done`` when the goal has ended (reached or stalled)."""
        if moving or abs(velocity) > STALL_VELOCITY:
            self.last_moving = t
        reached = abs(position - self.target) <= GRIP_GOAL_TOLERANCE
        stalled = not reached and not moving and t - self.last_moving >= STALL_TIMEOUT
        self.done = (reached and not moving) or stalled
        return GripStatus(float(position), float(effort), bool(stalled), bool(reached))


def start_goal(
    robot,
    traj,
    defaults: ControllerTolerances,
    path: Sequence[tuple[str, float, float, float]] = (),
    goal: Sequence[tuple[str, float, float, float]] = (),
    goal_time: float = 0.0,
) -> TrajectoryGoal:
    """Command ``traj`` (a :class:`~.robot.Trajectory`) on ``robot`` (a :class:`~.robot.SimRobot`) as a
    FollowJointTrajectory goal; raises :class:`GoalError` with its result code (then nothing was
    commanded): ``INVALID_GOAL`` (no points, bad times or values, bad tolerances), ``INVALID_JOINTS``
    (joints the controller does not have), ``OLD_HEADER_TIMESTAMP`` (it would end before now)."""
    from .robot import TrajectoryError

    if len(traj.times) == 0:
        raise GoalError(INVALID_GOAL, "empty trajectory: a goal needs at least one point")
    tol = resolve_tolerances(traj.joint_names, defaults, path, goal, goal_time)
    now = robot.time
    if traj.start_time is not None and traj.start_time + float(np.max(traj.times)) < now:
        raise GoalError(
            OLD_HEADER_TIMESTAMP,
            f"the trajectory ends {now - traj.start_time - float(np.max(traj.times)):.3f} s in the past "
            "(header.stamp plus the last time_from_start is before now)",
        )
    try:
        robot.command(traj)
    except TrajectoryError as e:
        raise GoalError(CODES[e.code], str(e)) from None
    idx = [robot.scene.joint_names.index(n) for n in traj.joint_names]
    return TrajectoryGoal(traj.joint_names, idx, robot.end_time(), np.asarray(traj.positions)[-1], tol)


def joint_values(text: str, joint_names: Sequence[str], what: str) -> dict[str, float]:
    """``{joint: value}`` of ``"joint=value,joint=value"`` (values >= 0); raises ValueError naming
    ``what`` and the entry."""
    out: dict[str, float] = {}
    for item in (t.strip() for t in text.replace(";", ",").split(",")):
        if not item:
            continue
        name, sep, value = (x.strip() for x in item.partition("="))
        if not sep:
            raise ValueError(f"{what}: {item!r} is not joint=value")
        if name not in joint_names:
            raise ValueError(f"{what}: unknown joint {name!r}; joints: {', '.join(joint_names)}")
        try:
            v = float(value)
        except ValueError:
            raise ValueError(f"{what}: {name}: {value!r} is not a number") from None
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{what}: {name}: the tolerance must be >= 0, got {value}")
        out[name] = v
    return out
