"""End-effector target poses for the task layer: top-down grasps and places (ROS-free).

* :func:`top_grasps` -- grasps of an object from above: the end effector's
  approach axis points down (world -z), the tool point sits at the centre of
  the object's top face (``depth`` below it, ``standoff`` above it for the
  pre-grasp), for every yaw the gripper allows (the object's horizontal face
  normals, filtered by the gripper's opening).
* :func:`place_poses` -- end-effector poses that put a held object on top of a
  surface or another object (centred, or offset), for the yaw choices.
* :func:`object_top` -- top-face centre, height and horizontal axes of a frame's
  geometry in the world.

Conventions (the Panda's ``panda_hand_tcp`` and the UR's ``tool0``): the
approach axis is the end-effector frame's +z, the fingers close along its +y.
Other grippers: pass a :class:`GripperSpec`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..checker.core import Checker
from ..scene.model import SceneModel
from ..scene.spec import WORLD
from ..scene.state import SceneState

__all__ = [
    "Grasp",
    "GripperSpec",
    "ObjectTop",
    "gripper_for",
    "object_top",
    "place_poses",
    "top_down_rotation",
    "top_grasps",
]

_Z = np.array([0.0, 0.0, 1.0])
_UPRIGHT_COS = math.cos(math.radians(5.0))


@dataclass(frozen=True)
class GripperSpec:
    """Geometry of the gripper at the end-effector frame.

    ``approach_axis`` (unit, in the end-effector frame) points from the tool
    toward the object; ``closing_axis`` (unit, orthogonal to it) is the
    direction the fingers close along; ``max_opening`` (m) the widest object
    the fingers take (None: no limit, e.g. a suction cup).
    """

    approach_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    closing_axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    max_opening: float | None = None

    def __post_init__(self) -> None:
        a, c = np.asarray(self.approach_axis, float), np.asarray(self.closing_axis, float)
        if a.shape != (3,) or c.shape != (3,) or abs(np.linalg.norm(a) - 1) > 1e-6 or abs(np.linalg.norm(c) - 1) > 1e-6:
            raise ValueError("GripperSpec axes must be unit 3-vectors")
        if abs(float(a @ c)) > 1e-6:
            raise ValueError("GripperSpec.approach_axis and closing_axis must be orthogonal")
        if self.max_opening is not None and not self.max_opening > 0:
            raise ValueError(f"GripperSpec.max_opening must be positive or None, got {self.max_opening!r}")


def gripper_for(scene: SceneModel) -> GripperSpec:
    """The gripper of a scene: approach +z, closing +y, opening from the finger joints.

    The opening is the sum of the upper limits of the prismatic joints that
    move the scene's ``gripper_links`` (the Panda: 2 x 0.04 m); without such
    joints the opening is unlimited (a flange or suction cup).
    """
    model = scene.model
    opening = 0.0
    seen: set[int] = set()
    for fname in scene.gripper_links:
        j = int(model.frames[scene.robot_frame_id(fname)].parentJoint)
        if j == 0 or j in seen or not model.joints[j].shortname().startswith("JointModelP"):
            continue
        seen.add(j)
        opening += float(scene.upper[scene.joint_index(model.names[j])])
    return GripperSpec(max_opening=opening if opening > 0 else None)


@dataclass(frozen=True)
class ObjectTop:
    """Top face of a frame's geometry in the world.

    ``center`` is the centre of the top face, ``half_height`` the distance
    from the frame origin up to it, ``axes`` the horizontal directions (unit,
    world) of the geometry's side faces with the object's ``widths`` along
    them (empty for round objects: any direction).
    """

    center: np.ndarray
    half_height: float
    axes: tuple[np.ndarray, ...]
    widths: tuple[float, ...]
    round: bool


def _half_height_and_axes(
    kind: str, R: np.ndarray, spec
) -> tuple[float, tuple[np.ndarray, ...], tuple[float, ...], bool]:
    if kind == "box":
        size = np.asarray(spec.size, dtype=float)
        up = int(np.argmax(np.abs(R[2, :])))
        if abs(R[2, up]) < _UPRIGHT_COS:
            raise ValueError("the box does not rest on a face (no axis within 5 degrees of vertical)")
        others = [i for i in range(3) if i != up]
        axes = []
        for i in others:
            a = R[:, i].copy()
            a[2] = 0.0
            axes.append(a / np.linalg.norm(a))
        return 0.5 * float(size[up]), tuple(axes), tuple(float(size[i]) for i in others), False
    if kind == "cylinder":
        if abs(R[2, 2]) < _UPRIGHT_COS:
            raise ValueError("the cylinder is not upright")
        return 0.5 * float(spec.length), (), (2.0 * float(spec.radius),), True
    if kind == "sphere":
        return float(spec.radius), (), (2.0 * float(spec.radius),), True
    raise ValueError(f"no top face for geometry type {kind!r} (supported: box, cylinder, sphere)")


def object_top(checker: Checker, name: str, q: np.ndarray, state: SceneState | None = None) -> ObjectTop:
    """The top face of environment frame ``name`` at configuration ``q``."""
    scene = checker.scene
    if name not in scene.frames:
        raise ValueError(f"{name!r} is not an environment frame; frames: {', '.join(scene.frames)}")
    geom = scene.frames[name].geometry
    if geom is None:
        raise ValueError(f"frame {name!r} has no geometry, so it has no top face")
    T = checker.frame_pose(name, q, state)
    R = T.rotation
    try:
        h, axes, widths, rnd = _half_height_and_axes(geom.kind, R, geom)
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None
    return ObjectTop(T.translation + h * _Z, h, axes, widths, rnd)


def top_down_rotation(yaw: float, gripper: GripperSpec | None = None) -> np.ndarray:
    """End-effector rotation with the approach axis down and the closing axis at ``yaw``.

    ``yaw`` is the world angle (about +z) of the closing axis.
    """
    g = gripper or GripperSpec()
    a = np.asarray(g.approach_axis, float)
    c = np.asarray(g.closing_axis, float)
    E = np.column_stack([c, a, np.cross(c, a)])  # end-effector frame basis
    d = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    down = -_Z
    W = np.column_stack([d, down, np.cross(d, down)])  # where it must go in the world
    return W @ E.T


@dataclass(frozen=True)
class Grasp:
    """A grasp: end-effector ``pose`` (world), ``pregrasp`` pose (``standoff`` above
    along the approach axis), the ``yaw`` of the closing axis and the object
    ``width`` between the fingers."""

    object: str
    pose: pin.SE3
    pregrasp: pin.SE3
    yaw: float
    width: float


def _yaw_of(v: np.ndarray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _current_yaw(checker: Checker, q: np.ndarray, gripper: GripperSpec) -> float:
    """World yaw of the end effector's closing axis at ``q``."""
    T = checker.frame_pose(checker.scene.end_effector, q)
    return _yaw_of(T.rotation @ np.asarray(gripper.closing_axis, float))


