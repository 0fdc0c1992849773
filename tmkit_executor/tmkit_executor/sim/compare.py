"""How far the physical objects are from where the plan put them (ROS-free).

:func:`object_errors` compares every moveable object's pose in the simulated world with
its pose in the plan's world: the position error (m) and the tilt (the angle between the
two z axes, in degrees: a block that fell over tilts about 90 degrees).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from tmkit_planner.checker import Checker
from tmkit_planner.scene import SceneModel, xyzquat_to_pose
from tmkit_planner.scene.world import WorldState

__all__ = ["POSITION_TOLERANCE", "TILT_TOLERANCE_DEG", "ObjectError", "object_errors"]

#: Largest position error (m) of an object for the physical result to match the plan.
POSITION_TOLERANCE = 0.005
#: Largest tilt (degrees) of an object for the physical result to match the plan.
TILT_TOLERANCE_DEG = 2.0


@dataclass(frozen=True)
class ObjectError:
    name: str
    position_m: float
    tilt_deg: float

    @property
    def ok(self) -> bool:
        return self.position_m <= POSITION_TOLERANCE and self.tilt_deg <= TILT_TOLERANCE_DEG

    @property
    def fell(self) -> bool:
        return self.tilt_deg > 30.0


def object_errors(scene: SceneModel, planned: WorldState, simulated: WorldState) -> list[ObjectError]:
    """Errors of every moveable frame; ``simulated`` gives poses in ``world`` (``sim/world``)."""
    checker = Checker(scene)
    q = planned.configuration(scene)
    st = planned.scene_state(scene)
    out = []
    for name in scene.frames_of_type("moveable"):
        if name not in simulated.frames:
            continue
        want: pin.SE3 = checker.frame_pose(name, q, st)
        got = xyzquat_to_pose(simulated.poses[simulated.frames.index(name)])
        if simulated.parents[simulated.frames.index(name)] != "world":
            raise ValueError(f"simulated pose of {name} is not in world")
        pos = float(np.linalg.norm(got.translation - want.translation))
        cz = float(np.clip(np.dot(got.rotation[:, 2], want.rotation[:, 2]), -1.0, 1.0))
        out.append(ObjectError(name, pos, math.degrees(math.acos(cz))))
    return out
