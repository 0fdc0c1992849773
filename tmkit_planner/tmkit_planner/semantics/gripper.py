"""The gripper's own motions around a grasp (ROS-free).

TMKit's grasps are kinematic: a reparent puts the object under the end effector, and the
fingers never move.  A real gripper holds nothing that way.  When the scene's robot has
finger joints, the task-motion loop therefore puts a motion of the fingers alone before
each reparent that changes who holds an object:

* **grasp** (the object goes under a robot frame): the fingers close from where they are
  until they are :data:`CLOSE_CLEARANCE` from the object (the object's width along the
  closing direction, measured with coal on the scene's geometry, not assumed from a box
  size); then the reparent;
* **release** (the object goes under a frame that does not hang from the robot): the
  fingers open to the scene's start values (the open gripper); then the reparent.

The finger joints are the scene's joints outside the planning group that move a
``gripper_links`` link, mimic no other joint and have finite limits (the Panda's ``panda_finger_joint1``;
``panda_finger_joint2`` mimics it).  Each closes toward the limit farther from its start
value.  A controller or gripper driver that presses with a force (a real gripper, or
``tmkit node sim`` with ``grasp:=friction``) takes the closed value as the place where
the fingers meet the object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..checker import Checker
from ..planfile.plan import MotionPlan
from ..scene import SceneModel, SceneState
from ..scene.spec import WORLD

__all__ = ["CLOSE_CLEARANCE", "GripError", "Gripper", "gripper_of", "holds"]

#: Distance (m) the closed fingers keep from the object they grasp: the plan's fingers
#: stop this close; pressing further is the gripper's (force-controlled) business.
CLOSE_CLEARANCE = 1e-4
#: How a user turns finger motions off, named where a grasp cannot close.
KINEMATIC_GRASPS_HINT = (
    "`tmkit plan --kinematic-grasps` (the planner node's gripper_motions:=false, TampOptions(gripper_motions=False))"
)
#: Bisection steps on the closing fraction (2^-30 of the finger travel).
_STEPS = 30


class GripError(RuntimeError):
    """The gripper cannot close on the object (it closes on nothing, or it is already too wide)."""


@dataclass(frozen=True)
class Gripper:
    """The finger joints of a scene's robot (see the module docstring)."""

    scene: SceneModel
    variables: tuple[str, ...]
    indices: np.ndarray
    open_q: np.ndarray
    closed_q: np.ndarray
    links: frozenset[str]

    def _at(self, q: np.ndarray, s: float) -> np.ndarray:
        out = np.array(q, dtype=np.float64, copy=True)
        out[self.indices] = self.open_q + s * (self.closed_q - self.open_q)
        return self.scene.apply_mimics(out, self.indices)

    def close_on(self, checker: Checker, q: np.ndarray, state: SceneState, frame: str) -> np.ndarray:
        """``q`` with the fingers closed on ``frame`` (:data:`CLOSE_CLEARANCE` from it)."""
        obj = frozenset([frame])

        def gap(s: float) -> float:
            return checker.distance_between(self._at(q, s), self.links, obj, state)

        here = np.asarray(q, dtype=np.float64)[self.indices]
        span = self.closed_q - self.open_q
        with np.errstate(divide="ignore", invalid="ignore"):
            fr = np.where(span != 0, (here - self.open_q) / span, 0.0)
        lo = float(np.clip(fr.max(initial=0.0), 0.0, 1.0))  # from where the fingers are now
        d0 = gap(lo)
        if d0 <= CLOSE_CLEARANCE:
            raise GripError(
                f"the fingers touch {frame} before closing ({d0 * 1000:.2f} mm): it is too wide for the gripper"
            )
        d1 = gap(1.0)
        if d1 > CLOSE_CLEARANCE:
            raise GripError(
                f"the gripper closes on nothing: fully closed, its fingers are {d1 * 1000:.1f} mm from {frame} "
                f"(finger joints {', '.join(self.variables)}); plan without finger motions, the object "
                f"attached where the grasp frame holds it, with {KINEMATIC_GRASPS_HINT}, or move the grasp "
                "frame (the scene's end_effector tool frame) between the fingers"
            )
        hi = 1.0
        for _ in range(_STEPS):
            mid = 0.5 * (lo + hi)
            if gap(mid) > CLOSE_CLEARANCE:
                lo = mid
            else:
                hi = mid
        return self._at(q, lo)

    def opened(self, q: np.ndarray) -> np.ndarray:
        """``q`` with the fingers at their open (start) values."""
        return self._at(q, 0.0)

    def motion(self, q_from: np.ndarray, q_to: np.ndarray) -> MotionPlan | None:
        """The straight finger motion from ``q_from`` to ``q_to``; None when they do not move."""
        a, b = np.asarray(q_from)[self.indices], np.asarray(q_to)[self.indices]
        if np.array_equal(a, b):
            return None
        return MotionPlan(self.variables, np.stack([a, b]))


def gripper_of(scene: SceneModel) -> Gripper | None:
    """The finger joints of ``scene``'s robot, or None when it has none."""
    model = scene.model
    group = set(scene.group)
    mimic_of = {scene.joint_names[m.index]: scene.joint_names[m.master] for m in scene.mimics}
    moved: dict[str, set[str]] = {}
    for link in sorted(scene.gripper_links):
        if not model.existFrame(link, pin.FrameType.BODY):
            continue
        f = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        if f.type != pin.FrameType.BODY:
            continue
        joint = model.names[f.parentJoint]
        if joint in group or joint not in scene.joint_names:
            continue
        moved.setdefault(mimic_of.get(joint, joint), set()).add(link)
    # a finger needs a closed end to close toward: a joint without finite limits (continuous) is none
    lo, hi = np.asarray(scene.lower), np.asarray(scene.upper)
    moved = {
        j: ls for j, ls in moved.items() if np.isfinite(lo[scene.joint_names.index(j)] + hi[scene.joint_names.index(j)])
    }
    if not moved:
        return None
    names = tuple(n for n in scene.joint_names if n in moved)
    idx = scene.variable_indices(list(names))
    start = np.asarray(scene.start_q, dtype=np.float64)[idx]
    lower, upper = np.asarray(scene.lower)[idx], np.asarray(scene.upper)[idx]
    closed = np.where(np.abs(start - lower) >= np.abs(upper - start), lower, upper)
    links = frozenset().union(*moved.values())
    return Gripper(scene, names, np.asarray(idx, dtype=np.intp), start, closed, links)


def holds(scene: SceneModel, state: SceneState, frame: str) -> bool:
    """True when ``frame`` is a robot frame or hangs from one in ``state``."""
    cur = frame
    while cur in scene.frames:
        cur = state.parent(cur)
    return cur != WORLD
