"""The Checker: per-caller scratch data of a scene model, and its single-state queries."""

from __future__ import annotations

import functools
import math
import warnings
from collections import deque
from collections.abc import Sequence
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ..scene.errors import ReparentError
from ..scene.model import SceneModel
from ..scene.spec import WORLD
from ..scene.state import SceneState
from . import prefilter as spheres
from .motions import MotionChecks
from .results import FIRST_CHUNK, Clearance, StateCheck, dedupe

#: Pairs whose covering spheres overlap in more than this fraction of random
#: configurations are checked exactly on their own instead of by the filter.
HARD_PAIR_RATE = 0.5
#: Random configurations (fixed seed) the rate is measured on.
HARD_PAIR_SAMPLES = 64
#: Most rows the filter takes in one call in the batch checks (its output has room for
#: every pair of every row).
BATCH_ROWS = 512

_F8 = np.dtype(np.float64)


class Checker(MotionChecks):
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
        # what geometry_data holds now (None/NaN: not set yet); a new state changes only what differs
        self._applied_active: np.ndarray | None = None
        self._margins = np.full(self._n_pairs, np.nan)
        self._has_clearance_pairs = False
        self._broadphase: Any = None
        # bounding-volume prefilter (None when the model has joints it does not support),
        # built for a state when a query first needs it (see _filter)
        self._filter_built: spheres.PairFilter | None = None
        self._filter_stale = False
        self._use_filter = prefilter and spheres.supported(self.model)
        self._robot_covers: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._hard_pairs_built: list[int] = []
        self._sample: np.ndarray | None = None
        self._cover_tables: tuple[list, list, list] | None = None
        self._kin: dict | None = None
        # the one-state fast path (None: not built for this state yet; (): there is none, see _fast_path)
        self._fast: tuple | None = None
        self._q_shape = (scene.nq,)
        self._cand_buf: np.ndarray | None = None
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
        margins = np.zeros(self._n_pairs)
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
            margins[k] = margin
            if allowed:
                continue
            if anchors[ga] == anchors[gb]:
                static.append(k)
            else:
                active[k] = True
                if margin != 0.0:
                    tolerant_active.append(k)
        # only the pairs whose margin or activity changed are touched (each access of
        # geometry_data's requests goes through a Python wrapper of its own)
        requests = gd.collisionRequests
        for k in np.flatnonzero(margins != self._margins).tolist():
            requests[k].security_margin = float(margins[k])
        self._margins = margins
        prev = self._applied_active
        for k in range(self._n_pairs) if prev is None else np.flatnonzero(active != prev).tolist():
            if active[k]:
                gd.activateCollisionPair(k)
            else:
                gd.deactivateCollisionPair(k)
        self._active = self._applied_active = active
        self._tolerant_active = tolerant_active
        self._has_clearance_pairs = int(active.sum()) > len(tolerant_active)
        # rebuilt per state so that it sees the new placements and pair flags
        self._broadphase = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(self.model, gm, gd)
        self._cover_tables = None
        self._filter_built, self._hard_pairs_built = None, []
        self._fast = None
        self._filter_stale = self._use_filter  # built by the first query that needs it
        # configuration-independent pairs: any configuration gives the same answer
        pin.updateGeometryPlacements(self.model, self.data, gm, gd, self.scene.start_q)
        coll: list[tuple[str, str]] = []
        for k in static:
            if pin.computeCollision(gm, gd, k):
                coll.append(scene.pair_names[k])
        self._static_collisions = dedupe(coll)
        self._state = state

    @property
    def _filter(self) -> spheres.PairFilter | None:
        """The bounding-volume filter of the current state, built on first use: a state that
        is only checked once (after a reparent) does not pay for a filter it never uses."""
        if self._filter_stale:
            self._filter_stale = False
            self._filter_built = self._make_filter(self._active)
        return self._filter_built

    @property
    def _hard_pairs(self) -> list[int]:
        """Active pairs the filter leaves to the exact check (see :meth:`_make_filter`)."""
        if self._filter_stale:
            self._filter  # noqa: B018 - builds the filter and its hard pairs
        return self._hard_pairs_built

    def _covers(self) -> tuple[list, list, list]:
        """``(covers, joints, boxes)`` of every geometry at the current placements (cached per state)."""
        if self._cover_tables is not None:
            return self._cover_tables
        gm = self.geometry_model
        n_robot = self.scene.n_robot_geometries
        covers, joints, boxes = [], [], []
        for g, go in enumerate(gm.geometryObjects):
            if g < n_robot:
                cover = self._robot_covers.get(g)
                if cover is None:
                    cover = self._robot_covers[g] = spheres.sphere_cover(go.geometry, go.placement)
            else:
                cover = spheres.sphere_cover(go.geometry, go.placement)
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
        self._cover_tables = (covers, joints, boxes)
        return self._cover_tables

    def _make_filter(self, active: np.ndarray) -> spheres.PairFilter:
        """The bounding-volume filter for the current placements and active pairs."""
        scene = self.scene
        covers, joints, boxes = self._covers()
        ks = sorted(np.flatnonzero(active).tolist(), key=self._pair_cost)
        margins = self._margins
        pairs = [(scene.pairs[k][0], scene.pairs[k][1], float(margins[k])) for k in ks]
        if self._kin is None:
            self._kin = spheres.kinematic_tables(self.model)
        limits = (scene.lower, scene.upper)
        flt = spheres.PairFilter(self.model, covers, joints, boxes, pairs, self._kin, limits, ks)
        # pairs whose covers overlap in most configurations (a link resting just
        # above the floor, say) would be a candidate in nearly every state: they
        # leave the filter and go to the narrow phase in every state (_hard_pairs)
        if self._sample is None:
            self._sample = np.ascontiguousarray(scene.random_q(np.random.default_rng(0), HARD_PAIR_SAMPLES))
        rates = flt.pair_hit_rates(self._sample)
        hard = [i for i, r in enumerate(rates) if r > HARD_PAIR_RATE]
        self._hard_pairs_built = [ks[i] for i in hard]
        if hard:
            keep = [i for i in range(len(ks)) if i not in set(hard)]
            flt = spheres.PairFilter(
                self.model, covers, joints, boxes, [pairs[i] for i in keep], self._kin, limits, [ks[i] for i in keep]
            )
        return flt

    def _pair_cost(self, k: int) -> tuple[int, int]:
        """Order of the pairs in the filter, so that the exact check of a state's candidate pairs
        meets a collision early: pairs with a primitive side (box, sphere: a link against the
        table or the floor, cheap and the most common collisions) first, then mesh against
        mesh, fewer triangles first."""
        gos = self.geometry_model.geometryObjects
        tris = [
            int(g.num_tris) if isinstance(g, coal.BVHModelBase) else 0
            for g in (gos[self.scene.pairs[k][0]].geometry, gos[self.scene.pairs[k][1]].geometry)
        ]
        return (int(min(tris) > 0), sum(tris))

    def moving_pairs(self) -> list[tuple[int, float]]:
        """The configuration-dependent pairs of the current state that must stay apart:
        ``(pair index, security margin)`` (the margin is ``-contact_tolerance`` for an
        object and its support, else 0).  Allowed and configuration-independent pairs
        are left out."""
        return [(k, float(self._margins[k])) for k in np.flatnonzero(self._active).tolist()]

    def static_collisions(self) -> list[tuple[str, str]]:
        """Configuration-independent pairs that collide in the current state (any
        configuration is invalid while there is one)."""
        return list(self._static_collisions)

    def cover_tables(self) -> tuple[list, list, list] | None:
        """``(covers, joints, boxes)`` of every geometry in the current state, as
        :class:`spheres.PairFilter` takes them; None when the model has joints the
        bounding volumes do not support."""
        if not spheres.supported(self.model):
            return None
        return self._covers()

    def kinematic_tables(self) -> dict:
        """:func:`spheres.kinematic_tables` of the model (built once)."""
        if self._kin is None:
            self._kin = spheres.kinematic_tables(self.model)
        return self._kin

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

    def _fast_path(self) -> tuple:
        """``(kernel, IT, FT, X, K, n_pairs, hard)`` of :meth:`is_valid` for the current state
        (see :meth:`spheres.PairFilter.one_state_kernel`; the keys are the pairs' indices;
        ``hard``: the pairs left out of the filter), or ``()`` where the state has no
        fast path (no filter, or a configuration-independent collision)."""
        f = self._filter
        if f is None or self._static_collisions:
            self._fast = ()
        else:
            self._fast = (*f.one_state_kernel(), list(self._hard_pairs))
        return self._fast

    def _collide(self, q: np.ndarray, pairs: Sequence[int]) -> bool:
        """True when one of the pairs ``pairs`` (global indices, in that order) collides at ``q``
        on the full meshes: the narrow phase of the pairs the filter could not pass."""
        gm, gd = self.geometry_model, self.geometry_data
        pin.updateGeometryPlacements(self.model, self.data, gm, gd, q)
        return any(pin.computeCollision(gm, gd, k) for k in pairs)

    def is_valid(self, q: np.ndarray, state: SceneState | None = None) -> bool:
        """True when ``q`` is within the joint limits and collision-free.

        The fast path for planners: no distances, stops at the first
        collision.  ``q`` must be a float64 vector of length ``scene.nq``.
        One compiled call checks the limits and the covers of every active
        pair; only the pairs whose covers overlap go to the narrow phase on
        the full meshes (cheap pairs first), none when no cover overlaps.
        """
        if state is not None and state is not self._state:
            self.set_state(state)
        fast = self._fast
        if fast is None:
            fast = self._fast_path()
        if not fast or q.__class__ is not np.ndarray or q.dtype is not _F8 or q.shape != self._q_shape:
            return self._is_valid_checked(q)
        if not q.flags.c_contiguous:
            q = q.copy()
        kernel, IT, FT, X, K, m, hard = fast
        n = kernel(q, IT, FT, X, K)
        if n == 0:
            return not hard or not self._collide(q, hard)
        if n < 0:
            return False
        return not self._collide(q, K[m : m + n].tolist() + hard if hard else K[m : m + n].tolist())

    def _is_valid_checked(self, q: np.ndarray) -> bool:
        """:meth:`is_valid` without the fast path's assumptions: ``q`` of any array type (a
        ``ValueError`` for a wrong length), a state without a filter or with a
        configuration-independent collision."""
        if self._static_collisions:
            return False
        scene = self.scene
        q = np.ascontiguousarray(q, dtype=np.float64)
        if q.shape != self._q_shape:
            raise ValueError(f"a configuration of {scene.nq} values expected, got shape {q.shape}")
        if (q < scene.lower).any() or (q > scene.upper).any():
            return False
        f = self._filter
        if f is not None:
            c = f.candidates_one(q)
            if c is None:
                return False
            return not self._collide(q, c.tolist() + self._hard_pairs)
        return not pin.computeCollisions(self.model, self.data, self._broadphase, q, True)

    def _rows_valid(
        self, Q: np.ndarray, order: np.ndarray | None = None, stop: bool = False, first: int = BATCH_ROWS
    ) -> np.ndarray | int:
        """Validity of the rows of ``Q`` (C-contiguous float64 ``(n, nq)``; the filter present,
        no configuration-independent collision), in the order ``order`` (default: row order),
        in chunks of ``first`` rows, then 4x as many each time up to :data:`BATCH_ROWS`.
        ``stop``: the position in the order of the first invalid row (the number of rows if
        none) instead of the boolean array."""
        f = self._filter
        assert f is not None
        hard = self._hard_pairs
        n = Q.shape[0] if order is None else order.shape[0]
        ok = None if stop else np.ones(n, dtype=bool)
        buf = self._cand_buf
        if buf is None or buf.shape[0] < BATCH_ROWS * f.n_pairs:
            buf = self._cand_buf = np.empty(max(1, BATCH_ROWS * f.n_pairs), dtype=np.int64)
        a, size = 0, min(first, BATCH_ROWS)
        while a < n:
            b = min(n, a + size)
            sub = Q[a:b] if order is None else Q[order[a:b]]
            count, cand = f.candidates(sub, buf)
            if hard or count.any():
                # each row's candidates follow the previous rows' (rows outside the limits have none)
                start = np.cumsum(np.maximum(count, 0)) - np.maximum(count, 0)
                for i in range(b - a) if hard else np.flatnonzero(count).tolist():
                    c = int(count[i])
                    if c < 0:
                        bad = True
                    elif c == 0 and not hard:
                        continue
                    else:
                        s0 = int(start[i])
                        bad = self._collide(sub[i], cand[s0 : s0 + c].tolist() + hard)
                    if bad:
                        if ok is None:
                            return a + i
                        ok[a + i] = False
            a, size = b, min(size * 4, BATCH_ROWS)
        return n if ok is None else ok

    def states_valid(self, states: np.ndarray, state: SceneState | None = None) -> np.ndarray:
        """:meth:`is_valid` for each row of ``states`` ``(n, nq)``: a boolean array."""
        if state is not None and state is not self._state:
            self.set_state(state)
        Q = np.ascontiguousarray(states, dtype=np.float64)
        n = Q.shape[0]
        if self._static_collisions:
            return np.zeros(n, dtype=bool)
        if self._filter is not None:
            if Q.ndim != 2 or Q.shape[1] != self.scene.nq:
                raise ValueError(f"configurations of shape (N, {self.scene.nq}) expected, got {Q.shape}")
            return self._rows_valid(Q)
        ok = ~((self.scene.lower > Q) | (self.scene.upper < Q)).any(axis=1)
        model, data, bp = self.model, self.data, self._broadphase
        for k in np.flatnonzero(ok).tolist():
            if pin.computeCollisions(model, data, bp, Q[k], True):
                ok[k] = False
        return ok

    def all_valid(
        self, states: np.ndarray, order: Sequence[int] | None = None, state: SceneState | None = None
    ) -> bool:
        """True when every row of ``states`` is valid (:meth:`is_valid`); stops at
        the first invalid one.  ``order``: the order in which the rows are
        checked (default: row order), e.g. a bisection order that finds a
        collision in the middle of a motion early."""
        if state is not None and state is not self._state:
            self.set_state(state)
        if self._static_collisions:
            return False
        Q = np.ascontiguousarray(states, dtype=np.float64)
        if ((self.scene.lower > Q) | (self.scene.upper < Q)).any():
            return False
        n = Q.shape[0]
        if self._filter is None:
            model, data, bp = self.model, self.data, self._broadphase
            for k in order if order is not None else range(n):
                if pin.computeCollisions(model, data, bp, Q[k], True):
                    return False
            return True
        idx = np.asarray(order, dtype=np.intp) if order is not None else None
        # growing chunks in the given order: an invalid motion is usually
        # rejected after a few states, a valid one costs few filter calls
        return self._rows_valid(Q, idx, stop=True, first=FIRST_CHUNK) == (n if idx is None else idx.shape[0])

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
        return dedupe(out)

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

    def distance_between(
        self, q: np.ndarray, a: frozenset[str], b: frozenset[str], state: SceneState | None = None
    ) -> float:
        """Smallest distance between the geometries of the links or frames ``a`` and those of
        ``b`` at ``q`` (0 or less where they touch or overlap; ``inf`` when no pair joins them),
        whatever pairs the state allows: a gripper closing on the object it is about to hold."""
        if state is not None:
            self.set_state(state)
        q = self.scene.check_q(q)
        gm, gd = self.geometry_model, self.geometry_data
        pin.updateGeometryPlacements(self.model, self.data, gm, gd, q)
        best = math.inf
        for k, (na, nb) in enumerate(self.scene.pair_names):
            if (na in a and nb in b) or (na in b and nb in a):
                best = min(best, float(pin.computeDistance(gm, gd, k).min_distance))
        return best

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


