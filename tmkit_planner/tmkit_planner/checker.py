"""Validity checking of configurations, motions and whole plans (ROS-free).

A :class:`Checker` is the per-caller scratch data of a
:class:`~tmkit_planner.scene.SceneModel`, like ``pinocchio.Data`` is for a
``pinocchio.Model``: the scene model is shared and never changes, each thread
(or planner branch that runs concurrently) uses its own Checker.  A Checker
holds a Pinocchio ``Data``, its own copy of the (small) ``GeometryModel``
whose environment-object placements follow the current
:class:`~tmkit_planner.scene.SceneState`, and a ``GeometryData``.

Queries:

* :meth:`Checker.is_valid` -- fast boolean: joint limits, then a
  conservative bounding-volume filter (:mod:`tmkit_planner.bounds`: covering
  spheres, compiled; it never passes a state that can collide), and only for
  the states it cannot pass ``pin.computeCollisions`` on the full meshes with
  stop at the first collision.  The answer is always the full-mesh answer.
* :meth:`Checker.states_valid` / :meth:`Checker.all_valid` -- the same for a
  batch of configurations (one filter call for the batch).
* :meth:`Checker.check` -- every violation of one configuration, named
  (``collision panda_link1 <-> panda_hand``,
  ``panda_joint4 above upper limit -0.0698 (value 0.1)``), optionally clearance.
* :meth:`Checker.clearance` -- minimum distance over the pairs that can change
  with the configuration.
* :meth:`Checker.check_motion` / :meth:`Checker.check_plan` -- interpolate at
  a resolution (maximum joint step) and report the first violation.
* :meth:`Checker.frame_pose` -- world pose of any robot or environment frame.
* :meth:`Checker.reparent` -- move a frame under a new parent, keeping its
  world pose at the given configuration.

Allowed contacts (see also ``docs/scenes.md``):

1. SRDF ``disable_collisions`` pairs and the scene's ``allowed_collisions``
   are never checked.
2. An object held by the robot (its frame chain ends at a robot link) is not
   checked against the scene's ``gripper_links`` nor the robot link it hangs
   from: gripping implies contact.
3. Two environment objects may touch -- penetrate by at most the scene's
   ``contact_tolerance`` -- when one is the other's parent (a block on the
   table), when one is held and the other is the frame it was grasped from
   (until it is placed), or when one is held and the other is a ``surface`` or
   ``stackable`` (setting an object down).  Deeper penetration is a collision.
4. Pairs whose relative pose does not depend on the configuration (both on
   the same joint, e.g. two objects on the table, or a block on a block that is
   carried) are checked once per scene state instead of at every
   configuration; their result still makes every configuration invalid.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from . import bounds
from .planfile import Action, MotionPlan, Plan, Reparent
from .scene import WORLD, ConfigurationError, ReparentError, SceneModel, SceneState

__all__ = [
    "CLEARANCE_MODES",
    "DEFAULT_JUMP_TOLERANCE",
    "DEFAULT_RESOLUTION",
    "CheckReport",
    "Checker",
    "Clearance",
    "MotionCheck",
    "StateCheck",
    "check_plan",
    "start_configuration",
]

#: Default maximum joint step (rad, or m for prismatic joints) between checked states.
DEFAULT_RESOLUTION = 0.01
#: Pairs whose covering spheres overlap in more than this fraction of random
#: configurations are checked exactly on their own instead of by the filter.
HARD_PAIR_RATE = 0.5
#: Random configurations (fixed seed) the rate is measured on.
HARD_PAIR_SAMPLES = 64
#: States in the first batch of a motion given to the filter (later batches grow).
_FIRST_CHUNK = 8
#: Default tolerance for "first waypoint equals the current configuration".
DEFAULT_JUMP_TOLERANCE = 1e-6


@dataclass
class StateCheck:
    """Result of checking one configuration."""

    ok: bool
    violations: list[str]
    min_distance: float | None = None
    closest_pair: tuple[str, str] | None = None


@dataclass(frozen=True)
class Clearance:
    """Minimum distance over the configuration-dependent collision pairs."""

    distance: float
    pair: tuple[str, str] | None


@dataclass
class MotionCheck:
    """Result of checking one motion.

    On failure ``waypoint_index`` and ``parameter`` locate the first invalid
    state: ``(1 - t) * w[i] + t * w[i + 1]`` with ``i = waypoint_index`` and
    ``t = parameter`` in ``[0, 1)`` (``t = 0`` is the waypoint itself).
    ``q_end`` is the final configuration (the last waypoint) when ok.
    """

    ok: bool
    waypoint_index: int | None
    parameter: float | None
    violations: list[str]
    states_checked: int
    min_distance: float | None
    closest_pair: tuple[str, str] | None
    q_end: np.ndarray | None
    q_violation: np.ndarray | None = None


@dataclass
class CheckReport:
    """Result of checking a whole plan (first violation only).

    ``op_index`` is the index of the failing op in ``Plan.ops`` (None when the
    plan is valid, or when the start configuration itself is invalid);
    ``waypoint_index``/``parameter`` locate the state inside a motion (see
    :class:`MotionCheck`).  ``min_distance`` is the smallest clearance over
    the states where it was computed (None: not computed).  ``final_q`` and
    ``final_state`` are where the walk stopped.
    """

    ok: bool
    op_index: int | None
    waypoint_index: int | None
    parameter: float | None
    violations: list[str]
    states_checked: int
    min_distance: float | None
    motions: int
    closest_pair: tuple[str, str] | None = None
    configuration: dict[str, float] | None = None
    ops: int = 0
    resolution: float = DEFAULT_RESOLUTION
    final_q: np.ndarray | None = field(default=None, repr=False)
    final_state: SceneState | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (``min_distance`` is None when not computed)."""
        md = self.min_distance
        return {
            "ok": self.ok,
            "op_index": self.op_index,
            "waypoint_index": self.waypoint_index,
            "parameter": self.parameter,
            "violations": list(self.violations),
            "states_checked": self.states_checked,
            "motions": self.motions,
            "ops": self.ops,
            "min_distance": None if md is None or not math.isfinite(md) else md,
            "closest_pair": list(self.closest_pair) if self.closest_pair else None,
            "configuration": self.configuration,
            "resolution": self.resolution,
        }

    def summary(self) -> str:
        """One human-readable paragraph."""
        md = (
            "n/a" if self.min_distance is None or not math.isfinite(self.min_distance) else f"{self.min_distance:.4f} m"
        )
        if self.ok:
            pair = f" ({self.closest_pair[0]} <-> {self.closest_pair[1]})" if self.closest_pair else ""
            return (
                f"plan valid: {self.motions} motions, {self.states_checked} states checked at "
                f"resolution {self.resolution:g}, minimum clearance {md}{pair}"
            )
        where = "start configuration" if self.op_index is None else f"op {self.op_index}"
        if self.waypoint_index is not None:
            where += f", waypoint {self.waypoint_index}"
            if self.parameter:
                where += f" + {self.parameter:.4g} toward waypoint {self.waypoint_index + 1}"
        lines = [f"plan invalid at {where}:"] + [f"  {v}" for v in self.violations]
        lines.append(f"({self.states_checked} states checked, {self.motions} motions before the violation)")
        return "\n".join(lines)


