"""The world: the robot's configuration and every scene frame's parent and pose, versioned.

ROS-free.  The executor owns one :class:`WorldModel` and publishes its
:class:`WorldState` after every change (``tmkit_msgs/WorldState`` on
``tmkit/world``, see :mod:`tmkit_ros.worldmsg`); the planner plans from the
latest one it has received and the monitor follows it.  The scene file gives
only the first world (version 1); version 0 means "no world".

A :class:`WorldState` is a plain immutable value that can travel without its
scene (by joint and frame names); :meth:`WorldState.configuration` and
:meth:`WorldState.scene_state` check it against a :class:`SceneModel` and turn
it back into what the checker and the planner use, with a message naming the
first mismatch.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .errors import ConfigurationError
from .model import SceneModel
from .spec import WORLD
from .state import SceneState

__all__ = ["WorldError", "WorldModel", "WorldState"]


class WorldError(ValueError):
    """A world does not fit a scene (unknown joint or frame, bad parent, cycle, ...)."""


def _pose7(v: Sequence[float], what: str) -> tuple[float, ...]:
    t = tuple(float(x) for x in v)
    if len(t) != 7 or not all(math.isfinite(x) for x in t):
        raise WorldError(f"{what}: a pose needs 7 finite numbers (x y z qx qy qz qw), got {list(v)}")
    n = math.sqrt(sum(x * x for x in t[3:]))
    if not 0.9 < n < 1.1:
        raise WorldError(f"{what}: the orientation quaternion has norm {n:.4g}, not 1")
    if abs(n - 1.0) < 1e-9:
        return t  # bit-exact: the planner must see the executor's poses, not a rounding of them
    return t[:3] + tuple(x / n for x in t[3:])


@dataclass(frozen=True)
class WorldState:
    """One version of the world.

    ``joint_names``/``positions``: the robot configuration (aligned);
    ``frames``/``parents``/``poses``: every environment frame, its parent and its
    pose ``(x, y, z, qx, qy, qz, qw)`` in that parent (aligned); ``held``: frames the
    robot holds, each with the frame it was taken from.  ``stamp_ns``: time of the
    change in the stream clock (0: unknown).
    """

    version: int
    scene: str
    joint_names: tuple[str, ...]
    positions: tuple[float, ...]
    frames: tuple[str, ...]
    parents: tuple[str, ...]
    poses: tuple[tuple[float, ...], ...]
    held: tuple[tuple[str, str], ...] = ()
    stamp_ns: int = 0
    frame_id: str = "world"

    def __post_init__(self) -> None:
        if len(self.joint_names) != len(self.positions):
            raise WorldError(f"world: {len(self.joint_names)} joint names but {len(self.positions)} positions")
        if not (len(self.frames) == len(self.parents) == len(self.poses)):
            raise WorldError(
                f"world: {len(self.frames)} frames, {len(self.parents)} parents and {len(self.poses)} poses; "
                "they must be aligned"
            )
        if self.version < 0:
            raise WorldError(f"world: version must be >= 0, got {self.version}")

    # ------------------------------------------------------------------ building
    @classmethod
    def of(
        cls,
        scene: SceneModel,
        q: np.ndarray,
        state: SceneState,
        version: int = 1,
        stamp_ns: int = 0,
        frame_id: str = "world",
    ) -> WorldState:
        """The world of configuration ``q`` and scene-graph ``state`` of ``scene``."""
        q = scene.check_q(q)
        return cls(
            version=int(version),
            scene=scene.name,
            joint_names=tuple(scene.joint_names),
            positions=tuple(float(x) for x in q),
            frames=tuple(state.names),
            parents=tuple(state.parents),
            poses=tuple(tuple(float(x) for x in p) for p in state.poses),
            held=tuple(state.grasped_from),
            stamp_ns=int(stamp_ns),
            frame_id=frame_id,
        )

    @classmethod
    def initial(cls, scene: SceneModel, q: np.ndarray | None = None) -> WorldState:
        """Version 1: the scene file's start (or ``q``) and the scene's initial frame tree."""
        return cls.of(scene, scene.start_q if q is None else q, scene.initial_state, version=1)

    @property
    def empty(self) -> bool:
        """True for "no world" (version 0, no joints, no frames): a request's "use the current one"."""
        return self.version == 0 and not self.joint_names and not self.frames

    def parent(self, frame: str) -> str:
        try:
            return self.parents[self.frames.index(frame)]
        except ValueError:
            raise WorldError(f"world: no frame {frame!r}") from None

    # ------------------------------------------------------------------ against a scene
    def configuration(self, scene: SceneModel, base: np.ndarray | None = None) -> np.ndarray:
        """The full configuration vector of ``scene``'s robot; joints not named keep ``base``
        (default: the scene's start).  Raises :class:`WorldError` for unknown joints or
        values outside the limits."""
        unknown = [n for n in self.joint_names if n not in scene.joint_names]
        if unknown:
            raise WorldError(f"world: joints not in the robot of scene {scene.name}: {', '.join(unknown)}")
        try:
            return scene.q_from_dict(dict(zip(self.joint_names, self.positions, strict=True)), base=base)
        except (ConfigurationError, ValueError) as e:
            raise WorldError(f"world: {e}") from None

    def scene_state(self, scene: SceneModel) -> SceneState:
        """The scene-graph state, in ``scene``'s frame order.  Every environment frame of the
        scene must be given once; parents must exist; no cycles; held frames must hang
        from the robot.  Raises :class:`WorldError` naming the first problem."""
        names = scene.initial_state.names
        given: dict[str, int] = {}
        for i, f in enumerate(self.frames):
            if f in given:
                raise WorldError(f"world: frame {f!r} is given twice")
            given[f] = i
        unknown = [f for f in self.frames if f not in scene.frames]
        if unknown:
            raise WorldError(f"world: frames not in scene {scene.name}: {', '.join(unknown)}")
        missing = [f for f in names if f not in given]
        if missing:
            raise WorldError(f"world: scene {scene.name} frames missing from the world: {', '.join(missing)}")
        parents = tuple(self.parents[given[f]] for f in names)
        poses = tuple(_pose7(self.poses[given[f]], f"world: pose of {f!r}") for f in names)
        for f, p in zip(names, parents, strict=True):
            if not scene.has_frame(p):
                raise WorldError(f"world: frame {f!r} has unknown parent {p!r}")
            if p != scene.initial_state.parent(f) and not scene.frames[f].moveable:
                raise WorldError(
                    f"world: frame {f!r} is not moveable but has parent {p!r} "
                    f"(the scene has {scene.initial_state.parent(f)!r})"
                )
        by = dict(zip(names, parents, strict=True))
        for f in names:
            seen = [f]
            cur = by[f]
            while cur in by:
                if cur in seen:
                    raise WorldError(f"world: the frame tree has a cycle: {' -> '.join([*seen, cur])}")
                seen.append(cur)
                cur = by[cur]
        for obj, src in self.held:
            if obj not in by:
                raise WorldError(f"world: held frame {obj!r} is not a frame of the world")
            if not scene.has_frame(src):
                raise WorldError(f"world: held frame {obj!r} was taken from unknown frame {src!r}")
            cur = obj
            while cur in by:
                cur = by[cur]
            if cur == WORLD or not scene.is_robot_frame(cur):
                raise WorldError(f"world: {obj!r} is listed as held but does not hang from the robot")
        return SceneState(names=tuple(names), parents=parents, poses=poses, grasped_from=tuple(self.held))

    def check(self, scene: SceneModel) -> tuple[np.ndarray, SceneState]:
        """(configuration, scene state) of this world in ``scene``; raises :class:`WorldError`."""
        return self.configuration(scene), self.scene_state(scene)

    # ------------------------------------------------------------------ plain data
    def to_dict(self) -> dict[str, Any]:
        return {
            "version": self.version,
            "scene": self.scene,
            "stamp_ns": self.stamp_ns,
            "frame_id": self.frame_id,
            "robot": dict(zip(self.joint_names, self.positions, strict=True)),
            "frames": {
                f: {"parent": p, "pose": list(x)} for f, p, x in zip(self.frames, self.parents, self.poses, strict=True)
            },
            "held": {f: src for f, src in self.held},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> WorldState:
        try:
            robot = dict(d.get("robot", {}))
            frames = dict(d.get("frames", {}))
            return cls(
                version=int(d.get("version", 0)),
                scene=str(d.get("scene", "")),
                joint_names=tuple(robot),
                positions=tuple(float(v) for v in robot.values()),
                frames=tuple(frames),
                parents=tuple(str(v["parent"]) for v in frames.values()),
                poses=tuple(tuple(float(x) for x in v["pose"]) for v in frames.values()),
                held=tuple((str(k), str(v)) for k, v in dict(d.get("held", {})).items()),
                stamp_ns=int(d.get("stamp_ns", 0)),
                frame_id=str(d.get("frame_id", "world")),
            )
        except (KeyError, TypeError, ValueError) as e:
            if isinstance(e, WorldError):
                raise
            raise WorldError(f"world: malformed world data: {type(e).__name__}: {e}") from None

    def describe(self) -> str:
        """Several lines for a terminal."""
        lines = [f"world version {self.version} (scene {self.scene or '?'})"]
        lines.append(
            "robot: " + " ".join(f"{n}={v:.4f}" for n, v in zip(self.joint_names, self.positions, strict=True))
        )
        held = dict(self.held)
        for f, p, x in zip(self.frames, self.parents, self.poses, strict=True):
            extra = f"  held (taken from {held[f]})" if f in held else ""
            lines.append(f"  {f} on {p} at ({x[0]:.4f}, {x[1]:.4f}, {x[2]:.4f}){extra}")
        return "\n".join(lines)


@dataclass
class WorldModel:
    """The owner's current world; thread-safe.  Every change gets the next version."""

    current: WorldState
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @classmethod
    def start(
        cls, scene: SceneModel, q: np.ndarray | None = None, state: SceneState | None = None, frame_id: str = "world"
    ) -> WorldModel:
        st = scene.initial_state if state is None else state
        return cls(WorldState.of(scene, scene.start_q if q is None else q, st, version=1, frame_id=frame_id))

    @property
    def version(self) -> int:
        return self.current.version

    def update(self, scene: SceneModel, q: np.ndarray, state: SceneState, stamp_ns: int = 0) -> WorldState:
        """Set the world to ``q`` and ``state``; the version increases when anything differs."""
        with self._lock:
            cur = self.current
            new = WorldState.of(scene, q, state, version=cur.version, stamp_ns=stamp_ns, frame_id=cur.frame_id)
            same = (
                new.positions == cur.positions
                and new.frames == cur.frames
                and new.parents == cur.parents
                and new.poses == cur.poses
                and new.held == cur.held
            )
            if not same:
                new = replace(new, version=cur.version + 1)
                self.current = new
            return self.current

    def apply_reparent(self, scene: SceneModel, checker, frame: str, new_parent: str, stamp_ns: int = 0) -> WorldState:
        """Reparent ``frame`` under ``new_parent`` at the current configuration (its world
        pose is kept); raises ``ReparentError`` for a reparent the scene does not allow."""
        with self._lock:
            cur = self.current
        q, st = cur.check(scene)
        new_state = checker.reparent(st, q, frame, new_parent)
        return self.update(scene, q, new_state, stamp_ns)
