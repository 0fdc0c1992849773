"""What the browser view shows, as plain data (ROS-free, viser-free).

:class:`ViewModel` holds the robot configuration, the scene-graph state, the
plan being executed (its timed schedule and the end-effector path of each
motion), the current action, progress and the latest check report.  Inputs
arrive from any thread (ROS callbacks, a timeline player); a drawer takes a
consistent :class:`Snapshot` whenever :attr:`ViewModel.version` changed and
turns it into world poses with :class:`Poser`.

The entry points mirror the system's messages:

* :meth:`ViewModel.set_joint_positions` -- a ``sensor_msgs/JointState``;
* :meth:`ViewModel.reparent` -- a ``tmkit_msgs/Reparent`` event;
* :meth:`ViewModel.apply_world` -- a whole world state: every frame's parent
  and pose (and optionally the joints and the held frames), as a
  ``tmkit_msgs/WorldState`` carries it;
* :meth:`ViewModel.set_schedule` -- the plan being executed (``tmkit/plan``);
* :meth:`ViewModel.set_action`, :meth:`ViewModel.set_check` -- action events
  and check reports.
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from tmkit_planner.checker import Checker
from tmkit_planner.scene import WORLD, SceneModel, SceneState, package_dirs, pose_to_xyzquat

from ..stream import Schedule

__all__ = ["Poser", "RobotGeometry", "Snapshot", "ViewError", "ViewModel", "ee_paths", "violation_bodies"]

#: at most this many points per drawn end-effector path
MAX_PATH_POINTS = 400

_COLLISION = re.compile(r"^collision (\S+) <-> (\S+)")


class ViewError(ValueError):
    """Input the view cannot show (unknown frame, wrong sizes); the message names it."""


@dataclass(frozen=True)
class Snapshot:
    """One consistent picture of the system (see :class:`ViewModel`)."""

    version: int
    q: np.ndarray
    state: SceneState
    action: str
    op_index: int
    progress: float  # 0..1, NaN when unknown
    paths: tuple[np.ndarray, ...]  # end-effector path (m, 3) of each motion of the plan
    plan_version: int
    check_ok: bool
    violations: tuple[str, ...]
    bad_bodies: frozenset[str]  # robot links and environment frames named in the violations
    world_version: int | None
    joint_state_count: int
    notes: tuple[str, ...]


def violation_bodies(scene: SceneModel, violations: Iterable[str]) -> frozenset[str]:
    """Robot links and environment frames named in checker violation texts.

    ``collision A <-> B`` names two bodies; a joint-limit violation
    (``JOINT above upper limit ...``) names the joint's child link.
    """
    out: set[str] = set()
    model = scene.model
    for v in violations:
        m = _COLLISION.match(v)
        if m:
            out.update(m.groups())
            continue
        word = v.split(" ", 1)[0]
        if word in scene.joint_names:
            jid = model.getJointId(word)
            for f in model.frames:
                if f.type == pin.FrameType.BODY and f.parentJoint == jid:
                    out.add(f.name)
    return frozenset(out)


def ee_paths(
    scene: SceneModel, schedule: Schedule, checker: Checker | None = None, max_points: int = MAX_PATH_POINTS
) -> tuple[np.ndarray, ...]:
    """World positions of the end effector along each motion of ``schedule`` (one array per motion)."""
    checker = checker if checker is not None else Checker(scene)
    fid = scene.robot_frame_id(scene.end_effector)
    out = []
    for span in schedule.motions:
        n = span.last_tick - span.first_tick + 1
        step = max(1, math.ceil(n / max_points))
        ticks = list(range(span.first_tick, span.last_tick + 1, step))
        if ticks[-1] != span.last_tick:
            ticks.append(span.last_tick)
        pts = np.empty((len(ticks), 3))
        for i, k in enumerate(ticks):
            pin.framesForwardKinematics(scene.model, checker.data, schedule.positions[k])
            pts[i] = checker.data.oMf[fid].translation
        out.append(pts)
    return tuple(out)


class ViewModel:
    """The live state of the view; thread-safe; every change bumps :attr:`version`."""

    def __init__(self, scene: SceneModel):
        self.scene = scene
        self._checker = Checker(scene)
        self._lock = threading.Lock()
        self._q = scene.start_q.copy()
        self._state = scene.initial_state
        self.version = 0
        self._action = ""
        self._op_index = -1
        self._progress = math.nan
        self._schedule: Schedule | None = None
        self._paths: tuple[np.ndarray, ...] = ()
        self._plan_version = 0
        self._t0_ns: int | None = None
        self._check_ok = True
        self._violations: tuple[str, ...] = ()
        self._bad: frozenset[str] = frozenset()
        self._world_version: int | None = None
        self._js_count = 0
        self._notes: list[str] = []
        self._index = {n: i for i, n in enumerate(scene.joint_names)}
        self._names_cache: tuple[tuple[str, ...], np.ndarray, np.ndarray] | None = None

    # ------------------------------------------------------------------ inputs

    def _bump(self) -> None:
        self.version += 1

    def note(self, text: str) -> None:
        """Remember a problem with the input (shown in the page; each text once)."""
        with self._lock:
            if text not in self._notes:
                self._notes.append(text)
                self._bump()

    def set_q(self, q: np.ndarray) -> None:
        """The full configuration (model order)."""
        q = self.scene.check_q(q)
        with self._lock:
            self._q = q.copy()
            self._bump()

    def set_joint_positions(
        self, names: Sequence[str], positions: Sequence[float], stamp_ns: int | None = None
    ) -> None:
        """A joint state: ``positions[i]`` of joint ``names[i]``; joints not named keep their value.

        Unknown names are ignored and noted once.  With ``stamp_ns`` and a known
        plan, the progress follows the stamp (the executor stamps each state
        with its schedule time).
        """
        names = tuple(names)
        if len(names) != len(positions):
            raise ViewError(f"joint state names {len(names)} joints but has {len(positions)} positions")
        cache = self._names_cache
        if cache is None or cache[0] != names:
            src = [i for i, n in enumerate(names) if n in self._index]
            dst = [self._index[names[i]] for i in src]
            unknown = [n for n in names if n not in self._index]
            if unknown:
                self.note(f"joint_states names joints not in scene {self.scene.name}: {', '.join(unknown)}")
            cache = (names, np.asarray(src, dtype=np.intp), np.asarray(dst, dtype=np.intp))
            self._names_cache = cache
        _, src, dst = cache
        p = np.asarray(positions, dtype=np.float64)
        with self._lock:
            q = self._q.copy()
            q[dst] = p[src]
            self._q = self.scene.apply_mimics(q, given=dst.tolist()) if self.scene.mimics else q
            self._js_count += 1
            if stamp_ns is not None and self._schedule is not None and self._t0_ns is not None:
                d = self._schedule.duration
                self._progress = 1.0 if d <= 0 else min(1.0, max(0.0, (stamp_ns - self._t0_ns) * 1e-9 / d))
            self._bump()

    def reparent(self, frame: str, new_parent: str, pose: Sequence[float] | None = None) -> None:
        """``frame`` moves under ``new_parent``: at ``pose`` (x, y, z, qx, qy, qz, qw) in it,
        or keeping its world pose at the current configuration when ``pose`` is None."""
        with self._lock:
            st, q = self._state, self._q
            if frame not in self.scene.frames:
                raise ViewError(f"reparent of unknown frame {frame!r}")
            if new_parent != WORLD and not self.scene.has_frame(new_parent):
                raise ViewError(f"reparent of {frame!r} under unknown frame {new_parent!r}")
            if pose is None:
                new = self._checker.reparent(st, q, frame, new_parent)
            else:
                if len(pose) != 7 or not all(math.isfinite(v) for v in pose):
                    raise ViewError(f"reparent of {frame!r}: pose must be 7 finite numbers (x y z qx qy qz qw)")
                new = st.with_parent(frame, new_parent, tuple(float(v) for v in pose))
            self._state = new
            self._bump()

    def apply_world(
        self,
        parents: Mapping[str, str],
        poses: Mapping[str, Sequence[float]],
        joints: Mapping[str, float] | None = None,
        held: Iterable[str] | None = None,
        version: int | None = None,
    ) -> None:
        """Replace the world: each frame's ``parents[f]`` and pose ``poses[f]`` in it (x, y, z, qx, qy, qz, qw).

        Frames not given keep their parent and pose; ``joints`` (name -> position)
        updates the configuration; ``held`` names the frames the robot holds
        (display only).  Raises :class:`ViewError` naming an unknown frame or a
        bad pose; nothing changes then.
        """
        st = self.scene.initial_state
        with self._lock:
            cur = self._state
        names = list(cur.names)
        new_parents = list(cur.parents)
        new_poses = list(cur.poses)
        for f, p in parents.items():
            if f not in self.scene.frames:
                if self.scene.is_robot_frame(f):
                    continue  # robot frames follow the joints
                raise ViewError(f"world state names unknown frame {f!r}")
            if p != WORLD and not self.scene.has_frame(p):
                raise ViewError(f"world state puts {f!r} under unknown frame {p!r}")
            new_parents[names.index(f)] = p
        for f, x in poses.items():
            if f not in self.scene.frames:
                if self.scene.is_robot_frame(f):
                    continue
                raise ViewError(f"world state names unknown frame {f!r}")
            if len(x) != 7 or not all(math.isfinite(v) for v in x):
                raise ViewError(f"world state pose of {f!r} must be 7 finite numbers (x y z qx qy qz qw)")
            new_poses[names.index(f)] = tuple(float(v) for v in x)
        grasp = tuple((h, "") for h in held) if held is not None else cur.grasped_from
        state = SceneState(names=st.names, parents=tuple(new_parents), poses=tuple(new_poses), grasped_from=grasp)
        if joints:
            self.set_joint_positions(list(joints), list(joints.values()))
        with self._lock:
            self._state = state
            self._world_version = version
            self._bump()

    def set_state(self, q: np.ndarray, state: SceneState) -> None:
        """Configuration and scene state at once (a timeline scrubber)."""
        q = self.scene.check_q(q)
        with self._lock:
            self._q = q.copy()
            self._state = state
            self._bump()

    def set_schedule(self, schedule: Schedule | None) -> None:
        """The plan being executed (None: no plan); its motions' end-effector paths are drawn."""
        paths = ee_paths(self.scene, schedule) if schedule is not None else ()
        with self._lock:
            self._schedule = schedule
            self._paths = paths
            self._plan_version += 1
            self._t0_ns = None
            self._progress = math.nan if schedule is None else 0.0
            self._bump()

    def set_paths(self, paths: Sequence[np.ndarray]) -> None:
        """End-effector paths to draw (one (m, 3) array per motion), e.g. of a recorded execution."""
        with self._lock:
            self._paths = tuple(np.asarray(p, dtype=np.float64) for p in paths)
            self._plan_version += 1
            self._bump()

    @property
    def schedule(self) -> Schedule | None:
        return self._schedule

    def set_action(self, op_index: int, text: str, started: bool = True, stamp_ns: int | None = None) -> None:
        """An action event: the caption shows ``text`` while it runs.

        With a known plan and ``stamp_ns``, the stream start is derived from the
        event's schedule time (this is how progress follows the stamps).
        """
        with self._lock:
            self._op_index = int(op_index)
            if started:
                self._action = text
            sch = self._schedule
            if sch is not None and stamp_ns is not None:
                for ev in sch.events:
                    if ev.op_index == op_index and ev.action == text:
                        self._t0_ns = int(stamp_ns - round(ev.time * 1e9))
                        break
            if sch is not None and (stamp_ns is None or self._t0_ns is None) and sch.n_ops:
                self._progress = min(1.0, (op_index + (0 if started else 1)) / sch.n_ops)
            self._bump()

    def set_progress(self, fraction: float, op_index: int | None = None, action: str | None = None) -> None:
        with self._lock:
            self._progress = float(fraction)
            if op_index is not None:
                self._op_index = op_index
            if action is not None:
                self._action = action
            self._bump()

    def set_check(self, ok: bool, violations: Sequence[str]) -> None:
        """A check report: the bodies named in ``violations`` turn red (cleared by a passing report)."""
        v = tuple(str(x) for x in violations)
        with self._lock:
            self._check_ok = bool(ok)
            self._violations = () if ok else v
            self._bad = frozenset() if ok else violation_bodies(self.scene, v)
            self._bump()

    # ------------------------------------------------------------------ output

    def snapshot(self) -> Snapshot:
        with self._lock:
            return Snapshot(
                version=self.version,
                q=self._q.copy(),
                state=self._state,
                action=self._action,
                op_index=self._op_index,
                progress=self._progress,
                paths=self._paths,
                plan_version=self._plan_version,
                check_ok=self._check_ok,
                violations=self._violations,
                bad_bodies=self._bad,
                world_version=self._world_version,
                joint_state_count=self._js_count,
                notes=tuple(self._notes),
            )