def start_configuration(scene: SceneModel, start: Any = None) -> np.ndarray:
    """The full start configuration from None (the scene's), a vector,
    ``{joint: value}`` or a one-waypoint :class:`Plan` (TMKit's ``q0.tmp``).

    Joints a dict or plan does not name keep the scene's start value.
    Raises :class:`ConfigurationError`.
    """
    if start is None:
        return scene.start_q.copy()
    if isinstance(start, Plan):
        try:
            values = start.configuration()
        except ValueError as e:
            raise ConfigurationError(str(e)) from None
        return scene.q_from_dict(values)
    if isinstance(start, Mapping):
        return scene.q_from_dict(start)
    return scene.check_q(start).copy()


class Checker:
    """Per-caller scratch data and queries for one :class:`SceneModel`.

    ``prefilter=False`` turns the bounding-volume filter off (every state goes
    to the full-mesh check; the answers are the same, only slower): the
    reference for benchmarks and tests.

    Not thread-safe itself; use one Checker per thread.  Every query takes an
    optional ``state``; without it the last state set (initially the scene's
    initial state) is used.  Switching state costs a little (pair
    classification and the once-per-state checks) and is cached.
    """

    def __init__(self, scene: SceneModel, state: SceneState | None = None, prefilter: bool = True):
        self.scene = scene
        self.model = scene.model
        self.data = scene.model.createData()
        self.geometry_model = scene.geometry_model.copy()
        self.geometry_data = pin.GeometryData(self.geometry_model)
        _no_warm_start(self.geometry_data)
        self._n_pairs = len(scene.pairs)
        self._state: SceneState | None = None
        self._static_collisions: list[tuple[str, str]] = []
        self._tolerant_active: list[int] = []
        self._active: np.ndarray = np.zeros(self._n_pairs, dtype=bool)
        self._has_clearance_pairs = False
        self._broadphase: Any = None
        # bounding-volume prefilter (None when the model has joints it does not support)
        self._filter: bounds.PairFilter | None = None
        self._use_filter = prefilter and bounds.supported(self.model)
        self._robot_covers: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._hard_pairs: list[int] = []
        self._sample: np.ndarray | None = None
        self._kin: dict | None = None
        self.set_state(scene.initial_state if state is None else state)

    # ------------------------------------------------------------------ state

    @property
    def state(self) -> SceneState:
        """The scene state the Checker is currently set to."""
        assert self._state is not None
        return self._state

    def _anchor(self, state: SceneState, name: str) -> tuple[int, pin.SE3, str]:
        """(joint, placement in joint, robot frame or 'world') of environment frame ``name``."""
        scene = self.scene
        T = pin.SE3.Identity()
        cur = name
        seen = 0
        while cur in scene.frames:
            T = state.pose(cur) * T
            cur = state.parent(cur)
            seen += 1
            if seen > len(scene.frames):
                raise ReparentError(f"frame tree has a cycle through {name!r}")
        if cur == WORLD:
            return 0, T, WORLD
        f = self.model.frames[scene.robot_frame_id(cur)]
        return int(f.parentJoint), f.placement * T, cur

    def set_state(self, state: SceneState) -> None:
        """Make ``state`` current: place environment geometries, classify pairs,
        and run the once-per-state checks of configuration-independent pairs."""
        if state is self._state or (self._state is not None and state == self._state):
            return
        scene = self.scene
        gm, gd = self.geometry_model, self.geometry_data
        anchors = list(scene.geometry_parent_joint)
        carrier: dict[str, str] = {}  # held env frame -> robot frame it hangs from
        for name in scene.frames:
            joint, placement, top = self._anchor(state, name)
            if top != WORLD:
                carrier[name] = top
            g = scene.env_geometry.get(name)
            if g is not None:
                go = gm.geometryObjects[g]
                go.parentJoint = joint
                go.placement = placement
                anchors[g] = joint
        held_from = dict(state.grasped_from)
        tol = scene.contact_tolerance
        frames = scene.frames
        active = np.zeros(self._n_pairs, dtype=bool)
        static: list[int] = []
        tolerant_active: list[int] = []
        n_robot = scene.n_robot_geometries
        for k, ((ga, gb), (na, nb)) in enumerate(zip(scene.pairs, scene.pair_names, strict=True)):
            a_env, b_env = ga >= n_robot, gb >= n_robot
            margin = 0.0
            allowed = False
            if a_env != b_env:
                obj, link = (na, nb) if a_env else (nb, na)
                if obj in carrier and (link in scene.gripper_links or link == carrier[obj]):
                    allowed = True
            elif (
                a_env
                and b_env
                and (
                    state.parent(na) == nb
                    or state.parent(nb) == na
                    or held_from.get(na) == nb
                    or held_from.get(nb) == na
                    or (na in carrier and frames[nb].types & {"surface", "stackable"})
                    or (nb in carrier and frames[na].types & {"surface", "stackable"})
                )
            ):
                margin = -tol
            gd.collisionRequests[k].security_margin = margin
            if allowed:
                continue
            if anchors[ga] == anchors[gb]:
                static.append(k)
            else:
                active[k] = True
                if margin != 0.0:
                    tolerant_active.append(k)
        for k in range(self._n_pairs):
            if active[k]:
                gd.activateCollisionPair(k)
            else:
                gd.deactivateCollisionPair(k)
        self._active = active
        self._tolerant_active = tolerant_active
        self._has_clearance_pairs = int(active.sum()) > len(tolerant_active)
        # rebuilt per state so that it sees the new placements and pair flags
        self._broadphase = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(self.model, gm, gd)
        self._filter = self._make_filter(active) if self._use_filter else None
        # configuration-independent pairs: any configuration gives the same answer
        pin.updateGeometryPlacements(self.model, self.data, gm, gd, self.scene.start_q)
        coll: list[tuple[str, str]] = []
        for k in static:
            if pin.computeCollision(gm, gd, k):
                coll.append(scene.pair_names[k])
        self._static_collisions = _dedupe(coll)
        self._state = state

    def _make_filter(self, active: np.ndarray) -> bounds.PairFilter:
        """The bounding-volume filter for the current placements and active pairs."""
        scene, gm, gd = self.scene, self.geometry_model, self.geometry_data
        n_robot = scene.n_robot_geometries
        covers, joints, boxes = [], [], []
        for g, go in enumerate(gm.geometryObjects):
            if g < n_robot:
                cover = self._robot_covers.get(g)
                if cover is None:
                    cover = self._robot_covers[g] = bounds.sphere_cover(go.geometry, go.placement)
            else:
                cover = bounds.sphere_cover(go.geometry, go.placement)
            covers.append(cover)
            joints.append(int(go.parentJoint))
            if isinstance(go.geometry, coal.Box):
                pl = go.placement
                boxes.append(
                    (
                        pl.rotation.copy(),
                        pl.translation.copy(),
                        np.asarray(go.geometry.halfSide, dtype=np.float64).copy(),
                    )
                )
            else:
                boxes.append(None)
        ks = np.flatnonzero(active).tolist()
        pairs = [(scene.pairs[k][0], scene.pairs[k][1], float(gd.collisionRequests[k].security_margin)) for k in ks]
        if self._kin is None:
            self._kin = bounds.kinematic_tables(self.model)
        flt = bounds.PairFilter(self.model, covers, joints, boxes, pairs, self._kin)
        # pairs whose covers overlap in most configurations (a link resting just
        # above the floor, say) would flag nearly every state: they leave the
        # filter and get the exact check of their own (see _hard_pairs_ok)
        if self._sample is None:
            self._sample = np.ascontiguousarray(scene.random_q(np.random.default_rng(0), HARD_PAIR_SAMPLES))
        rates = flt.pair_hit_rates(self._sample)
        hard = [i for i, r in enumerate(rates) if r > HARD_PAIR_RATE]
        self._hard_pairs = [ks[i] for i in hard]
        if hard:
            keep = [i for i in range(len(ks)) if i not in set(hard)]
            flt = bounds.PairFilter(self.model, covers, joints, boxes, [pairs[i] for i in keep], self._kin)
        return flt

    def _hard_pairs_ok(self, q: np.ndarray) -> bool:
        """Exact check of the pairs the filter leaves out, at ``q``."""
        gm, gd = self.geometry_model, self.geometry_data
        pin.updateGeometryPlacements(self.model, self.data, gm, gd, q)
        return all(not pin.computeCollision(gm, gd, k) for k in self._hard_pairs)

    # ------------------------------------------------------------------ poses

    def frame_pose(self, name: str, q: np.ndarray, state: SceneState | None = None) -> pin.SE3:
        """World pose of a robot frame, ``world`` or an environment frame at ``q``."""
        state = self.state if state is None else state
        q = self.scene.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return self._pose_after_fk(name, state)

    def _pose_after_fk(self, name: str, state: SceneState) -> pin.SE3:
        if name in self.scene.frames:
            joint, placement, _ = self._anchor(state, name)
            return self.data.oMi[joint] * placement
        fid = self.scene.robot_frame_id(name)
        return pin.updateFramePlacement(self.model, self.data, fid).copy()

    def reparent(self, state: SceneState, q: np.ndarray, frame: str, new_parent: str) -> SceneState:
        """The state with ``frame`` under ``new_parent``, keeping its world pose at ``q``.

        Moving an object under a robot frame (directly or via an object the
        robot holds) grasps it: the frame it was on is remembered in
        ``grasped_from`` (contact with it stays allowed until it is placed).
        Moving it under a frame that does not hang from the robot places it.
        Raises :class:`ReparentError` for unknown frames, fixed (not
        ``moveable``) frames and cycles.
        """
        self.scene.check_reparent(state, frame, new_parent)
        q = self.scene.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        world_frame = self._pose_after_fk(frame, state)
        world_parent = self._pose_after_fk(new_parent, state) if new_parent != WORLD else pin.SE3.Identity()
        rel = world_parent.inverse() * world_frame
        # does the new parent hang from the robot?
        cur = new_parent
        while cur in self.scene.frames:
            cur = state.parent(cur)
        held = cur != WORLD
        grasped_from: str | None = None
        if held:
            grasped_from = state.held_from(frame)
            if grasped_from is None:
                old = state.parent(frame)
                grasped_from = old if old in self.scene.frames else None
        new_state = state.with_parent(frame, new_parent, rel, grasped_from=grasped_from)
        return new_state

    # ------------------------------------------------------------------ single states

    def is_valid(self, q: np.ndarray, state: SceneState | None = None) -> bool:
        """True when ``q`` is within the joint limits and collision-free.

        The fast path for planners: no distances, stops at the first
        collision.  ``q`` must be a float64 vector of length ``scene.nq``.
        """
        if state is not None and state is not self._state:
            self.set_state(state)
        if self._static_collisions:
            return False
        scene = self.scene
        if (q < scene.lower).any() or (q > scene.upper).any():
            return False
        f = self._filter
        if f is not None and not f.maybe_colliding_one(q):
            return not self._hard_pairs or self._hard_pairs_ok(q)
        return not pin.computeCollisions(self.model, self.data, self._broadphase, q, True)

    def states_valid(self, states: np.ndarray, state: SceneState | None = None) -> np.ndarray:
        """:meth:`is_valid` for each row of ``states`` ``(n, nq)``: a boolean array."""
        if state is not None and state is not self._state:
            self.set_state(state)
        Q = np.ascontiguousarray(states, dtype=np.float64)
        n = Q.shape[0]
        if self._static_collisions:
            return np.zeros(n, dtype=bool)
        ok = ~((self.scene.lower > Q) | (self.scene.upper < Q)).any(axis=1)
        rows = np.flatnonzero(ok)
        f = self._filter
        if f is not None:
            flagged = f.maybe_colliding(Q[rows])
            if self._hard_pairs:
                for k in rows[~flagged].tolist():
                    ok[k] = self._hard_pairs_ok(Q[k])
            rows = rows[flagged]
        model, data, bp = self.model, self.data, self._broadphase
        for k in rows.tolist():
            if pin.computeCollisions(model, data, bp, Q[k], True):
                ok[k] = False
        return ok

    def near(self, states: np.ndarray, state: SceneState | None = None) -> np.ndarray:
        """For each row of ``states`` ``(n, nq)``: True where the bounding spheres of some
        active pair overlap, so that contact is not ruled out near that state (every row
        without the prefilter, or when some pairs are checked outside it)."""
        if state is not None and state is not self._state:
            self.set_state(state)
        Q = np.ascontiguousarray(states, dtype=np.float64)
        f = self._filter
        if f is None or self._hard_pairs:
            return np.ones(Q.shape[0], dtype=bool)
        return f.maybe_colliding(Q)

    def all_valid(
        self, states: np.ndarray, order: Sequence[int] | None = None, state: SceneState | None = None
    ) -> bool:
        """True when every row of ``states`` is valid (:meth:`is_valid`); stops at
        the first invalid one.  ``order``: the order in which the rows the
        filter cannot pass are checked exactly (default: row order), e.g. a
        bisection order that finds a collision in the middle of a motion early."""
        if state is not None and state is not self._state:
            self.set_state(state)
        if self._static_collisions:
            return False
        Q = np.ascontiguousarray(states, dtype=np.float64)
        if ((self.scene.lower > Q) | (self.scene.upper < Q)).any():
            return False
        f = self._filter
        model, data, bp = self.model, self.data, self._broadphase
        n = Q.shape[0]
        if f is None:
            for k in order if order is not None else range(n):
                if pin.computeCollisions(model, data, bp, Q[k], True):
                    return False
            return True
        idx = np.asarray(order, dtype=np.intp) if order is not None else np.arange(n)
        hard = self._hard_pairs
        # growing chunks in the given order: an invalid motion is usually
        # rejected after a few states, a valid one costs few filter calls
        a, size = 0, _FIRST_CHUNK
        while a < idx.size:
            rows = idx[a : a + size]
            flagged = f.maybe_colliding(Q[rows])
            for k, fl in zip(rows.tolist(), flagged.tolist(), strict=True):
                if fl:
                    if pin.computeCollisions(model, data, bp, Q[k], True):
                        return False
                elif hard and not self._hard_pairs_ok(Q[k]):
                    return False
            a += size
            size *= 4
        return True

    def collisions(self, q: np.ndarray, state: SceneState | None = None) -> list[tuple[str, str]]:
        """Every colliding pair at ``q`` as (name, name), deduplicated."""
        if state is not None:
            self.set_state(state)
        q = self.scene.check_q(q)
        out = list(self._static_collisions)
        gd = self.geometry_data
        # the broad phase answers "any collision?" fast; name pairs only when there is one
        if not pin.computeCollisions(self.model, self.data, self._broadphase, q, True):
            return out
        if pin.computeCollisions(self.model, self.data, self.geometry_model, gd, q, False):
            names = self.scene.pair_names
            results = gd.collisionResults
            for k in np.flatnonzero(self._active).tolist():
                if results[k].isCollision():
                    out.append(names[k])
        return _dedupe(out)

    def clearance(self, q: np.ndarray, state: SceneState | None = None) -> Clearance:
        """Minimum distance over the configuration-dependent, non-touching pairs.

        Allowed pairs, configuration-independent pairs and pairs that may
        touch (rule 3 of the module docstring) are left out; ``inf`` when no
        pair is left.  The distance is 0 or negative when a pair collides.
        """
        if state is not None:
            self.set_state(state)
        q = self.scene.check_q(q)
        gm, gd = self.geometry_model, self.geometry_data
        if not self._has_clearance_pairs:
            return Clearance(math.inf, None)
        for k in self._tolerant_active:
            gd.deactivateCollisionPair(k)
        try:
            k = pin.computeDistances(self.model, self.data, gm, gd, q)
        finally:
            for j in self._tolerant_active:
                gd.activateCollisionPair(j)
        if k < 0 or k >= self._n_pairs:
            return Clearance(math.inf, None)
        return Clearance(float(gd.distanceResults[k].min_distance), self.scene.pair_names[k])

    def check(self, q: np.ndarray, state: SceneState | None = None, distance: bool = False) -> StateCheck:
        """Every violation at ``q``: joint limits, then collisions (named).

        With ``distance=True`` the clearance is computed too.
        """
        if state is not None:
            self.set_state(state)
        q = self.scene.check_q(q)
        violations = self.scene.limit_violations(q)
        violations += [f"collision {a} <-> {b}" for a, b in self.collisions(q)]
        res = StateCheck(ok=not violations, violations=violations)
        if distance:
            c = self.clearance(q)
            res.min_distance, res.closest_pair = c.distance, c.pair
        return res

    # ------------------------------------------------------------------ motions

    def check_path(
        self,
        states: np.ndarray,
        state: SceneState | None = None,
        resolution: float = DEFAULT_RESOLUTION,
        clearance: str = "none",
    ) -> MotionCheck:
        """Check full configurations ``states`` ``(n, nq)`` as a piecewise-linear path.

        Each segment is split so that no joint moves more than ``resolution``
        between checked states; the first invalid state is reported.
        ``clearance`` is where the minimum distance is computed: ``"none"``,
        ``"waypoints"`` or ``"states"`` (every checked state; distances cost
        about 100x a boolean check with full meshes).
        """
        if state is not None:
            self.set_state(state)
        _check_clearance_mode(clearance)
        at_states = clearance == "states"
        at_waypoints = clearance == "waypoints"
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError(f"resolution must be a positive number, got {resolution!r}")
        W = np.asarray(states, dtype=np.float64)
        if W.ndim != 2 or W.shape[1] != self.scene.nq or W.shape[0] == 0:
            raise ConfigurationError(f"path needs shape (n, {self.scene.nq}), got {W.shape}")
        lower, upper = self.scene.lower, self.scene.upper
        model, data, bp = self.model, self.data, self._broadphase
        best = Clearance(math.inf, None)
        n_checked = 0
        static_bad = bool(self._static_collisions)
        flt = self._filter
        fast = flt is not None and clearance == "none"

        def fail(i: int, t: float, q: np.ndarray) -> MotionCheck:
            sc = self.check(q)
            viol = sc.violations or ["invalid state (no violation found on re-check)"]
            md = best.distance if best.pair is not None else None
            return MotionCheck(False, i, t, viol, n_checked, md, best.pair, None, q.copy())

        for i in range(W.shape[0]):
            a = W[i]
            if i == 0:
                seg = a[None, :]
                ts = np.zeros(1)
                base_i = 0
            else:
                prev = W[i - 1]
                d = float(np.max(np.abs(a - prev)))
                steps = max(1, int(math.ceil(d / resolution - 1e-12)))
                ts = np.arange(1, steps + 1, dtype=np.float64) / steps
                seg = prev[None, :] + ts[:, None] * (a - prev)[None, :]
                seg[-1] = a
                base_i = i - 1
            bad = np.flatnonzero(((seg < lower) | (seg > upper)).any(axis=1))
            first_bad = int(bad[0]) if bad.size else seg.shape[0]
            if fast and not static_bad:
                # the filter passes most states; the rest get the exact check, in order
                seg = np.ascontiguousarray(seg)
                hit = first_bad
                hard = self._hard_pairs
                a, size = 0, _FIRST_CHUNK * 4
                while a < first_bad and hit == first_bad:
                    b = min(first_bad, a + size)
                    flags = flt.maybe_colliding(seg[a:b])
                    for k in range(a, b):
                        if (
                            pin.computeCollisions(model, data, bp, seg[k], True)
                            if flags[k - a]
                            else (hard and not self._hard_pairs_ok(seg[k]))
                        ):
                            hit = k
                            break
                    a, size = b, size * 4
                if hit < seg.shape[0]:
                    n_checked += hit + 1
                    t = float(ts[hit])
                    if t >= 1.0:
                        return fail(i, 0.0, seg[hit])
                    return fail(base_i, t, seg[hit])
                n_checked += seg.shape[0]
                continue
            for k in range(seg.shape[0]):
                q = seg[k]
                n_checked += 1
                if static_bad or k == first_bad or pin.computeCollisions(model, data, bp, q, True):
                    t = float(ts[k])
                    if t >= 1.0:
                        return fail(i, 0.0, q)
                    return fail(base_i, t, q)
                if at_states or (at_waypoints and k == seg.shape[0] - 1):
                    c = self.clearance(q)
                    if c.distance < best.distance:
                        best = c
        md = best.distance if best.pair is not None else None
        return MotionCheck(True, None, None, [], n_checked, md, best.pair, W[-1].copy())

    def check_motion(
        self,
        motion: MotionPlan,
        q_current: np.ndarray | None = None,
        state: SceneState | None = None,
        resolution: float = DEFAULT_RESOLUTION,
        jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
        clearance: str = "none",
    ) -> MotionCheck:
        """Check one motion plan starting from ``q_current`` (default: scene start).

        Joints the motion does not name keep their value in ``q_current``.  A
        first waypoint farther than ``jump_tolerance`` from ``q_current`` (in
        any named joint) is a violation at waypoint 0; variables not in the
        robot are a violation naming them.  ``clearance``: see :meth:`check_path`.
        """
        if state is not None:
            self.set_state(state)
        scene = self.scene
        q0 = scene.start_q if q_current is None else scene.check_q(q_current)
        try:
            idx = scene.variable_indices(motion.variables)
        except ConfigurationError as e:
            return MotionCheck(False, None, None, [str(e)], 0, None, None, None)
        jump = np.abs(motion.waypoints[0] - q0[idx])
        bad = np.flatnonzero(jump > jump_tolerance)
        if bad.size:
            viol = [
                f"jump: {motion.variables[j]} starts at {motion.waypoints[0][j]:.6g} but the current "
                f"value is {q0[idx[j]]:.6g} (|difference| {jump[j]:.3g} > {jump_tolerance:g})"
                for j in bad
            ]
            return MotionCheck(
                False,
                0,
                0.0,
                viol,
                0,
                None,
                None,
                None,
                scene.motion_states(motion.variables, motion.waypoints[:1], q0)[0],
            )
        states = scene.motion_states(motion.variables, motion.waypoints, q0)
        return self.check_path(states, resolution=resolution, clearance=clearance)

    def check_plan(
        self,
        plan: Plan,
        start: Any = None,
        state: SceneState | None = None,
        resolution: float = DEFAULT_RESOLUTION,
        jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
        clearance: str = "waypoints",
    ) -> CheckReport:
        """Walk ``plan`` from ``start`` (see :func:`start_configuration`) and ``state``
        (default: the scene's initial state), applying reparents and checking
        every motion; stop at the first violation.

        ``clearance`` says where the reported minimum distance is computed:
        ``"waypoints"`` (default: the start, every waypoint and every state
        after a reparent), ``"states"`` (every checked state, slow with full
        meshes) or ``"none"``.  Collision checking itself always covers every
        interpolated state.
        """
        _check_clearance_mode(clearance)
        scene = self.scene
        q = start_configuration(scene, start)
        st = scene.initial_state if state is None else state
        self.set_state(st)
        n_motions = 0
        total = 0
        best = Clearance(math.inf, None)

        def report(
            ok: bool, op: int | None, wp: int | None, t: float | None, viol: list[str], qv: np.ndarray | None
        ) -> CheckReport:
            md = best.distance if best.pair is not None else None
            return CheckReport(
                ok=ok,
                op_index=op,
                waypoint_index=wp,
                parameter=t,
                violations=viol,
                states_checked=total,
                min_distance=md,
                motions=n_motions,
                closest_pair=best.pair,
                configuration=None if qv is None else scene.q_to_dict(qv),
                ops=len(plan.ops),
                resolution=resolution,
                final_q=q.copy(),
                final_state=st,
            )

        want = clearance != "none"
        sc = self.check(q, distance=want)
        total += 1
        if not sc.ok:
            return report(False, None, None, None, [f"start configuration: {v}" for v in sc.violations], q)
        if sc.min_distance is not None and sc.closest_pair is not None:
            best = Clearance(sc.min_distance, sc.closest_pair)
        from .walk import WalkError, walk  # local: only check_plan walks plans here

        steps = walk(scene, plan, start_q=q, start_state=st, checker=self)
        while True:
            try:
                step = next(steps, None)
            except WalkError as e:  # a reparent of an unknown or fixed frame, unknown motion variables
                return report(False, e.op_index, None, None, [str(e.error if e.error is not None else e.message)], None)
            if step is None:
                break
            i, op = step.index, step.op
            if isinstance(op, Action):
                continue
            if isinstance(op, Reparent):
                st = step.state_after
                self.set_state(st)
                sc = self.check(q, distance=want)
                total += 1
                if not sc.ok:
                    return report(False, i, None, None, [f"after reparent: {v}" for v in sc.violations], q)
                if sc.min_distance is not None and sc.closest_pair is not None and sc.min_distance < best.distance:
                    best = Clearance(sc.min_distance, sc.closest_pair)
                continue
            assert isinstance(op, MotionPlan)
            mc = self.check_motion(op, q, resolution=resolution, jump_tolerance=jump_tolerance, clearance=clearance)
            total += mc.states_checked
            if mc.min_distance is not None and mc.closest_pair is not None and mc.min_distance < best.distance:
                best = Clearance(mc.min_distance, mc.closest_pair)
            if not mc.ok:
                return report(False, i, mc.waypoint_index, mc.parameter, mc.violations, mc.q_violation)
            n_motions += 1
            q = step.q_after
        return report(True, None, None, None, [], None)


