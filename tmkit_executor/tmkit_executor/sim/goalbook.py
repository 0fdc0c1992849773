"""The sim's running goals, between the callbacks that take them and the physics thread (ROS-free).

A :class:`Goal` is one ``FollowJointTrajectory`` (``kind`` ``"trajectory"``) or
``GripperCommand`` (``"grip"``) goal: its execute callback waits on :attr:`Goal.done` and reads
its feedback and outcome, the physics thread runs it.  :class:`GoalBook` is the physics thread's
side, one running goal of each kind, as ros2_control's controllers keep them: a new goal
preempts the running one of its kind (which aborts with ``INVALID_GOAL``, "preempted"), a
trajectory on the controller's topic preempts the running trajectory goal, a cancel holds the
joints where they are, and after every controller period :meth:`GoalBook.update` judges the
running goals (:mod:`.goals`), holding the arm on an abort.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from .goals import (
    CODES,
    INVALID_GOAL,
    ControllerTolerances,
    GoalError,
    GoalOutcome,
    GripGoal,
    GripStatus,
    TrajectoryGoal,
    start_goal,
)
from .robot import SimRobot

__all__ = ["Goal", "GoalBook"]


class Goal:
    """A FollowJointTrajectory or GripperCommand goal between its execute callback and the physics thread.

    ``request``: a trajectory goal's ``(Trajectory, path tolerances, goal tolerances, goal time)``,
    a grip goal's ``(position, max_effort)``."""

    def __init__(self, kind: str, request):
        self.kind = kind  # "trajectory" or "grip"
        self.request = request
        self.done = threading.Event()
        self.outcome: GoalOutcome | None = None
        self.status: GripStatus | None = None  # grip: the last status
        self.feedback = None  # trajectory: (stamp_ns, names, q_des, v_des, q, v)
        self.tracker: TrajectoryGoal | GripGoal | None = None
        self.cancel_sent = False

    def finish(self, outcome: GoalOutcome) -> None:
        if self.outcome is None:
            self.outcome = outcome
            self.done.set()


class GoalBook:
    """The running goals of ``sim`` (see the module docstring); every method runs on the physics
    thread.  ``tolerances``: the controller's defaults; ``stamp_ns_of(t)``: the stamp of simulated
    time ``t`` (the feedback's)."""

    def __init__(self, sim: SimRobot, tolerances: ControllerTolerances, stamp_ns_of: Callable[[float], int]):
        self.sim = sim
        self.tolerances = tolerances
        self.stamp_ns_of = stamp_ns_of
        self.active: Goal | None = None  # the running FollowJointTrajectory goal
        self.grip_active: Goal | None = None  # the running GripperCommand goal

    def start(self, g: Goal) -> None:
        """A new goal preempts the running one of its kind, then starts."""
        if g.kind == "trajectory":
            if self.active is not None:
                self.active.finish(GoalOutcome("aborted", INVALID_GOAL, "preempted by a new goal"))
                self.active = None
            traj, path, goal, goal_time = g.request
            try:
                g.tracker = start_goal(self.sim, traj, self.tolerances, path, goal, goal_time)
            except GoalError as e:
                g.finish(GoalOutcome("aborted", e.code, str(e)))
                return
            self.active = g
        else:
            if self.grip_active is not None:
                self.grip_active.finish(GoalOutcome("aborted", INVALID_GOAL, "preempted by a new goal"))
                self.grip_active = None
            position, effort = g.request
            self.sim.grip(position, effort)
            g.tracker = GripGoal(self.sim.grip_target(), self.sim.time)
            self.grip_active = g

    def preempted_by_topic(self, topic: str) -> None:
        """A trajectory on the controller's ``topic`` (already commanded) replaces the running goal's."""
        if self.active is not None:
            self.active.finish(GoalOutcome("aborted", INVALID_GOAL, f"preempted by a trajectory on {topic}"))
            self.active = None

    def cancel(self, g: Goal) -> None:
        """Cancel ``g``: if it runs, its joints hold where they are."""
        if g is self.active:
            self.sim.hold_here(g.tracker.joint_names)
            self.active = None
        elif g is self.grip_active:
            self.sim.hold_gripper()
            self.grip_active = None
        g.finish(GoalOutcome("canceled", CODES["SUCCESSFUL"], "canceled"))

    def update(self) -> None:
        """After each controller period: judge the running goals."""
        t = self.sim.time
        g = self.active
        if g is not None:
            q, v = self.sim.positions(), self.sim.velocities()
            qd, vd = self.sim.desired(t)
            tr = g.tracker
            i = tr.indices
            g.feedback = (self.stamp_ns_of(t), tr.joint_names, qd[i], vd[i], q[i], v[i])
            out = tr.update(t, q, v, qd, vd)
            if out is not None:
                if out.status == "aborted":
                    self.sim.hold_here(tr.joint_names)  # as the controller does on an abort
                self.active = None
                g.finish(out)
        g = self.grip_active
        if g is not None:
            q, v, f = self.sim.gripper_state()
            g.status = g.tracker.update(t, q, v, f, self.sim.grip_moving())
            if g.tracker.done:
                self.grip_active = None
                g.finish(GoalOutcome("succeeded", CODES["SUCCESSFUL"], "stalled" if g.status.stalled else "reached"))

    def end_all(self, message: str) -> None:
        """The running goals end (aborted, ``message``): the sim stops."""
        for g in (self.active, self.grip_active):
            if g is not None:
                g.finish(GoalOutcome("aborted", INVALID_GOAL, message))
