"""Which worlds to adopt: validation of a received world, and the rules of adoption.

ROS-free.  The planner and the monitor follow the world the executor publishes
(``tmkit/world``); any process on the DDS domain can publish there too.  The
nodes check who sent a world (:mod:`tmkit_ros.sourced`); this module
decides whether a world from an accepted sender is one to adopt:

* :func:`validate_world` checks a world against the scene it claims to be of:
  every joint of the robot given once with a finite value within its limits,
  every environment frame of the scene given once with a known parent, a pose of
  7 finite numbers with a unit quaternion, held frames hanging from the robot,
  a version in ``1 .. MAX_VERSION``.  It raises :class:`WorldError` naming the
  first problem (a NaN joint is "not finite", naming the joint).
* :class:`WorldGate` keeps, per sender, the last version adopted: versions only
  increase from one sender (the same version again with the same content is a
  repeat, not a change); a new sender (an executor restarted) starts afresh.  A
  refused world never replaces the current one, and each distinct reason is
  reported once (:attr:`Verdict.log`), not once per message.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .model import SceneModel
from .state import SceneState
from .world import WorldError, WorldState

__all__ = ["MAX_VERSION", "QUATERNION_TOLERANCE", "Verdict", "WorldGate", "check_values", "validate_world"]

#: The largest version accepted: 2**53 - 1, the largest integer a double holds exactly
#: (JSON readers, JavaScript and float conversions all keep it).
MAX_VERSION = 2**53 - 1
#: How far from 1 a pose's quaternion norm may be.
QUATERNION_TOLERANCE = 1e-6
#: How far past a joint limit a position may be (rad or m): rounding, not motion.
LIMIT_TOLERANCE = 1e-6
#: Distinct (sender, reason) pairs remembered for "report once".
_REASONS_KEPT = 256
#: Senders whose last version is remembered.
_SOURCES_KEPT = 64
_POSE_FIELDS = ("x", "y", "z", "qx", "qy", "qz", "qw")


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def check_values(w: WorldState) -> None:
    """The checks that need no scene: a version within ``0 .. MAX_VERSION``, finite joint values
    and poses of 7 finite numbers; :class:`WorldError` naming the first problem.  For a world a
    request gives (which may name only some joints); :func:`validate_world` does these and more."""
    if not 0 <= w.version <= MAX_VERSION:
        raise WorldError(f"world: version must be within 0 .. 2^53 - 1 ({MAX_VERSION})")
    for n, v in zip(w.joint_names, w.positions, strict=True):
        if not _finite(v):
            raise WorldError(f"world: joint {n} is not finite ({v})")
    for f, pose in zip(w.frames, w.poses, strict=True):
        if len(pose) != 7:
            raise WorldError(f"world: the pose of frame {f} needs 7 numbers (x y z qx qy qz qw), got {len(pose)}")
        bad = [i for i, x in enumerate(pose) if not _finite(x)]
        if bad:
            raise WorldError(f"world: the pose of frame {f} is not finite ({_POSE_FIELDS[bad[0]]})")


def validate_world(w: WorldState, scene: SceneModel) -> tuple[np.ndarray, SceneState]:
    """(configuration, scene state) of ``w`` in ``scene``; :class:`WorldError` naming the first problem."""
    if w.scene != scene.name:
        raise WorldError(f"world: it is a world of scene {w.scene!r}, not of {scene.name!r}")
    if not 1 <= w.version <= MAX_VERSION:
        raise WorldError(f"world: version must be within 1 .. 2^53 - 1 ({MAX_VERSION})")
    if w.stamp_ns < 0:
        raise WorldError("world: negative stamp")
    # the robot: every joint once, finite, within its limits
    seen: set[str] = set()
    for n, v in zip(w.joint_names, w.positions, strict=True):
        if n in seen:
            raise WorldError(f"world: joint {n} is given twice")
        seen.add(n)
        if n not in scene.joint_names:
            raise WorldError(f"world: joint {n} is not a joint of the robot of scene {scene.name}")
        if not _finite(v):
            raise WorldError(f"world: joint {n} is not finite ({v})")
    missing = [n for n in scene.joint_names if n not in seen]
    if missing:
        raise WorldError(f"world: joints of the robot missing: {', '.join(missing)}")
    q = scene.q_from_dict(dict(zip(w.joint_names, w.positions, strict=True)))
    lo, hi = np.asarray(scene.lower, dtype=np.float64), np.asarray(scene.upper, dtype=np.float64)
    out = np.flatnonzero((q < lo - LIMIT_TOLERANCE) | (q > hi + LIMIT_TOLERANCE))
    if out.size:
        k = int(out[0])
        name = scene.joint_names[k] if len(scene.joint_names) == scene.nq else f"variable {k}"
        raise WorldError(f"world: joint {name} is outside its limits [{lo[k]:.6g}, {hi[k]:.6g}]")
    # the frames: 7 finite numbers and a unit quaternion each (the tree is checked by scene_state)
    for f, pose in zip(w.frames, w.poses, strict=True):
        if len(pose) != 7:
            raise WorldError(f"world: the pose of frame {f} needs 7 numbers (x y z qx qy qz qw), got {len(pose)}")
        bad = [i for i, x in enumerate(pose) if not _finite(x)]
        if bad:
            raise WorldError(f"world: the pose of frame {f} is not finite ({_POSE_FIELDS[bad[0]]})")
        norm = math.sqrt(sum(float(x) * float(x) for x in pose[3:]))
        if abs(norm - 1.0) > QUATERNION_TOLERANCE:
            raise WorldError(f"world: the orientation quaternion of frame {f} is not of unit length")
    held = [h for h, _ in w.held]
    if len(set(held)) != len(held):
        raise WorldError("world: a held frame is listed twice")
    state = w.scene_state(scene)  # frames of the scene, known parents, moveable, no cycle, held on the robot
    return q, state


@dataclass(frozen=True)
class Verdict:
    """What to do with one received world."""

    adopted: bool
    #: why it was refused ("" when adopted)
    reason: str = ""
    #: True the first time this reason is given for this sender: report it then, not on every message
    log: bool = False
    #: True for a repeat of the world adopted last from the same sender (nothing changed)
    repeat: bool = False


class WorldGate:
    """The adoption rules for one scene; not thread-safe (one caller at a time)."""

    def __init__(self, scene: SceneModel):
        self.scene = scene
        self._last: OrderedDict[str, WorldState] = OrderedDict()
        self._reasons: OrderedDict[tuple[str, str], None] = OrderedDict()

    def last_version(self, source: str) -> int:
        """The last version adopted from ``source`` (0: none)."""
        w = self._last.get(source)
        return 0 if w is None else w.version

    def refuse(self, source: str, reason: str) -> Verdict:
        """A refusal (decided here or by the caller, e.g. the wrong sender), reported once per reason."""
        key = (source, reason)
        first = key not in self._reasons
        self._reasons[key] = None
        self._reasons.move_to_end(key)
        while len(self._reasons) > _REASONS_KEPT:
            self._reasons.popitem(last=False)
        return Verdict(False, reason, first)

    def offer(self, w: WorldState, source: str) -> Verdict:
        """Validate ``w`` from ``source`` (a key unique per sender) and adopt it or say why not."""
        try:
            validate_world(w, self.scene)
        except WorldError as e:
            return self.refuse(source, str(e).removeprefix("world: "))
        last = self._last.get(source)
        if last is not None:
            if w.version < last.version:
                return self.refuse(source, "its version is below the last one adopted from the same sender")
            if w.version == last.version:
                if _same(w, last):
                    return Verdict(True, repeat=True)
                return self.refuse(source, "a version already adopted from the same sender, with other content")
        self._last[source] = w
        self._last.move_to_end(source)
        while len(self._last) > _SOURCES_KEPT:
            self._last.popitem(last=False)
        return Verdict(True)


def _same(a: WorldState, b: WorldState) -> bool:
    return (
        a.joint_names == b.joint_names
        and a.positions == b.positions
        and a.frames == b.frames
        and a.parents == b.parents
        and a.poses == b.poses
        and a.held == b.held
    )