def top_grasps(
    checker: Checker,
    obj: str,
    q: np.ndarray,
    state: SceneState | None = None,
    *,
    depth: float = 0.0,
    standoff: float = 0.1,
    gripper: GripperSpec | None = None,
    round_yaws: int = 8,
) -> list[Grasp]:
    """Top-down grasps of ``obj``, the yaw closest to the current end effector's first.

    The tool point is ``depth`` (m) below the centre of the object's top face
    (0: at the top face); the pre-grasp is ``standoff`` (m) above the grasp.
    A box gives up to four yaws (closing along either pair of side faces, two
    ways each), dropped when its width exceeds the gripper's opening; round
    objects give ``round_yaws`` evenly spaced yaws.  Raises ``ValueError`` for
    objects without a top face, too wide for the gripper, or not upright.
    """
    scene = checker.scene
    g = gripper or gripper_for(scene)
    top = object_top(checker, obj, q, state)
    yaws: list[tuple[float, float]] = []
    if top.round:
        w = top.widths[0]
        if g.max_opening is None or w <= g.max_opening:
            yaws = [(2 * math.pi * k / round_yaws, w) for k in range(round_yaws)]
    else:
        for axis, w in zip(top.axes, top.widths, strict=True):
            if g.max_opening is None or w <= g.max_opening:
                y = _yaw_of(axis)
                yaws += [(y, w), (y + math.pi, w)]
    if not yaws:
        raise ValueError(
            f"{obj} is wider ({', '.join(f'{w:g}' for w in top.widths)} m) than the gripper opens ({g.max_opening:g} m)"
        )
    cur = _current_yaw(checker, q, g)
    yaws.sort(key=lambda yw: abs(_wrap(yw[0] - cur)))
    a_world = -_Z
    out: list[Grasp] = []
    for y, w in yaws:
        R = top_down_rotation(_wrap(y), g)
        p = top.center + depth * a_world
        pose = pin.SE3(R, p)
        pre = pin.SE3(R, p - standoff * a_world)
        out.append(Grasp(obj, pose, pre, _wrap(y), w))
    return out


