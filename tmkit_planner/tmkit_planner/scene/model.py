"""The immutable scene model: Pinocchio robot, coal collision model, limits, named configurations."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..files import read_urdf
from .errors import ConfigurationError, ReparentError, SceneError
from .joints import SAMPLE_HALF_RANGE, angle_model, is_unbounded
from .paths import package_dirs
from .spec import WORLD, FrameSpec, SceneSpec, xyzquat_to_pose
from .state import SceneState


def _parse_mimics(urdf_path: str) -> dict[str, tuple[str, float, float]]:
    """``{joint: (master, multiplier, offset)}`` from a URDF's ``<mimic>`` tags."""
    out: dict[str, tuple[str, float, float]] = {}
    _, root = read_urdf(urdf_path)
    for j in root.iter("joint"):
        m = j.find("mimic")
        if m is not None and j.get("name") and m.get("joint"):
            out[j.get("name")] = (m.get("joint"), float(m.get("multiplier", 1.0)), float(m.get("offset", 0.0)))  # type: ignore[index]
    return out


@dataclass(frozen=True)
class _Mimic:
    index: int
    master: int
    multiplier: float
    offset: float


@dataclass(frozen=True)
class GroupJoints:
    """The planning group's indices and limits, the one set-up the IK solver and the motion planner share.

    ``q`` are the group's configuration-vector indices (order of ``SceneModel.group``),
    ``v`` its velocity-vector indices, ``lower``/``upper`` its position limits and
    ``mimic_from_group`` whether a mimic joint follows a group joint (then a change of
    the group changes more of the configuration than the group), ``continuous`` which
    group joints are continuous (unbounded angles, infinite limits) and
    ``sample_lower``/``sample_upper`` finite bounds to draw random values from.
    """

    q: np.ndarray
    v: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    mimic_from_group: bool
    continuous: np.ndarray
    sample_lower: np.ndarray
    sample_upper: np.ndarray

    @classmethod
    def of(cls, scene: SceneModel) -> GroupJoints:
        qi = np.asarray(scene.group_indices, dtype=np.intp)
        model = scene.model
        vi = np.array([model.joints[model.getJointId(j)].idx_v for j in scene.group], dtype=np.intp)
        lower = scene.lower[qi].copy()
        upper = scene.upper[qi].copy()
        cont = scene.continuous[qi].copy()
        slo = scene.sample_lower[qi].copy()
        shi = scene.sample_upper[qi].copy()
        for a in (vi, lower, upper, cont, slo, shi):
            a.flags.writeable = False
        group = set(qi.tolist())
        return cls(qi, vi, lower, upper, any(m.master in group for m in scene.mimics), cont, slo, shi)