@dataclass(frozen=True)
class RobotGeometry:
    """One visual geometry of the robot: its link, mesh file (or primitive) and color."""

    index: int
    name: str
    link: str
    kind: str  # mesh, box, cylinder, sphere
    mesh_path: str
    scale: tuple[float, float, float]
    size: tuple[float, ...]  # box edges; (radius, length); (radius,)
    color: tuple[float, float, float, float] | None


@dataclass
class Poser:
    """World poses of everything drawn, from a configuration and a scene state.

    Robot bodies are the URDF's visual geometries (collision geometries when
    the URDF has none); environment objects are the scene frames with geometry.
    Poses are ``(position (3,), wxyz (4,))``.
    """

    scene: SceneModel
    geometries: list[RobotGeometry] = field(default_factory=list)

    def __post_init__(self) -> None:
        scene = self.scene
        self._checker = Checker(scene)
        gm = pin.buildGeomFromUrdf(
            scene.model, scene.spec.robot.urdf, pin.GeometryType.VISUAL, package_dirs=package_dirs()
        )
        if gm.ngeoms == 0:
            gm = pin.buildGeomFromUrdf(
                scene.model, scene.spec.robot.urdf, pin.GeometryType.COLLISION, package_dirs=package_dirs()
            )
        self.visual_model = gm
        self._gdata = pin.GeometryData(gm)
        for i, go in enumerate(gm.geometryObjects):
            link = scene.model.frames[go.parentFrame].name
            g = go.geometry
            path = go.meshPath or ""
            scale = tuple(float(v) for v in go.meshScale)
            color = tuple(float(v) for v in go.meshColor) if go.overrideMaterial else None
            if isinstance(g, coal.Box):
                rg = RobotGeometry(i, go.name, link, "box", "", scale, tuple(float(v) * 2 for v in g.halfSide), color)
            elif isinstance(g, coal.Cylinder):
                rg = RobotGeometry(
                    i, go.name, link, "cylinder", "", scale, (float(g.radius), 2 * float(g.halfLength)), color
                )
            elif isinstance(g, coal.Sphere):
                rg = RobotGeometry(i, go.name, link, "sphere", "", scale, (float(g.radius),), color)
            elif path and path.upper() not in ("BOX", "CYLINDER", "SPHERE", "CAPSULE"):
                rg = RobotGeometry(i, go.name, link, "mesh", path, scale, (), color)
            else:
                continue
            self.geometries.append(rg)
        self.objects = [name for name, f in scene.frames.items() if f.geometry is not None]

    def robot_poses(self, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """World pose of each of :attr:`geometries` at ``q``."""
        pin.forwardKinematics(self.scene.model, self._checker.data, q)
        pin.updateGeometryPlacements(self.scene.model, self._checker.data, self.visual_model, self._gdata)
        return [_pos_wxyz(self._gdata.oMg[g.index]) for g in self.geometries]

    def object_poses(self, q: np.ndarray, state: SceneState) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World pose of each environment object with geometry."""
        return {n: _pos_wxyz(self._checker.frame_pose(n, q, state)) for n in self.objects}

    def frame_position(self, name: str, q: np.ndarray, state: SceneState) -> np.ndarray:
        return np.array(self._checker.frame_pose(name, q, state).translation)


def _pos_wxyz(m: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    x, y, z, qx, qy, qz, qw = pose_to_xyzquat(m)
    return np.array([x, y, z]), np.array([qw, qx, qy, qz])
