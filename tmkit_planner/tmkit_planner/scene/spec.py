"""Parsed scene files: the spec dataclasses, frame constants and pose conversions (ROS-free)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

WORLD = "world"

#: Frame types a scene file may use.
FRAME_TYPES = frozenset({"surface", "moveable", "stackable"})

#: Default for ``contact_tolerance`` (m): penetration up to this depth between
#: a supported object and its support is touching, not a collision.
DEFAULT_CONTACT_TOLERANCE = 1e-3


def pose_to_xyzquat(pose: pin.SE3) -> tuple[float, ...]:
    """``(x, y, z, qx, qy, qz, qw)`` of an SE3, as plain floats (hashable)."""
    return tuple(float(v) for v in pin.SE3ToXYZQUAT(pose))


def xyzquat_to_pose(v: Sequence[float]) -> pin.SE3:
    """The SE3 of ``(x, y, z, qx, qy, qz, qw)``."""
    return pin.XYZQUATToSE3(np.asarray(v, dtype=np.float64))


IDENTITY_XYZQUAT = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class GeometrySpec:
    """Collision geometry of an environment frame, centred on the frame origin.

    ``kind`` is ``box`` (``size`` = full edge lengths x, y, z), ``cylinder``
    (``radius``, ``length`` along the frame's z axis), ``sphere`` (``radius``)
    or ``mesh`` (``mesh`` = absolute file path, ``scale`` per axis).
    ``color`` is RGBA in [0, 1].
    """

    kind: str
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None
    mesh: str | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)

    def make_shape(self) -> coal.CollisionGeometry:
        """A new coal collision geometry for this spec."""
        if self.kind == "box":
            assert self.size is not None
            return coal.Box(*self.size)
        if self.kind == "cylinder":
            assert self.radius is not None and self.length is not None
            return coal.Cylinder(self.radius, self.length)
        if self.kind == "sphere":
            assert self.radius is not None
            return coal.Sphere(self.radius)
        if self.kind == "mesh":
            assert self.mesh is not None
            loader = coal.MeshLoader()
            return loader.load(self.mesh, np.asarray(self.scale, dtype=np.float64))
        raise ValueError(f"unknown geometry kind {self.kind!r}")  # pragma: no cover


@dataclass(frozen=True)
class FrameSpec:
    """One environment frame of a scene file.

    ``pose`` is the pose in ``parent`` as ``(x, y, z, qx, qy, qz, qw)``;
    ``parent`` is ``world``, a robot frame (link) name or another frame's name.
    """

    name: str
    parent: str
    pose: tuple[float, ...] = IDENTITY_XYZQUAT
    geometry: GeometrySpec | None = None
    types: frozenset[str] = frozenset()
    index: int = 0  # position in the scene file's ``frames`` list

    @property
    def moveable(self) -> bool:
        return "moveable" in self.types


@dataclass(frozen=True)
class ToolFrameSpec:
    """A frame fixed to a robot link (``robot.tool_frames``).

    ``pose`` is the pose in ``parent`` as ``(x, y, z, qx, qy, qz, qw)``.
    """

    name: str
    parent: str
    pose: tuple[float, ...] = IDENTITY_XYZQUAT
    index: int = 0


#: ``robot.gripper_controller.action`` when not given: ros2_control's GripperActionController
#: named ``gripper_controller`` serves its action there.
DEFAULT_GRIPPER_ACTION = "gripper_controller/gripper_cmd"


@dataclass(frozen=True)
class GripperControllerSpec:
    """``robot.gripper_controller``: the gripper has a controller of its own, reached by a
    ``control_msgs/action/GripperCommand`` action named ``action`` (relative to the node's
    namespace); ``max_effort`` is the goals' ``max_effort`` (None: the finger joint's URDF effort limit)."""

    action: str = DEFAULT_GRIPPER_ACTION
    max_effort: float | None = None


@dataclass(frozen=True)
class RobotSpec:
    """The robot of a scene file, with paths already resolved to files."""

    urdf: str
    srdf: str | None
    group: tuple[str, ...]
    end_effector: str
    gripper_links: tuple[str, ...]
    configurations: Mapping[str, Mapping[str, float]]
    start: str
    source: str = ""  # the ``robot.urdf`` text as written
    #: ``robot.limits`` as written: ``{"acceleration": v | {JOINT: v}, "jerk": ...}``
    #: (keys absent when not given; the defaults live in :mod:`tmkit_planner.trajectory.limits`).
    limits: Mapping[str, float | Mapping[str, float]] = field(default_factory=dict)
    #: ``robot.tool_frames``: frames fixed to robot links, added to the robot model (a grasp
    #: point such as ``end_effector_grasp`` the end effector may name).
    tool_frames: tuple[ToolFrameSpec, ...] = ()
    #: ``robot.gripper_controller`` (None: the fingers move with the arm's trajectory controller).
    gripper_controller: GripperControllerSpec | None = None


@dataclass(frozen=True)
class SceneSpec:
    """A parsed (not yet built) scene file."""

    name: str
    filename: str
    robot: RobotSpec
    frames: tuple[FrameSpec, ...]
    allowed_collisions: tuple[tuple[str, str], ...] = ()
    contact_tolerance: float = DEFAULT_CONTACT_TOLERANCE
    description: str = ""
