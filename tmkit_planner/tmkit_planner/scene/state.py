"""The scene-graph state: each environment frame's parent and pose (a small immutable value)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import pinocchio as pin

from .spec import pose_to_xyzquat, xyzquat_to_pose


@dataclass(frozen=True)
class SceneState:
    """The scene-graph state: each environment frame's parent and pose in it.

    A small immutable, hashable value; a planner branches it by keeping old
    states around.  ``names``/``parents``/``poses`` are aligned (scene-file
    frame order); poses are ``(x, y, z, qx, qy, qz, qw)`` in the parent frame.
    ``grasped_from`` maps each object currently held by the robot to the frame
    it was taken from (its support at the moment of the grasp), which it may
    keep touching until it is placed.
    """

    names: tuple[str, ...]
    parents: tuple[str, ...]
    poses: tuple[tuple[float, ...], ...]
    grasped_from: tuple[tuple[str, str], ...] = ()

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no environment frame {name!r}") from None

    def parent(self, name: str) -> str:
        """Current parent of environment frame ``name``."""
        return self.parents[self.index(name)]

    def pose(self, name: str) -> pin.SE3:
        """Pose of environment frame ``name`` in its current parent."""
        return xyzquat_to_pose(self.poses[self.index(name)])

    def held_from(self, name: str) -> str | None:
        """The frame ``name`` was grasped from, or None when it is not held."""
        for obj, src in self.grasped_from:
            if obj == name:
                return src
        return None

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """``{frame: {"parent": ..., "pose": [x, y, z, qx, qy, qz, qw]}}``."""
        return {n: {"parent": p, "pose": list(x)} for n, p, x in zip(self.names, self.parents, self.poses, strict=True)}

    def with_parent(
        self,
        name: str,
        parent: str,
        pose_in_parent: pin.SE3 | Sequence[float],
        grasped_from: str | None = None,
    ) -> SceneState:
        """A copy with ``name`` under ``parent`` at ``pose_in_parent``.

        ``grasped_from`` records the support of a newly held object (None: the
        object is not held any more, e.g. placed).  No validation here; use
        :meth:`SceneModel.check_reparent` / :meth:`Checker.reparent`.
        """
        i = self.index(name)
        xq = (
            pose_to_xyzquat(pose_in_parent)
            if isinstance(pose_in_parent, pin.SE3)
            else tuple(float(v) for v in pose_in_parent)
        )
        parents = list(self.parents)
        poses = list(self.poses)
        parents[i] = parent
        poses[i] = xq
        grasps = tuple((o, s) for o, s in self.grasped_from if o != name)
        if grasped_from is not None:
            grasps = (*grasps, (name, grasped_from))
        return replace(self, parents=tuple(parents), poses=tuple(poses), grasped_from=grasps)