def _no_warm_start(gd: Any) -> None:
    """Make every collision query of ``gd`` independent of the queries before it.

    Pinocchio's GeometryData warm-starts GJK with the previous query's result
    (coal's cached guess).  At an exact face-to-face contact (a block lifted off
    the block it stood on) a stale guess can make EPA fail and report a collision
    with depth -DBL_MAX that a fresh query does not see, so the same state was
    valid or not depending on what the checker had checked before.  A fixed
    initial guess gives every caller (planner, executor, monitor) the same answer.
    """
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # coal: use gjk_initial_guess instead
        for req in gd.collisionRequests:
            req.enable_cached_gjk_guess = False
            req.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess


def check_plan(
    scene: SceneModel,
    plan: Plan,
    start: Any = None,
    resolution: float = DEFAULT_RESOLUTION,
    jump_tolerance: float = DEFAULT_JUMP_TOLERANCE,
    clearance: str = "waypoints",
) -> CheckReport:
    """Check ``plan`` with a fresh :class:`Checker` (see :meth:`Checker.check_plan`)."""
    return Checker(scene).check_plan(
        plan, start=start, resolution=resolution, jump_tolerance=jump_tolerance, clearance=clearance
    )


CLEARANCE_MODES = ("none", "waypoints", "states")


def _check_clearance_mode(mode: str) -> None:
    if mode not in CLEARANCE_MODES:
        raise ValueError(f"clearance must be one of {', '.join(CLEARANCE_MODES)}, got {mode!r}")


def _dedupe(pairs: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    seen: set[frozenset[str]] = set()
    out: list[tuple[str, str]] = []
    for a, b in pairs:
        key = frozenset((a, b))
        if key not in seen:
            seen.add(key)
            out.append((a, b))
    return out