def place_poses(
    checker: Checker,
    obj: str,
    support: str,
    q: np.ndarray,
    state: SceneState,
    *,
    offset: Sequence[float] = (0.0, 0.0),
    gap: float = 0.0,
    standoff: float = 0.0,
    yaws: Sequence[float] | None = None,
) -> list[pin.SE3]:
    """End-effector poses that set the held ``obj`` down on top of ``support``.

    ``obj`` must hang from the robot in ``state`` (after a grasp reparent);
    its pose relative to the end effector is kept.  The object ends upright
    (its current tilt kept) with its bottom ``gap`` (m) above the centre of the
    support's top face plus the world ``offset`` (dx, dy); ``standoff`` lifts
    the whole pose (a pre-place).  Yaw choices: ``yaws`` (world yaw deltas
    applied to the object) or, by default, quarter turns aligned with the
    support (stackable objects) or with the object itself (surfaces), the
    smallest rotation first.
    """
    scene = checker.scene
    if obj not in scene.frames:
        raise ValueError(f"{obj!r} is not an environment frame")
    # the object must hang from the robot
    cur = obj
    while cur in scene.frames:
        cur = state.parent(cur)
    if cur == WORLD:
        raise ValueError(f"{obj} is not held by the robot (its frame chain ends at world); reparent it first")
    if support == obj:
        raise ValueError("an object cannot be placed on itself")
    T_ee = checker.frame_pose(scene.end_effector, q, state)
    T_obj = checker.frame_pose(obj, q, state)
    obj_in_ee = T_ee.actInv(T_obj)
    sup_top = object_top(checker, support, q, state)
    geom = scene.frames[obj].geometry
    if geom is None:
        raise ValueError(f"frame {obj!r} has no geometry")
    R0 = T_obj.rotation
    obj_yaw = _yaw_of(R0[:, int(np.argmin(np.abs(R0[2, :])))])
    if yaws is None:
        ref = _yaw_of(sup_top.axes[0]) if sup_top.axes and "stackable" in scene.frames[support].types else obj_yaw
        base = _wrap(ref - obj_yaw)
        # a quarter-turn set: alignments equivalent modulo pi/2 for the object
        cands = sorted((_wrap(base + k * math.pi / 2) for k in range(4)), key=abs)
    else:
        cands = [float(y) for y in yaws]
    off = np.asarray(offset, dtype=float).reshape(-1)
    if off.shape != (2,):
        raise ValueError(f"offset must be (dx, dy), got {list(off)}")
    out: list[pin.SE3] = []
    for dy in cands:
        Rz = pin.utils.rotate("z", dy)
        R = Rz @ R0
        h, _, _, _ = _half_height_and_axes(geom.kind, R, geom)
        p = sup_top.center + np.array([off[0], off[1], h + gap + standoff])
        T_target = pin.SE3(R, p)
        out.append(T_target * obj_in_ee.inverse())
    return out
