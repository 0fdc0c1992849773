"""Controller mode's gripper path: a gripper with a controller of its own (``robot.gripper_controller``).

Such a gripper's joints are not the arm controller's.  A motion of its joints alone becomes one
``control_msgs/action/GripperCommand`` goal (:meth:`RobotLink.grip
<tmkit_executor.controller.link.RobotLink.grip>`): :class:`GripperPath` waits for its result,
then for the measured fingers within the goal tolerance, while the other joints must hold
within their path tolerance (ROS-free).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tmkit_planner.scene import SceneModel

from ..stream import Schedule, StreamProgress, StreamStatus
from .link import GripResult, Measured, RobotLink
from .settings import ControllerSettings
from .tracking import Stop, worst

__all__ = ["GripperPath", "OwnGripper", "own_gripper"]


@dataclass(frozen=True)
class OwnGripper:
    """A gripper with a controller of its own (the scene's ``robot.gripper_controller``): one finger
    joint (others mimic it) driven by a ``control_msgs/action/GripperCommand`` action named
    ``action``, whose goals carry the joint's position and ``max_effort``."""

    action: str
    joint: str
    index: int
    #: the joints that move with it (the finger joint and those mimicking it), scene indices
    indices: tuple[int, ...]
    max_effort: float
    lower: float
    upper: float
    max_velocity: float


def own_gripper(scene: SceneModel) -> OwnGripper | None:
    """The scene's gripper when ``robot.gripper_controller`` says it has its own controller, else None.

    Raises ValueError when the robot has no finger joint for it, or more than one (a
    GripperCommand moves one joint; others must mimic it)."""
    spec = getattr(scene.spec.robot, "gripper_controller", None)
    if spec is None:
        return None
    from tmkit_planner.semantics.gripper import gripper_of

    where = f"{scene.filename}: robot.gripper_controller"
    g = gripper_of(scene)
    if g is None:
        raise ValueError(
            f"{where}: the robot has no finger joint (a joint outside the group that moves a gripper_links "
            "link, with finite limits)"
        )
    if len(g.variables) != 1:
        raise ValueError(
            f"{where}: a GripperCommand moves one joint, the gripper has {len(g.variables)} "
            f"({', '.join(g.variables)}); the others must mimic one of them"
        )
    joint = g.variables[0]
    i = scene.joint_names.index(joint)
    moved = (i, *sorted(m.index for m in scene.mimics if m.master == i))
    effort = float(scene.model.effortLimit[scene.model.joints[scene.model.getJointId(joint)].idx_v])
    if spec.max_effort is not None:
        effort = float(spec.max_effort)
    vmax = float(scene.model.velocityLimit[scene.model.joints[scene.model.getJointId(joint)].idx_v])
    return OwnGripper(
        action=spec.action,
        joint=joint,
        index=i,
        indices=moved,
        max_effort=effort,
        lower=float(scene.lower[i]),
        upper=float(scene.upper[i]),
        max_velocity=vmax if math.isfinite(vmax) and vmax > 0 else 0.1,
    )


class GripperPath:
    """The gripper's own motions on ``scene`` (see the module docstring); without a
    ``robot.gripper_controller`` it moves nothing (:attr:`joints` is empty)."""

    def __init__(self, scene: SceneModel):
        self.names = scene.joint_names
        self.gripper = own_gripper(scene)
        #: the joints the gripper's controller moves (not the arm controller's)
        self.joints = frozenset(self.names[i] for i in self.gripper.indices) if self.gripper else frozenset()
        #: a gripper goal was sent and has no result yet
        self.active = False

    def moves(self, variables) -> bool:
        """Whether a motion of ``variables`` is the gripper's alone."""
        return bool(self.joints) and set(variables) <= self.joints

    def stop(self, link: RobotLink) -> None:
        """Cancel the running gripper goal, if any (the goal stopped)."""
        if self.active:
            link.cancel_grip()
            self.active = False

    def follow(
        self,
        link: RobotLink,
        span,
        s: ControllerSettings,
        meas: Measured,
        cancel: threading.Event | None,
        prog: StreamProgress,
        schedule: Schedule,
        log: Callable[[str, str], None],
    ) -> Measured:
        """Send the gripper's goal for ``span`` and follow it to its end; raises :class:`Stop`."""
        g = self.gripper
        assert g is not None
        names = self.names
        final = schedule.positions[span.last_tick]
        target = float(final[g.index])
        link.grip(target, g.max_effort)
        self.active = True
        others = np.ones(len(names), dtype=bool)
        others[list(g.indices)] = False
        deadline_ns = link.now_ns() + int((span.interpolation.duration + s.gripper_timeout) * 1e9)
        result: GripResult | None = None
        result_ns = 0
        prog.op_index = span.op_index
        while True:
            nxt = link.wait_state(meas.seq, s.feedback_timeout)
            if nxt is None:
                raise Stop(
                    StreamStatus.VIOLATION,
                    f"lost feedback: no joint_states from the robot for {s.feedback_timeout:g} s (feedback_timeout) "
                    f"during op {span.op_index}; the arm was told to hold",
                    span.first_tick,
                )
            meas = nxt
            prog.tick = span.first_tick + 1
            if cancel is not None and cancel.is_set():
                raise Stop(StreamStatus.CANCELLED, "cancelled", span.first_tick)
            err = np.where(others, np.abs(meas.q - span.q_base), 0.0)
            if (err > s.path_tolerance).any():
                j, e = worst(err, s.path_tolerance)
                raise Stop(
                    StreamStatus.VIOLATION,
                    f"path tolerance violated at op {span.op_index} while the gripper moves: {names[j]} is "
                    f"{e:.4f} rad from the plan (path_tolerance {s.path_tolerance[j]:g})",
                    span.first_tick,
                )
            now = link.now_ns()
            if result is None:
                result = link.grip_result()
                result_ns = now
            if result is None:
                if now > deadline_ns:
                    raise Stop(
                        StreamStatus.VIOLATION,
                        f"the gripper ({g.action}) did not finish op {span.op_index} within its planned "
                        f"{span.interpolation.duration:.2f} s plus {s.gripper_timeout:g} s",
                        span.first_tick,
                    )
                continue
            if result.status in ("rejected", "canceled"):
                self.active = False
                raise Stop(
                    StreamStatus.VIOLATION,
                    f"the gripper's controller ({g.action}) {result.status} the goal of op {span.op_index}",
                    span.first_tick,
                )
            self.active = False
            gerr = np.abs(meas.q - final)
            if (gerr <= s.goal_tolerance).all():
                if result.stalled:
                    log("info", f"op {span.op_index}: the gripper stalled at {result.position:.5f} (holding)")
                prog.tick = span.last_tick + 1
                return meas
            if (now - result_ns) * 1e-9 > s.goal_time_tolerance:
                j, e = worst(gerr, s.goal_tolerance)
                raise Stop(
                    StreamStatus.VIOLATION,
                    f"goal tolerance not reached at op {span.op_index}: the gripper ({g.action}) ended "
                    f"{result.status} at {result.position:.5f} (reached_goal {str(result.reached_goal).lower()}, "
                    f"stalled {str(result.stalled).lower()}), {names[j]} is {e:.4f} from the goal "
                    f"(goal_tolerance {s.goal_tolerance[j]:g})",
                    span.last_tick,
                )