class SceneModel:
    """The immutable model of a scene: robot, environment, collision pairs.

    Build it once (:func:`load_scene` or :meth:`from_spec`) and share it; all
    queries go through a per-caller :class:`tmkit_planner.checker.Checker`.

    Configurations are numpy vectors of length :attr:`nq` in model order
    (:attr:`joint_names`), one value per joint; only one-dof joints (revolute,
    continuous, prismatic) are supported.  A continuous joint's value is its
    angle, unbounded (:attr:`continuous` marks them; their ``lower``/``upper``
    are ``-inf``/``inf``): the Pinocchio model takes it as it is (see
    :mod:`tmkit_planner.scene.joints`).  Mimic joints (URDF ``<mimic>``) are part of the vector and are
    filled from their master by :meth:`q_from_dict` / :meth:`motion_states`
    whenever a caller does not give them.

    Attributes (read-only by convention): ``spec``, ``name``, ``filename``,
    ``model`` (pinocchio.Model), ``geometry_model`` (the template
    pinocchio.GeometryModel, copied by each Checker), ``joint_names``,
    ``lower``/``upper`` (position limits), ``continuous`` (which joints are),
    ``sample_lower``/``sample_upper`` (where random samples come from), ``group``, ``group_indices``,
    ``group_joints`` (:class:`GroupJoints`), ``end_effector``,
    ``gripper_links``, ``configurations``, ``start_q``, ``frames`` (env
    :class:`FrameSpec` by name), ``initial_state``, ``contact_tolerance``.
    """

    def __init__(self, spec: SceneSpec):
        self.spec = spec
        self.name = spec.name
        self.filename = spec.filename
        self.contact_tolerance = spec.contact_tolerance
        gmodel = self._load_robot()
        self._set_mimics()
        self._set_group()
        link_names = {self.model.frames[g.parentFrame].name for g in gmodel.geometryObjects}
        body_names = {f.name for f in self.model.frames if f.type == pin.FrameType.BODY}
        self._set_gripper_and_limits(body_names)
        self._set_configurations()
        self._set_frames()
        owners = self._add_collision_pairs(gmodel)
        self._remove_allowed_pairs(gmodel, owners, set(link_names) | body_names | set(self.frames))
        self.geometry_model: pin.GeometryModel = gmodel
        self.pairs: tuple[tuple[int, int], ...] = tuple((cp.first, cp.second) for cp in gmodel.collisionPairs)
        self.pair_names: tuple[tuple[str, str], ...] = tuple((owners[a], owners[b]) for a, b in self.pairs)
        self.geometry_parent_joint: tuple[int, ...] = tuple(g.parentJoint for g in gmodel.geometryObjects)

    def _err(self, key: str, message: str) -> SceneError:
        return SceneError(self.spec.filename, key, message)

    def _unknown_joint(self, key: str, name: str) -> SceneError:
        return self._err(key, f"unknown joint {name!r}; robot joints: {', '.join(self.joint_names)}")

    def _load_robot(self) -> pin.GeometryModel:
        """The Pinocchio model of the URDF (one-dof joints only; continuous joints as unlimited
        revolute ones, see :mod:`.joints`), its joint names and position limits."""
        rs = self.spec.robot
        try:
            model, gmodel = pin.buildModelsFromUrdf(
                rs.urdf, package_dirs=package_dirs(), geometry_types=pin.GeometryType.COLLISION
            )
        except (ValueError, RuntimeError, OSError) as e:
            raise self._err("robot.urdf", f"cannot load URDF {rs.urdf}: {e}") from None
        for j in range(1, model.njoints):
            if (model.nqs[j] != 1 or model.nvs[j] != 1) and not is_unbounded(model.joints[j]):
                raise self._err(
                    "robot.urdf",
                    f"joint {model.names[j]!r} ({model.joints[j].shortname()}) has {model.nqs[j]} position "
                    "variables; only one-dof joints (revolute, continuous, prismatic) are supported",
                )
        # continuous joints: one unbounded angle each (scene/joints.py)
        model, continuous = angle_model(model)
        self.model: pin.Model = model
        continuous.flags.writeable = False
        self.continuous: np.ndarray = continuous
        self._add_tool_frames(model)
        self.nq: int = model.nq
        self.joint_names: tuple[str, ...] = tuple(model.names[j] for j in range(1, model.njoints))
        self._jidx: dict[str, int] = {n: model.idx_qs[j] for j, n in enumerate(model.names) if j > 0}
        lower = np.array(model.lowerPositionLimit, dtype=np.float64)
        upper = np.array(model.upperPositionLimit, dtype=np.float64)
        lower.flags.writeable = False
        upper.flags.writeable = False
        self.lower = lower
        self.upper = upper
        # where random samples are drawn: the limits, one turn around zero for a continuous joint
        slo = np.where(continuous, -SAMPLE_HALF_RANGE, lower)
        shi = np.where(continuous, SAMPLE_HALF_RANGE, upper)
        slo.flags.writeable = False
        shi.flags.writeable = False
        self.sample_lower = slo
        self.sample_upper = shi
        self._robot_frames: dict[str, int] = {}
        for i, f in enumerate(model.frames):
            self._robot_frames.setdefault(f.name, i)
        self._robot_frames[WORLD] = 0
        return gmodel

    def _add_tool_frames(self, model: pin.Model) -> None:
        """``robot.tool_frames`` as operational frames of the model (after the URDF's, so
        the geometry's frame indices stay valid)."""
        for t in self.spec.robot.tool_frames:
            key = f"robot.tool_frames[{t.index}]"
            if model.existFrame(t.name):
                raise self._err(f"{key}.name", f"{t.name!r} is already a frame of the robot")
            if not model.existFrame(t.parent) or t.parent == "universe":
                raise self._err(f"{key}.parent", f"unknown robot link {t.parent!r}")
            # a link and a fixed joint may share a name: the link's frame
            body = model.existFrame(t.parent, pin.FrameType.BODY)
            pid = model.getFrameId(t.parent, pin.FrameType.BODY) if body else model.getFrameId(t.parent)
            parent = model.frames[pid]
            placement = parent.placement * xyzquat_to_pose(t.pose)
            model.addFrame(pin.Frame(t.name, parent.parentJoint, pid, placement, pin.FrameType.OP_FRAME), False)

    def _set_mimics(self) -> None:
        mimics: list[_Mimic] = []
        for j, (master, mult, off) in _parse_mimics(self.spec.robot.urdf).items():
            if j in self._jidx and master in self._jidx:
                mimics.append(_Mimic(self._jidx[j], self._jidx[master], mult, off))
        self.mimics: tuple[_Mimic, ...] = tuple(mimics)
        self._mimic_names = frozenset(self.joint_names[m.index] for m in mimics)

    def _set_group(self) -> None:
        """The planning group (joints known, their indices) and the end effector."""
        rs = self.spec.robot
        for i, g in enumerate(rs.group):
            if g not in self._jidx:
                raise self._unknown_joint(f"robot.group[{i}]", g)
        self.group: tuple[str, ...] = rs.group
        gi = np.array([self._jidx[g] for g in rs.group], dtype=np.intp)
        gi.flags.writeable = False
        self.group_indices = gi
        self.group_joints = GroupJoints.of(self)
        if rs.end_effector not in self._robot_frames or rs.end_effector == WORLD:
            raise self._err("robot.end_effector", f"unknown robot frame {rs.end_effector!r}")
        self.end_effector: str = rs.end_effector

    def _set_gripper_and_limits(self, body_names: set[str]) -> None:
        rs = self.spec.robot
        for i, ln in enumerate(rs.gripper_links):
            if ln not in body_names:
                raise self._err(f"robot.gripper_links[{i}]", f"unknown robot link {ln!r}")
        self.gripper_links: frozenset[str] = frozenset(rs.gripper_links)
        for what, value in rs.limits.items():
            if isinstance(value, Mapping):
                for j in value:
                    if j not in self._jidx:
                        raise self._unknown_joint(f"robot.limits.{what}.{j}", j)

    def _set_configurations(self) -> None:
        """The named configurations: known joints, every joint given, within the limits."""
        rs = self.spec.robot
        confs: dict[str, np.ndarray] = {}
        for cname, values in rs.configurations.items():
            key = f"robot.configurations.{cname}"
            unknown = [j for j in values if j not in self._jidx]
            if unknown:
                raise self._unknown_joint(f"{key}.{unknown[0]}", unknown[0])
            missing = [j for j in self.joint_names if j not in values and j not in self._mimic_names]
            if missing:
                raise self._err(key, f"missing joints: {', '.join(missing)} (every joint needs a value)")
            q = self.q_from_dict(values, base=np.zeros(self.nq))
            for j, v in values.items():
                k = self._jidx[j]
                if not (self.lower[k] - 1e-9 <= v <= self.upper[k] + 1e-9):
                    raise self._err(
                        f"{key}.{j}", f"value {v:g} outside the joint limits [{self.lower[k]:g}, {self.upper[k]:g}]"
                    )
            q.flags.writeable = False
            confs[cname] = q
        self.configurations: Mapping[str, np.ndarray] = confs
        self.start_q: np.ndarray = confs[rs.start]

    def _set_frames(self) -> None:
        """The environment frames (names not the robot's, parents known) and the initial state."""
        spec = self.spec
        self.frames: dict[str, FrameSpec] = {f.name: f for f in spec.frames}
        for f in spec.frames:
            if f.name in self._robot_frames:
                raise self._err(f"frames[{f.index}].name", f"{f.name!r} is already a robot frame")
            if f.parent not in self.frames and f.parent not in self._robot_frames:
                raise self._err(
                    f"frames[{f.index}].parent",
                    f"unknown parent {f.parent!r}: not 'world', a robot link or another frame",
                )
        self.initial_state = SceneState(
            names=tuple(f.name for f in spec.frames),
            parents=tuple(f.parent for f in spec.frames),
            poses=tuple(f.pose for f in spec.frames),
        )

    def _add_collision_pairs(self, gmodel: pin.GeometryModel) -> list[str]:
        """Robot pairs (less the SRDF's), environment geometries and their pairs; the owner of each geometry."""
        rs = self.spec.robot
        model = self.model
        n_robot = len(gmodel.geometryObjects)
        gmodel.addAllCollisionPairs()
        if rs.srdf is not None:
            try:
                pin.removeCollisionPairs(model, gmodel, rs.srdf)
            except (ValueError, RuntimeError, OSError) as e:
                raise self._err("robot.srdf", f"cannot apply SRDF {rs.srdf}: {e}") from None
        self.n_robot_geometries = n_robot
        owners: list[str] = [model.frames[g.parentFrame].name for g in gmodel.geometryObjects]
        env_geom: dict[str, int] = {}
        for f in self.spec.frames:
            if f.geometry is None:
                continue
            try:
                shape = f.geometry.make_shape()
            except Exception as e:  # coal raises plain exceptions on unreadable meshes
                raise self._err(f"frames[{f.index}].geometry", f"cannot build geometry: {e}") from None
            go = pin.GeometryObject(f"env/{f.name}", 0, 0, pin.SE3.Identity(), shape)
            go.meshColor = np.asarray(f.geometry.color, dtype=np.float64)
            if f.geometry.mesh:
                go.meshPath = f.geometry.mesh
                go.meshScale = np.asarray(f.geometry.scale, dtype=np.float64)
            env_geom[f.name] = gmodel.addGeometryObject(go)
            owners.append(f.name)
        self.env_geometry: Mapping[str, int] = env_geom
        self.geometry_owner: tuple[str, ...] = tuple(owners)
        env_ids = list(env_geom.values())
        for a in env_ids:
            for b in range(gmodel.ngeoms):
                if b != a and not (b in env_ids and b > a):
                    gmodel.addCollisionPair(pin.CollisionPair(min(a, b), max(a, b)))
        return owners

    def _remove_allowed_pairs(self, gmodel: pin.GeometryModel, owners: list[str], names_known: set[str]) -> None:
        """Explicitly allowed pairs are removed from the model altogether."""
        allowed: set[frozenset[str]] = set()
        for i, (a, b) in enumerate(self.spec.allowed_collisions):
            for j, n in enumerate((a, b)):
                if n not in names_known:
                    raise self._err(f"allowed_collisions[{i}][{j}]", f"unknown link or frame {n!r}")
            allowed.add(frozenset((a, b)))
        self.allowed_collisions: frozenset[frozenset[str]] = frozenset(allowed)
        if allowed:
            keep = [
                cp for cp in gmodel.collisionPairs if frozenset((owners[cp.first], owners[cp.second])) not in allowed
            ]
            gmodel.removeAllCollisionPairs()
            for cp in keep:
                gmodel.addCollisionPair(cp)

    # -- construction

    @classmethod
    def from_spec(cls, spec: SceneSpec) -> SceneModel:
        """Build the model of a parsed scene.  Raises :class:`SceneError`."""
        return cls(spec)

    def __repr__(self) -> str:
        return (
            f"SceneModel({self.name!r}, nq={self.nq}, frames={len(self.frames)}, "
            f"geometries={self.geometry_model.ngeoms}, pairs={len(self.pairs)})"
        )

    # -- frames

    def is_robot_frame(self, name: str) -> bool:
        """True for ``world`` and every robot (Pinocchio) frame name."""
        return name in self._robot_frames

    def robot_frame_id(self, name: str) -> int:
        """Pinocchio frame index of a robot frame (``world`` is 0)."""
        try:
            return self._robot_frames[name]
        except KeyError:
            raise KeyError(f"no robot frame {name!r}") from None

    def has_frame(self, name: str) -> bool:
        """True for ``world``, robot frames and environment frames."""
        return name in self._robot_frames or name in self.frames

    def frames_of_type(self, type_: str) -> list[str]:
        """Environment frames with a type (``surface``, ``moveable``, ``stackable``)."""
        return [n for n, f in self.frames.items() if type_ in f.types]

    def check_reparent(self, state: SceneState, frame: str, new_parent: str) -> None:
        """Raise :class:`ReparentError` unless ``frame`` may move under ``new_parent``.

        ``frame`` must be a ``moveable`` environment frame; ``new_parent`` must
        be ``world``, a robot frame or an environment frame that is not
        ``frame`` itself nor (transitively) attached to it.
        """
        if frame not in self.frames:
            if self.is_robot_frame(frame):
                raise ReparentError(f"reparent: {frame!r} is a robot frame and cannot be reparented")
            raise ReparentError(f"reparent: unknown frame {frame!r}")
        if not self.frames[frame].moveable:
            raise ReparentError(f"reparent: frame {frame!r} is not moveable")
        if not self.has_frame(new_parent):
            raise ReparentError(f"reparent: unknown parent frame {new_parent!r}")
        cur = new_parent
        while cur in self.frames:
            if cur == frame:
                raise ReparentError(f"reparent: {frame!r} under {new_parent!r} would make a cycle")
            cur = state.parent(cur)

    # -- configurations

    def joint_index(self, name: str) -> int:
        """Index of joint ``name`` in the configuration vector."""
        try:
            return self._jidx[name]
        except KeyError:
            raise ConfigurationError(f"unknown joint {name!r}; robot joints: {', '.join(self.joint_names)}") from None

    def variable_indices(self, variables: Sequence[str]) -> np.ndarray:
        """Configuration-vector indices of joint names; unknown names are an error naming them all."""
        unknown = [v for v in variables if v not in self._jidx]
        if unknown:
            raise ConfigurationError(
                f"variables not in robot {self.spec.robot.source or self.name}: {', '.join(unknown)}"
            )
        return np.array([self._jidx[v] for v in variables], dtype=np.intp)

    def apply_mimics(self, q: np.ndarray, given: Iterable[int] = ()) -> np.ndarray:
        """Set mimic joints of ``q`` (in place, also returned) from their masters.

        Mimic joints whose index is in ``given`` keep their value.  ``q`` may be
        a single configuration or an array of them (last axis = joints).
        """
        given_set = set(int(i) for i in given)
        for m in self.mimics:
            if m.index not in given_set:
                q[..., m.index] = m.multiplier * q[..., m.master] + m.offset
        return q

    def q_from_dict(self, values: Mapping[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """The full configuration from ``{joint: value}``; unnamed joints keep ``base``.

        ``base`` defaults to :attr:`start_q`.  Mimic joints follow their master
        unless given.  Unknown names raise :class:`ConfigurationError`.
        """
        q = np.array(self.start_q if base is None else base, dtype=np.float64)
        if q.shape != (self.nq,):
            raise ConfigurationError(f"configuration needs {self.nq} values, got shape {q.shape}")
        idx = self.variable_indices(list(values))
        q[idx] = np.fromiter((float(v) for v in values.values()), dtype=np.float64, count=len(idx))
        return self.apply_mimics(q, idx)

    def q_to_dict(self, q: np.ndarray) -> dict[str, float]:
        """``{joint: value}`` of a full configuration."""
        q = self.check_q(q)
        return {n: float(q[self._jidx[n]]) for n in self.joint_names}

    def q_from_group(self, values: Sequence[float], base: np.ndarray | None = None) -> np.ndarray:
        """The full configuration from planning-group values (order of :attr:`group`)."""
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (len(self.group),):
            raise ConfigurationError(f"group {self.group} needs {len(self.group)} values, got shape {v.shape}")
        q = np.array(self.start_q if base is None else base, dtype=np.float64)
        q[self.group_indices] = v
        return self.apply_mimics(q, self.group_indices)

    def group_values(self, q: np.ndarray) -> np.ndarray:
        """The planning-group values of a full configuration."""
        return self.check_q(q)[self.group_indices].copy()

    def check_q(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        """``q`` as a float64 vector of the right length (ConfigurationError otherwise)."""
        a = np.asarray(q, dtype=np.float64)
        if a.shape != (self.nq,):
            raise ConfigurationError(
                f"configuration needs {self.nq} values ({', '.join(self.joint_names)}), got shape {a.shape}"
            )
        return a

    def motion_states(self, variables: Sequence[str], waypoints: np.ndarray, base: np.ndarray) -> np.ndarray:
        """Full configurations ``(n, nq)`` of a motion's waypoints.

        Joints the motion does not name keep their value in ``base``; mimic
        joints not named follow their master.
        """
        idx = self.variable_indices(variables)
        w = np.asarray(waypoints, dtype=np.float64)
        out = np.repeat(self.check_q(base)[None, :], w.shape[0], axis=0)
        out[:, idx] = w
        return self.apply_mimics(out, idx)

    def random_q(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform random configuration(s) within the joint limits (mimics applied); a
        continuous joint's angle is drawn from [-pi, pi]."""
        shape = (self.nq,) if n is None else (n, self.nq)
        q = rng.uniform(self.sample_lower, self.sample_upper, size=shape)
        return self.apply_mimics(q)

    def limit_violations(self, q: np.ndarray, tolerance: float = 0.0) -> list[str]:
        """Messages for joints of ``q`` outside their limits (empty when within)."""
        out: list[str] = []
        for k in np.flatnonzero((q < self.lower - tolerance) | (q > self.upper + tolerance)):
            n = self.joint_names[k]
            if q[k] < self.lower[k]:
                out.append(f"{n} below lower limit {self.lower[k]:g} (value {q[k]:.6g})")
            else:
                out.append(f"{n} above upper limit {self.upper[k]:g} (value {q[k]:.6g})")
        return out
