"""A :class:`~tmkit_executor.controller.link.RobotLink` to a :class:`SimRobot` in the same process (ROS-free).

:class:`LockstepLink` steps the physics as the runner asks for states: one controller
period (``rate``) per state, so a run is exact and as fast as the physics computes, with
the simulated clock as the only clock.  Tests and benchmarks use it to drive the real
controller logic against the real MuJoCo robot without DDS.  ``connected = False`` is a
controller nobody listens to; ``muted = True`` a robot whose states stop coming.  Where the
scene's gripper has a controller of its own, :meth:`LockstepLink.grip` runs a
:class:`~.goals.GripGoal` on the robot as the sim node's GripperCommand action does.

It is registered as the controller interface ``sim`` (made on a :class:`SimRobot`:
``create_link("sim", robot, scene, controller, rate=250.0)``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..controller.link import GripResult, Measured, register_link
from .goals import GripGoal
from .robot import SimRobot, Trajectory

__all__ = ["LockstepLink"]


class LockstepLink:
    """See the module docstring; ``sent`` lists every trajectory sent (holds too)."""

    def __init__(self, robot: SimRobot, rate: float = 250.0):
        self.robot = robot
        self.rate = float(rate)
        self.steps = max(1, int(round(1.0 / (rate * robot.m.opt.timestep))))
        self.connected = True
        self.muted = False
        self.sent: list[Trajectory] = []
        self.on_state = None  # called with each Measured (tests inject faults from it)
        self.grips: list[tuple[float, float]] = []  # every gripper goal: (position, max_effort)
        self._grip: GripGoal | None = None
        self._grip_result: GripResult | None = None
        self._seq = 0
        self._latest = self._measure()

    def _measure(self) -> Measured:
        self._seq += 1
        return Measured(self.robot.positions(), self.now_ns(), self._seq)

    def now_ns(self) -> int:
        return int(round(self.robot.time * 1e9))

    def ready(self) -> str | None:
        return None if self.connected else "no subscriber on joint_trajectory_controller/joint_trajectory"

    def latest(self) -> Measured | None:
        return self._latest

    def wait_state(self, after_seq: int, timeout: float) -> Measured | None:
        if self._latest.seq > after_seq:
            return self._latest
        if self.muted:
            self.robot.step(max(1, int(round(timeout / self.robot.m.opt.timestep))))
            return None
        self.robot.step(self.steps)
        self._latest = self._measure()
        if self._grip is not None:
            q, v, f = self.robot.gripper_state()
            st = self._grip.update(self.robot.time, q, v, f, self.robot.grip_moving())
            if self._grip.done:
                self._grip = None
                self._grip_result = GripResult("succeeded", st.position, st.effort, st.stalled, st.reached_goal)
        if self.on_state is not None:
            self.on_state(self._latest)
        return self._latest

    def send(self, joint_names: Sequence[str], times, positions, velocities, accelerations, start_ns: int) -> None:
        t = Trajectory(
            tuple(joint_names),
            np.asarray(times, dtype=np.float64),
            np.asarray(positions, dtype=np.float64),
            None if velocities is None else np.asarray(velocities, dtype=np.float64),
            None if accelerations is None else np.asarray(accelerations, dtype=np.float64),
            start_time=start_ns * 1e-9,
        )
        self.sent.append(t)
        self.robot.command(t)

    def hold(self, joint_names: Sequence[str], positions) -> None:
        q = np.asarray(positions, dtype=np.float64)[None, :]
        t = Trajectory(tuple(joint_names), np.zeros(1), q, np.zeros_like(q))
        self.sent.append(t)
        self.robot.command(t)

    def motion_failed(self) -> str | None:
        return None

    def grip(self, position: float, max_effort: float) -> None:
        self.grips.append((float(position), float(max_effort)))
        self.robot.grip(position, max_effort)
        self._grip = GripGoal(position, self.robot.time)
        self._grip_result = None

    def grip_result(self) -> GripResult | None:
        return self._grip_result

    def cancel_grip(self) -> None:
        if self._grip is not None:
            self.robot.hold_gripper()
            q, _, f = self.robot.gripper_state()
            self._grip = None
            self._grip_result = GripResult("canceled", q, f)


def _sim_link(robot: SimRobot, scene=None, controller: str = "", rate: float = 250.0) -> LockstepLink:
    return LockstepLink(robot, rate)


register_link("sim", _sim_link, host="robot", summary="a SimRobot in the same process, stepped in lockstep")