def _no_warm_start(gd: Any) -> None:
    """Make every collision query of ``gd`` independent of the queries before it.

    Pinocchio's GeometryData warm-starts GJK with the previous query's result
    (coal's cached guess).  At an exact face-to-face contact (a block lifted off
    the block it stood on) a stale guess can make EPA fail and report a collision
    with depth -DBL_MAX that a fresh query does not see, so the same state was
    valid or not depending on what the checker had checked before.  A fixed
    initial guess gives every caller (planner, executor, monitor) the same answer.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # coal: use gjk_initial_guess instead
        for req in gd.collisionRequests:
            req.enable_cached_gjk_guess = False
            req.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
        for req in gd.distanceRequests:  # the certified checks' distances likewise
            req.enable_cached_gjk_guess = False
            req.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess


@functools.lru_cache(maxsize=4096)
def bisection_order(n: int) -> tuple[int, ...]:
    """Indices 0..n-1 of a segment's interpolated states in the order to check them: the end
    first, then midpoints breadth-first (a collision in the middle of a segment is found early)."""
    order = [n - 1]
    queue: deque[tuple[int, int]] = deque([(-1, n - 1)])
    while queue:
        lo, hi = queue.popleft()
        if hi - lo < 2:
            continue
        mid = (lo + hi) // 2
        order.append(mid)
        queue.append((lo, mid))
        queue.append((mid, hi))
    return tuple(order)
