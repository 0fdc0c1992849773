"""The world a plan assumes, and how it travels with the plan (ROS-free).

A plan is made for one world: its start configuration (the plan's start header, a
one-waypoint motion) and the place of every frame it touches.  The planner states
that world; the executor and ``tmkit check`` hold the plan to it before anything
moves (:func:`world_mismatches`).

* :func:`assumed_world` -- the frames a plan touches (the frames it reparents, the
  frames it puts them on, and the chains of parents above both in the start state),
  each with its parent and its pose in that parent, as a partial
  :class:`~.world.WorldState` (no joints: the start header holds them);
* :func:`header_text` -- that world as plan-file comment lines, which TMKit's own
  reader skips like any comment::

      # tmkit-world 3 panda_blocks
      # tmkit-frame block_c block_a 0 0 0.05 0 0 0 1

  (``tmkit-world VERSION [SCENE]``, then one ``tmkit-frame FRAME PARENT X Y Z QX QY
  QZ QW`` per frame, numbers in shortest round-trip form);
* :func:`read_header` -- the world of a plan file's leading comment block (None when
  it states none), with ``file:line`` errors;
* :func:`world_mismatches` -- what differs between the assumed world and the one held:
  a frame missing, a different parent, a pose off by more than the tolerances.

The message form is ``TaskMotionPlan.assumed_world`` (``tmkit_msgs/WorldState``; an
empty world, version 0 and no frames, states nothing).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .. import defaults
from ..planfile.plan import Plan, PlanFileError, Reparent
from .model import SceneModel
from .state import SceneState
from .world import WorldState

__all__ = [
    "WORLD_ANGLE_TOLERANCE",
    "WORLD_POSITION_TOLERANCE",
    "assumed_world",
    "header_text",
    "read_header",
    "touched_frames",
    "world_mismatches",
]

WORLD_POSITION_TOLERANCE = defaults.WORLD_POSITION_TOLERANCE
WORLD_ANGLE_TOLERANCE = defaults.WORLD_ANGLE_TOLERANCE

_WORLD_TAG = "tmkit-world"
_FRAME_TAG = "tmkit-frame"


def touched_frames(scene: SceneModel, plan: Plan, state: SceneState) -> list[str]:
    """Environment frames ``plan`` touches from ``state``, in the scene's order: every
    reparented frame and every environment frame it is put on, and all their parents
    up the tree (in ``state``) that are environment frames."""
    want: set[str] = set()
    for op in plan.ops:
        if isinstance(op, Reparent):
            for f in (op.frame, op.new_parent):
                cur = f
                while cur in scene.frames and cur not in want:
                    want.add(cur)
                    cur = state.parent(cur)
    return [f for f in state.names if f in want]


def assumed_world(scene: SceneModel, plan: Plan, state: SceneState, version: int) -> WorldState:
    """The world ``plan`` assumes when it starts in ``state`` of world ``version``
    (0: not a version of an executor's world, e.g. the scene file's start)."""
    frames = touched_frames(scene, plan, state)
    return WorldState(
        version=int(version),
        scene=scene.name,
        joint_names=(),
        positions=(),
        frames=tuple(frames),
        parents=tuple(state.parent(f) for f in frames),
        poses=tuple(tuple(float(x) for x in state.poses[state.index(f)]) for f in frames),
    )


def _num(x: float) -> str:
    t = repr(float(x))
    return t[:-2] if t.endswith(".0") else t


def header_text(world: WorldState) -> str:
    """The comment lines (without ``#``) that state ``world`` in a plan file."""
    head = f"{_WORLD_TAG} {int(world.version)}" + (f" {world.scene}" if world.scene else "")
    lines = [head]
    for f, p, x in zip(world.frames, world.parents, world.poses, strict=True):
        lines.append(f"{_FRAME_TAG} {f} {p} " + " ".join(_num(v) for v in x))
    return "\n".join(lines)


def read_header(text: str, filename: str = "<string>") -> WorldState | None:
    """The world stated by the leading comment lines of plan-file ``text`` (the comment
    block before its first statement), or None when it states none.  Raises
    :class:`PlanFileError` (``file:line:column``) for a malformed ``tmkit-world`` or
    ``tmkit-frame`` line."""
    version: int | None = None
    scene = ""
    frames: list[str] = []
    parents: list[str] = []
    poses: list[tuple[float, ...]] = []
    start = 0
    lineno = 0
    n = len(text)
    while start < n:
        end = text.find("\n", start)
        end = n if end < 0 else end
        lineno += 1
        line = text[start:end]
        start = end + 1
        body = line.strip(" \t\r\v\f")
        if not body:
            continue
        if not body.startswith("#"):
            break
        words = body[1:].split()
        if not words or words[0] not in (_WORLD_TAG, _FRAME_TAG):
            continue
        col = line.find(words[0]) + 1

        def err(msg: str, lineno: int = lineno, col: int = col) -> PlanFileError:
            return PlanFileError(filename, lineno, col, msg)

        if words[0] == _WORLD_TAG:
            if version is not None:
                raise err(f"a second '{_WORLD_TAG}' line; a plan assumes one world")
            if len(words) < 2 or not words[1].isdigit() or int(words[1]) > 2**53 - 1:
                raise err(f"'{_WORLD_TAG}' needs a world version (0 .. 2^53-1), then the scene name")
            version, scene = int(words[1]), " ".join(words[2:])
            continue
        if version is None:
            raise err(f"'{_FRAME_TAG}' before the '{_WORLD_TAG}' line")
        if len(words) != 10:
            raise err(f"'{_FRAME_TAG}' needs FRAME PARENT X Y Z QX QY QZ QW, got {len(words) - 1} fields")
        try:
            pose = tuple(float(v) for v in words[3:])
        except ValueError:
            raise err(f"'{_FRAME_TAG}' {words[1]}: the pose must be 7 numbers") from None
        if not all(math.isfinite(v) for v in pose):
            raise err(f"'{_FRAME_TAG}' {words[1]}: the pose must be finite")
        qn = math.sqrt(sum(v * v for v in pose[3:]))
        if not 0.9 < qn < 1.1:
            raise err(f"'{_FRAME_TAG}' {words[1]}: the orientation quaternion has norm {qn:.4g}, not 1")
        if words[1] in frames:
            raise err(f"'{_FRAME_TAG}' {words[1]} is given twice")
        frames.append(words[1])
        parents.append(words[2])
        poses.append(pose)
    if version is None:
        return None
    return WorldState(
        version=version,
        scene=scene,
        joint_names=(),
        positions=(),
        frames=tuple(frames),
        parents=tuple(parents),
        poses=tuple(poses),
    )


def _angle(q1: Sequence[float], q2: Sequence[float]) -> float:
    """Angle (rad) between two unit quaternions ``(qx, qy, qz, qw)``."""
    a = np.asarray(q1, dtype=np.float64)
    b = np.asarray(q2, dtype=np.float64)
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    return float(2.0 * math.acos(min(1.0, abs(float(a @ b)))))


def world_mismatches(
    assumed: WorldState,
    scene: SceneModel,
    state: SceneState,
    position_tolerance: float = WORLD_POSITION_TOLERANCE,
    angle_tolerance: float = WORLD_ANGLE_TOLERANCE,
) -> list[str]:
    """How the world ``state`` (of ``scene``) differs from the ``assumed`` one, a line per
    frame (empty when it does not): a frame the held world lacks, a different parent, a
    position or an orientation beyond the tolerances."""
    out: list[str] = []
    for f, p, x in zip(assumed.frames, assumed.parents, assumed.poses, strict=True):
        if f not in scene.frames:
            out.append(f"frame {f}: the plan assumes it (on {p}) but scene {scene.name} has no such frame")
            continue
        held = state.parent(f)
        if held != p:
            out.append(f"frame {f}: the plan assumes it on {p}, the world has it on {held}")
            continue
        have = state.poses[state.index(f)]
        dp = math.dist(x[:3], have[:3])
        da = _angle(x[3:], have[3:])
        if dp > position_tolerance or da > angle_tolerance:
            what = []
            if dp > position_tolerance:
                what.append(f"{dp * 1e3:.1f} mm away (tolerance {position_tolerance * 1e3:g} mm)")
            if da > angle_tolerance:
                what.append(f"turned {da:.3f} rad (tolerance {angle_tolerance:g} rad)")
            out.append(
                f"frame {f} on {p}: the plan assumes it at ({x[0]:.4f}, {x[1]:.4f}, {x[2]:.4f}), the world has it at "
                f"({have[0]:.4f}, {have[1]:.4f}, {have[2]:.4f}): " + " and ".join(what)
            )
    return out
