"""Certified motion checking: a motion is collision-free *between* its samples, proven (ROS-free).

A sampled check (every ``resolution`` radians) can step over a collision: a link's
outer vertex clipping a 1 mm obstacle for 4 mrad passes a 10 mrad check.  This
module proves the opposite instead, after the adaptive dynamic collision checking of
Schwarzer, Saha and Latombe (IEEE T-RO 2005) and the continuous path validation of
HPP (``hpp-core``): for every pair of bodies that must stay apart,

* a **lower bound of their distance** at a configuration: the separation of the
  bodies' covering spheres (:mod:`tmkit_planner.checker.prefilter`, one compiled kernel for all
  pairs), and where that is small, the exact distance of the meshes (coal);
* an **upper bound of how far any point of one body moves relative to the other**
  over the next stretch of the motion: ``sum_j |dq_j| * r_j`` over the joints ``j``
  between the two bodies in the kinematic tree (joints they share move both alike),
  where ``r_j`` bounds the distance of the body's points from joint ``j``'s axis
  (from its covering spheres and the chain's link lengths) and ``|dq_j|`` bounds the
  joint's displacement along the *actual* interpolation: the straight line for
  untimed motions, ros2_control's cubic or quintic between timed points (bounded by
  the segment polynomial's speed bound, :meth:`Interpolation.speed_bound`);

and advances only as far as the bounds prove safe (each pair keeps its own window,
so a far pair is not re-evaluated for many steps).  A pair whose distance falls to
:data:`FLOOR` is a collision, there.  The answer is either certified collision-free,
with a certified lower bound of the clearance and where it was smallest, or the
first colliding parameter with its pair and depth.

Contacts are the scene's: pairs the scene allows (a held object and the gripper) are
not checked.  Contact is allowed along a motion, penetration is not: a pair in
contact at an end of the motion (a keep-apart pair within :data:`FLOOR`, not into
each other; an object and its support, which a *state* may sink by up to
``contact_tolerance``) may stay in contact on the rest of it, but its signed distance
never falls below ``-(p + FLOOR)``, ``p`` the pair's penetration at the deeper end
(0 for a keep-apart pair, at most ``contact_tolerance`` for a supported one).  The
ends themselves are states, judged by the state rules.  Configuration-independent
pairs and joint limits are the state check's (:meth:`Checker.check`).

:class:`MotionCertifier` is the one place a motion is judged: the OMPL motion
validator, the task-motion loop, ``tmkit check`` and CheckPlan, the executor's
pre-check and the monitor's gap check all use it.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ..planfile.interp import Interpolation
from ..scene.state import SceneState
from . import prefilter
from .core import Checker, bisection_order
from .kernels import load as load_kernels

__all__ = [
    "EXACT_BELOW",
    "FLOOR",
    "Certificate",
    "GapCheck",
    "MotionCertifier",
    "UncertifiableError",
    "gap_tube",
]

#: Distance (m) at or below which two bodies that must stay apart are in collision.
#: Certification stops there: a pair this close is never passed.
FLOOR = 1e-5
#: Where the covering spheres' separation of a pair is below this (m), the exact
#: distance of the meshes (coal) is computed instead: the spheres are a few
#: millimetres to centimetres looser than the bodies.
EXACT_BELOW = 0.02
#: Each window is advanced until the pair's guaranteed distance falls to this
#: fraction of its measured distance (or to :data:`FLOOR` / 2): the certified
#: clearance is then at least this fraction of the smallest distance measured.
KEEP_FRACTION = 0.25
#: Enclosing spheres farther apart than this (m) give their separation directly.
_COARSE_ABOVE = 0.1
#: Joint step (rad) of the sampled pass that rejects colliding candidate edges before the
#: walk (a sampled collision is a real one; passing it proves nothing, the walk does).
PRESAMPLE = 0.05
#: Parts a cubic or quintic segment is cut into, each with its own exact speed bound.
POLY_PIECES = 8
#: Halvings of a cubic or quintic segment's first and last part towards its ends (where a
#: motion at rest starts to move, its speed grows from 0 and one bound for the part is loose).
END_HALVINGS = 8
#: Step (m of the pair's travel bound) of the depth walk after a collision, or
#: :data:`_DEPTH_RELATIVE` of the depth found so far if larger: the sampled maximum is
#: never more than half a step below the true one, and the deepest sample is then
#: refined to its local maximum to :data:`_DEPTH_REFINE` of the step.
_DEPTH_STEP = 1e-4
_DEPTH_RELATIVE = 0.1
#: Fraction of :data:`_DEPTH_STEP` to which the deepest sample of the depth walk is refined.
_DEPTH_REFINE = 1e-3
#: A pair in contact along a motion keeps its signed distance above ``-(p + FLOOR)``
#: (``p``: its penetration at the deeper end): the walk guarantees an effective distance
#: of ``FLOOR / 2`` between evaluations, so the offset is ``p + 1.5 FLOOR``.
_CONTACT_OFFSET = 1.5


class UncertifiableError(ValueError):
    """The model has joints whose motion the certifier cannot bound (not one-dof revolute or prismatic)."""


@dataclass
class Certificate:
    """What :class:`MotionCertifier` proved about one motion.

    ``ok``: certified collision-free.  ``min_clearance``: a certified lower bound (m)
    of the distance of every pair that must keep apart, over the whole motion (None:
    no such pair); ``closest_pair`` and ``closest_at`` (segment, fraction) say where
    that bound was smallest.  ``measured_min``: the smallest distance measured exactly
    (an upper bound of the true minimum; None where no exact distance was needed).

    On a collision: ``segment`` and ``fraction`` locate the first colliding
    parameter (``fraction`` of the way from point ``segment`` to ``segment + 1``;
    for a timed motion, of the segment's duration), ``pair`` the bodies, ``depth``
    the deepest penetration (m) from there until the pair is out of collision or the
    motion ends (see :meth:`MotionCertifier._depth_after` for its resolution), ``q``
    the configuration.
    ``evaluations``: configurations evaluated; ``exact``: exact distance queries.
    """

    ok: bool
    min_clearance: float | None = None
    closest_pair: tuple[str, str] | None = None
    closest_at: tuple[int, float] | None = None
    measured_min: float | None = None
    segment: int | None = None
    fraction: float | None = None
    pair: tuple[str, str] | None = None
    depth: float | None = None
    q: np.ndarray | None = field(default=None, repr=False)
    evaluations: int = 0
    exact: int = 0
    limit: str | None = None

    @property
    def violation(self) -> str:
        """What failed, without where: ``collision A <-> B (depth 0.1 mm)`` or the limit."""
        if self.ok:
            return ""
        if self.limit is not None:
            return self.limit
        a, b = self.pair or ("?", "?")
        depth = "" if self.depth is None else f" (depth {self.depth * 1e3:.3g} mm)"
        return f"collision {a} <-> {b}{depth}"

    @property
    def message(self) -> str:
        """One line: the collision (pair, where, depth) or the certified clearance."""
        if self.ok:
            if self.min_clearance is None:
                return "certified collision-free (no pair to keep apart)"
            a, b = self.closest_pair or ("?", "?")
            return f"certified collision-free, clearance >= {self.min_clearance:.4g} m ({a} <-> {b})"
        if self.limit is not None:
            return f"between points {self.segment} and {(self.segment or 0) + 1}: {self.limit}"
        a, b = self.pair or ("?", "?")
        depth = "" if self.depth is None else f", depth {self.depth * 1e3:.3g} mm"
        return (
            f"collision {a} <-> {b} between points {self.segment} and {(self.segment or 0) + 1} "
            f"at {self.fraction:.6f} of the way{depth}"
        )


@dataclass(frozen=True)
class GapCheck:
    """Outcome of :meth:`MotionCertifier.certify_gap` for two received states.

    ``certified``: no motion between them within the velocity limits can collide.
    Otherwise ``pairs`` are those the gap is too large to certify (their distances at
    both ends cover neither what the velocity limits allow in ``dt`` nor the tube around
    the straight line), ``needed_dt`` the longest gap the velocity limits alone would
    have certified.  That is not a collision.  ``tube``: the largest swept radius (m) of
    the tube the limits allow around the straight line; ``walked``: the straight line was
    walked with the distances reduced by it; ``evaluations``: configurations evaluated.
    """

    certified: bool
    pairs: tuple[tuple[str, str], ...] = ()
    needed_dt: float | None = None
    evaluations: int = 0
    tube: float = 0.0
    walked: bool = False


class _Tables:
    """What certification needs of one scene state: the pairs, their margins, the
    sphere covers and the motion weights ``W`` (``|displacement| <= W @ |dq|``).
    ``offset``: the state rule's allowance (``contact_tolerance`` for an object and its
    support, else 0); ``meshy``: the pair has a non-convex mesh (coal measures no body
    penetration for it)."""

    def __init__(self, checker: Checker, floor: float):
        scene = checker.scene
        model = checker.model
        covers_joints_boxes = checker.cover_tables()
        if covers_joints_boxes is None:
            raise UncertifiableError(
                "certified checking needs one-dof revolute or prismatic joints; this model has others"
            )
        covers, joints, boxes = covers_joints_boxes
        moving = checker.moving_pairs()
        self.pairs = [k for k, _ in moving]
        self.names = [scene.pair_names[k] for k in self.pairs]
        tol = float(scene.contact_tolerance)
        # effective distance = distance + offset: objects on their supports may sink by the tolerance
        self.offset = np.array([(-m if m < 0 else 0.0) for _, m in moving], dtype=np.float64)
        self.tolerant = self.offset > 0
        self.tol = tol
        self.floor = floor
        n = len(self.pairs)
        geo = [(scene.pairs[k][0], scene.pairs[k][1]) for k in self.pairs]
        self.geo = geo
        objs = checker.geometry_model.geometryObjects
        self.meshy = np.array(
            [any(isinstance(objs[g].geometry, coal.BVHModelBase) for g in pair) for pair in geo], dtype=bool
        )
        self.filter = prefilter.PairFilter(
            model, covers, joints, boxes, [(a, b, 0.0) for a, b in geo], checker.kinematic_tables()
        )
        radii = _joint_radii(model, covers, joints)
        W = np.zeros((n, model.nq))
        supports = [set(int(j) for j in model.supports[jn]) for jn in range(model.njoints)]
        for i, (ga, gb) in enumerate(geo):
            sa, sb = supports[joints[ga]], supports[joints[gb]]
            for j in sa - sb:
                W[i, model.joints[j].idx_q] += radii[ga][j]
            for j in sb - sa:
                W[i, model.joints[j].idx_q] += radii[gb][j]
        self.W = W


def _joint_radii(model: pin.Model, covers: Sequence, joints: Sequence[int]) -> list[dict[int, float]]:
    """For each geometry ``g`` and each joint ``j`` it hangs from: how far any point of ``g``
    moves per unit of ``q_j`` (m/rad: the point's largest distance from the axis; 1 for a
    prismatic joint).  Ancestor joints use the distance from the joint's origin, bounded
    by the link lengths down the chain (prismatic joints' travel included)."""
    kinds = [None] + [prefilter.joint_kind(model.joints[j]) for j in range(1, model.njoints)]
    link = np.zeros(model.njoints)  # |origin of j - origin of its parent|, upper bound
    for j in range(1, model.njoints):
        link[j] = float(np.linalg.norm(model.jointPlacements[j].translation))
        parent = int(model.parents[j])
        kind = kinds[parent] if parent > 0 else None
        if kind is not None and kind[0] == "p":
            iq = model.joints[parent].idx_q
            link[j] += max(abs(float(model.lowerPositionLimit[iq])), abs(float(model.upperPositionLimit[iq])))
    out: list[dict[int, float]] = []
    for g, (centers, rad) in enumerate(covers):
        J = int(joints[g])
        c = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
        r = np.asarray(rad, dtype=np.float64).reshape(-1)
        rho = float((np.linalg.norm(c, axis=1) + r).max()) if r.size else 0.0
        radii: dict[int, float] = {}
        chain = [int(j) for j in model.supports[J]][1:]  # root .. J, universe left out
        reach = rho
        for j in reversed(chain):
            kind = kinds[j]
            assert kind is not None
            if kind[0] == "p":
                radii[j] = 1.0
            elif j == J:
                axis = kind[1] / np.linalg.norm(kind[1])
                along = c @ axis
                off_axis = np.sqrt(np.maximum(0.0, (c * c).sum(axis=1) - along * along))
                radii[j] = float((off_axis + r).max()) if r.size else 0.0
            else:
                radii[j] = reach
            reach += link[j]
        out.append(radii)
    return out


class _Pieces:
    """A continuous motion cut into pieces ``p``, each ``u`` in ``[0, U[p]]``: the full
    configuration is the polynomial ``coef[p]`` (``(6, nq)``, ascending powers) at
    ``tau = u0[p] + u``, and ``rate[p]`` bounds ``|dq/du|`` per coordinate on the piece.
    Piece ``p`` is part of segment ``seg[p]`` (between points ``seg[p]`` and
    ``seg[p] + 1``) of length ``total[p]``."""

    __slots__ = ("U", "coef", "rate", "seg", "total", "u0")

    def __init__(self, coef, u0, U, rate, seg, total):
        self.coef = np.ascontiguousarray(coef, dtype=np.float64)
        self.u0 = np.ascontiguousarray(u0, dtype=np.float64)
        self.U = np.ascontiguousarray(U, dtype=np.float64)
        self.rate = np.asarray(rate, dtype=np.float64)
        self.seg = np.asarray(seg, dtype=np.int64)
        self.total = np.asarray(total, dtype=np.float64)

    def __len__(self) -> int:
        return int(self.U.shape[0])

    def position(self, p: int, u: float) -> np.ndarray:
        out = np.empty(self.coef.shape[2])
        load_kernels().poly_q(self.coef, p, float(self.u0[p]) + u, out)
        return out

    def fraction(self, p: int, u: float) -> float:
        t = float(self.total[p])
        return (float(self.u0[p]) + u) / t if t > 0 else 0.0


def _line_pieces(W: np.ndarray) -> _Pieces:
    """Straight lines between the rows of ``W`` (one row: the state itself)."""
    W = np.asarray(W, dtype=np.float64)
    if W.shape[0] == 1:
        W = np.concatenate([W, W])
    n, nq = W.shape[0] - 1, W.shape[1]
    coef = np.zeros((n, 6, nq))
    coef[:, 0] = W[:-1]
    d = W[1:] - W[:-1]
    coef[:, 1] = d
    ones = np.ones(n)
    return _Pieces(coef, np.zeros(n), ones, np.abs(d), np.arange(n), ones)


class MotionCertifier:
    """Certified collision checks of motions over one :class:`Checker` (see the module docstring).

    Build once per checker; not thread-safe (one per thread, like the checker).  The
    tables of a scene state are built on first use and kept for the last few states.
    """

    def __init__(self, checker: Checker, floor: float = FLOOR, exact_below: float = EXACT_BELOW):
        if not (floor > 0 and math.isfinite(floor)):
            raise ValueError(f"floor must be a positive distance in metres, got {floor!r}")
        self.checker = checker
        self.scene = checker.scene
        self.floor = float(floor)
        self.exact_below = float(exact_below)
        self._tables: dict[Any, _Tables] = {}
        self._order: list[Any] = []
        self._hulls: dict[int, Any] = {}

    @classmethod
    def for_checker(cls, checker: Checker, **kwargs: Any) -> MotionCertifier | None:
        """A certifier over ``checker``, or None when its model has joints whose motion
        cannot be bounded (the caller then samples at a resolution: the fallback)."""
        try:
            cert = cls(checker, **kwargs)
            cert._prepare(None)
        except UncertifiableError:
            return None
        return cert

    # ------------------------------------------------------------------ tables

    def _prepare(self, state: SceneState | None) -> _Tables:
        ch = self.checker
        if state is not None:
            ch.set_state(state)
        key = ch.state
        tab = self._tables.get(key)
        if tab is None:
            tab = _Tables(ch, self.floor)
            self._tables[key] = tab
            self._order.append(key)
            if len(self._order) > 8:
                self._tables.pop(self._order.pop(0), None)
        return tab

    def _exact(self, tab: _Tables, i: int) -> float:
        """Exact distance of pair ``i`` at the placements last set (m; <= 0 in contact)."""
        ch = self.checker
        return float(pin.computeDistance(ch.geometry_model, ch.geometry_data, tab.pairs[i]).min_distance)

    def _signed(self, tab: _Tables, i: int, d: float | None = None) -> float:
        """A lower bound of the signed distance of pair ``i`` (m; negative: penetration) at
        the placements last set.  Coal's distance where the bodies are apart, and where
        both are convex shapes (its EPA gives the penetration); where a non-convex mesh
        is in contact coal gives 0 or one triangle's penetration, not the body's, so the
        signed distance of the convex hulls is taken, which is never above the bodies'
        (``d``: coal's distance there, when known)."""
        if d is None:
            d = self._exact(tab, i)
        if d > 0 or not tab.meshy[i]:
            return d
        gd = self.checker.geometry_data
        shapes = []
        for g in tab.geo[i]:
            M = gd.oMg[g]
            shapes += [self._hull(g), coal.Transform3s(M.rotation, M.translation)]
        hull = coal.distance(*shapes, coal.DistanceRequest(), coal.DistanceResult())
        return min(d, float(hull))

    def _hull(self, g: int) -> Any:
        """Geometry ``g`` itself, or the convex hull of it when it is a mesh (built once)."""
        geom = self.checker.geometry_model.geometryObjects[g].geometry
        if not isinstance(geom, coal.BVHModelBase):
            return geom
        hull = self._hulls.get(g)
        if hull is None:
            copy = geom.clone()  # the scene's mesh is shared: its copy gets the hull
            copy.buildConvexRepresentation(False)
            hull = self._hulls[g] = copy.convex
        return hull

    def _collides(self, tab: _Tables, i: int, q: np.ndarray) -> bool:
        """Coal's collision test of pair ``i`` at ``q`` (no security margin)."""
        ch = self.checker
        self._place(q)
        gd = ch.geometry_data
        k = tab.pairs[i]
        req = gd.collisionRequests[k]
        old = req.security_margin
        req.security_margin = 0.0
        try:
            return bool(pin.computeCollision(ch.geometry_model, gd, k))
        finally:
            req.security_margin = old

    def _place(self, q: np.ndarray) -> None:
        ch = self.checker
        pin.updateGeometryPlacements(ch.model, ch.data, ch.geometry_model, ch.geometry_data, q)

    def _evaluate(
        self, tab: _Tables, q: np.ndarray, which: np.ndarray, stats: list, signed: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lower bounds of the effective distance of every pair at ``q`` (spheres), with the
        exact distance for the pairs in ``which`` whose sphere bound is below
        ``exact_below`` (``signed``: :meth:`_signed`, penetration measured); returns
        (bounds, exact mask)."""
        lb = tab.filter.lower_bounds(q, _COARSE_ABOVE) + tab.offset
        need = np.flatnonzero(which & (lb < self.exact_below + tab.offset))
        exact = np.zeros(lb.shape[0], dtype=bool)
        stats[0] += 1
        if need.size:
            self._place(q)
            measure = self._signed if signed else self._exact
            for i in need.tolist():
                d = measure(tab, i) + tab.offset[i]
                lb[i] = max(lb[i], d) if d > self.floor else d
                exact[i] = True
            stats[1] += need.size
        return lb, exact

    # ------------------------------------------------------------------ the walk

    def _certify(self, tab: _Tables, pc: _Pieces, depth: bool = True) -> Certificate:
        """Walk the pieces of a continuous motion with per-pair windows.  ``depth=False``: a
        yes/no answer for a planner (no depth walk, windows kept only above :data:`FLOOR`,
        so the clearance bound is only the floor)."""
        n = len(tab.pairs)
        stats = [0, 0]
        if n == 0 or len(pc) == 0:
            return Certificate(True, evaluations=0, exact=0)
        floor = self.floor
        best = math.inf
        best_pair: int | None = None
        best_at: tuple[int, float] | None = None
        measured = math.inf
        all_pairs = np.ones(n, dtype=bool)

        # the ends: every pair, exactly where near, penetration measured (signed distances)
        last = len(pc) - 1
        q_start, q_end = pc.position(0, 0.0), pc.position(last, float(pc.U[last]))
        g0, ex0 = self._evaluate(tab, q_start, all_pairs, stats, signed=True)
        g1, ex1 = self._evaluate(tab, q_end, all_pairs, stats, signed=True)
        sd0, sd1 = g0 - tab.offset, g1 - tab.offset
        # a keep-apart pair touching at an end (a grasp, a place): within the floor, and not
        # into each other (coal's collision test: a mesh pair's distance is 0, not negative,
        # when the meshes interpenetrate); into each other at the start is a collision there
        keep_apart = ~tab.tolerant
        at_start = (sd0 <= floor) & (sd0 >= 0) & ex0 & keep_apart
        at_end = (sd1 <= floor) & (sd1 >= 0) & ex1 & keep_apart
        hits = [i for i in np.flatnonzero(at_start).tolist() if self._collides(tab, i, q_start)]
        if hits:
            return self._collision(tab, pc, 0, 0.0, hits[0], np.zeros(n), stats, depth)
        for i in np.flatnonzero(at_end).tolist():
            if self._collides(tab, i, q_end):  # not a touch: the walk finds where it begins
                at_end[i] = False
        # contact, not penetration: a pair in contact may stay so, its signed distance above
        # -(p + floor) with p its penetration at the deeper end (the supported object's, up
        # to the tolerance its states have; 0 for a keep-apart pair)
        contact = tab.tolerant | at_start | at_end
        pen = np.maximum(np.where(ex0, -sd0, 0.0), np.where(ex1, -sd1, 0.0))
        p_end = np.where(tab.tolerant, np.clip(pen, 0.0, tab.tol), 0.0)
        off = np.ascontiguousarray(np.where(contact, p_end + _CONTACT_OFFSET * floor, 0.0))
        clear = ~contact  # pairs whose clearance is reported
        g = sd0 + off
        bad = np.flatnonzero(g <= floor)
        if bad.size:
            return self._collision(tab, pc, 0, 0.0, int(bad[0]), off, stats, depth)
        if (ex0 & clear).any():
            measured = min(measured, float(np.min(np.where(ex0 & clear, g, math.inf))))
        kf = KEEP_FRACTION if depth else 0.0  # a yes/no answer needs no clearance bound
        keep = np.maximum(0.5 * floor, kf * g)
        D = np.ascontiguousarray(pc.rate @ tab.W.T)  # (pieces, pairs): m per unit u
        g = np.ascontiguousarray(g)
        due = np.zeros(n, dtype=np.bool_)
        IT, FT, Rs, Ps, Cs = tab.filter.tables()
        qbuf = np.empty((1, pc.coef.shape[2]))
        lbuf = np.empty(max(1, n))
        best_k = np.array([math.inf, -1.0, 0.0, 0.0])
        count = np.zeros(1, dtype=np.int64)
        clear_k = np.ascontiguousarray(clear)
        kernels = load_kernels()
        walk = kernels.walk  # checks the arrays once; the same arrays go on unchecked
        p, u = 0, 0.0
        while True:
            p, u, status = walk(
                p, u, g, keep, D, pc.U, due, pc.coef, pc.u0, IT, FT, Rs, Ps, Cs, _COARSE_ABOVE,
                lbuf, qbuf, off, self.exact_below, floor, kf, clear_k, best_k, count,
            )  # fmt: skip
            walk = kernels.unchecked.walk
            if status == 0:
                break
            # exact distances where the covers are too close to tell (lbuf: the bounds there)
            lb = lbuf
            due_i = np.flatnonzero(due)
            need = due_i[lb[due_i] - off[due_i] < self.exact_below].tolist()
            self._place(qbuf[0])
            for i in need:
                d = (self._signed(tab, i) if contact[i] else self._exact(tab, i)) + off[i]
                lb[i] = max(lb[i], d) if d > floor else d
                if lb[i] <= floor:
                    stats[0] += int(count[0])
                    stats[1] += len(need)
                    return self._collision(tab, pc, p, u, i, off, stats, depth)
                if clear[i] and lb[i] < measured:
                    measured = float(lb[i])
            stats[1] += len(need)
            np.maximum(g, lb, out=g)
            g[due_i] = lb[due_i]
            keep[due_i] = np.maximum(0.5 * floor, kf * lb[due_i])
        stats[0] += int(count[0])
        if best_k[1] >= 0:
            k = int(best_k[1])
            bp = int(best_k[2])
            best, best_pair, best_at = float(best_k[0]), k, (int(pc.seg[bp]), pc.fraction(bp, float(best_k[3])))
        # the end of the motion: what is left of every window
        ends = np.flatnonzero(clear)
        if ends.size:
            k = int(ends[np.argmin(g[ends])])
            if g[k] < best:
                best, best_pair, best_at = float(g[k]), k, (int(pc.seg[last]), 1.0)
        return Certificate(
            True,
            min_clearance=None if best_pair is None else best,
            closest_pair=None if best_pair is None else tab.names[best_pair],
            closest_at=best_at,
            measured_min=None if not math.isfinite(measured) else measured,
            evaluations=stats[0],
            exact=stats[1],
        )

    def _collision(
        self,
        tab: _Tables,
        pc: _Pieces,
        p: int,
        u: float,
        i: int,
        off: np.ndarray,
        stats: list,
        depth_walk: bool = True,
    ) -> Certificate:
        """The certificate of a collision of pair ``i`` at ``u`` of piece ``p`` (``off``: the
        pairs' offsets on this motion), with the deepest penetration after it
        (``depth_walk``: :meth:`_depth_after`; else coal's distance there, negated)."""
        q = pc.position(p, u)
        if depth_walk:
            depth = self._depth_after(tab, pc, p, u, i, float(off[i]))
        else:  # a yes/no answer: what the distance there says, nothing more
            self._place(q)
            depth = max(0.0, -self._exact(tab, i))
        return Certificate(
            False,
            segment=int(pc.seg[p]),
            fraction=pc.fraction(p, u),
            pair=tab.names[i],
            depth=depth,
            q=q.copy(),
            evaluations=stats[0],
            exact=stats[1],
        )

    def _depth_after(self, tab: _Tables, pc: _Pieces, p: int, u: float, i: int, off: float) -> float:
        """The deepest penetration (m) of pair ``i`` from ``u`` of piece ``p`` until the pair is
        out of collision again (its distance plus ``off`` above the floor) or the motion
        ends, across pieces and segments.  Sampled along the pair's travel bound ``s`` (the
        depth changes by at most ``|ds|``) every ``h = max(_DEPTH_STEP, _DEPTH_RELATIVE * depth)``,
        stepping further where the depth is below the deepest found (no point in between
        can be deeper than it by more than ``h / 2``), then the deepest sample refined to
        its local maximum between its neighbours (golden section, to ``_DEPTH_REFINE * h``)."""
        rate = pc.rate @ tab.W[i]  # m of travel per unit u, per piece
        base = np.zeros(len(pc))
        base[p] = u
        span = (pc.U - base) * rate
        span[:p] = 0.0
        cum = np.concatenate([[0.0], np.cumsum(span)])
        total = float(cum[-1])
        last = len(pc) - 1

        def probe(s: float) -> tuple[float, float]:
            k = min(int(np.searchsorted(cum, s, side="right")) - 1, last)
            k = max(k, p)
            uu = float(pc.U[k]) if rate[k] <= 0 else min(float(pc.U[k]), base[k] + (s - cum[k]) / rate[k])
            self._place(pc.position(k, uu))
            d = self._exact(tab, i)
            if d > 0:
                return d + off, 0.0
            dep = self._depth(tab, i, d)
            return (self._signed(tab, i, d) if off > 0 else d) + off, dep

        floor = self.floor
        s_at, deep = [0.0], [probe(0.0)[1]]
        s, top = 0.0, deep[0]
        while s < total:
            h = max(_DEPTH_STEP, _DEPTH_RELATIVE * top)
            s = min(total, s + h + (top - deep[-1]))
            g, dep = probe(s)
            s_at.append(s)
            deep.append(dep)
            top = max(top, dep)
            if g > floor:
                break
        k = int(np.argmax(deep))
        if deep[k] <= 0.0:
            return 0.0
        lo, hi = s_at[max(k - 1, 0)], s_at[min(k + 1, len(s_at) - 1)]
        tol = _DEPTH_REFINE * max(_DEPTH_STEP, _DEPTH_RELATIVE * top)
        r = (math.sqrt(5.0) - 1.0) / 2.0
        a, b = hi - r * (hi - lo), lo + r * (hi - lo)
        fa, fb = probe(a)[1], probe(b)[1]
        while hi - lo > tol:
            if fa >= fb:
                hi, b, fb = b, a, fa
                a = hi - r * (hi - lo)
                fa = probe(a)[1]
            else:
                lo, a, fa = a, b, fb
                b = lo + r * (hi - lo)
                fb = probe(b)[1]
            top = max(top, fa, fb)
        return top

    def _depth(self, tab: _Tables, i: int, d: float | None = None) -> float:
        """Penetration depth (m, >= 0) of pair ``i`` at the placements last set (coal's;
        ``d``: its distance there, when known)."""
        ch = self.checker
        k = tab.pairs[i]
        if d is None:
            d = self._exact(tab, i)
        if d > 0:
            return 0.0
        gd = ch.geometry_data
        req = gd.collisionRequests[k]
        old = (req.enable_contact, req.num_max_contacts, req.security_margin)
        req.enable_contact, req.num_max_contacts, req.security_margin = True, 1, 0.0
        try:
            gd.collisionResults[k].clear()
            pin.computeCollision(ch.geometry_model, gd, k)
            res = gd.collisionResults[k]
            if res.isCollision() and res.numContacts():
                return abs(float(res.getContact(0).penetration_depth))
        finally:
            req.enable_contact, req.num_max_contacts, req.security_margin = old
        return -d

    # ------------------------------------------------------------------ motions

    def certify_path(self, states: np.ndarray, state: SceneState | None = None) -> Certificate:
        """Certify full configurations ``states`` ``(n, nq)`` joined by straight lines
        (an untimed motion; a single row is certified as a state)."""
        tab = self._prepare(state)
        W = np.asarray(states, dtype=np.float64)
        scene = self.scene
        out = np.flatnonzero(((scene.lower > W) | (scene.upper < W)).any(axis=1))
        if out.size:  # a polyline between waypoints within the limits stays within them
            i = int(out[0])
            seg, frac = i, 0.0
            if i > 0:  # where the line from the previous waypoint crosses the limit
                a, b = W[i - 1], W[i]
                with np.errstate(divide="ignore", invalid="ignore"):
                    t_hi = np.where(b > scene.upper, (scene.upper - a) / (b - a), np.inf)
                    t_lo = np.where(b < scene.lower, (scene.lower - a) / (b - a), np.inf)
                seg, frac = i - 1, float(np.clip(min(t_hi.min(), t_lo.min()), 0.0, 1.0))
            return Certificate(
                False, segment=seg, fraction=frac, limit="; ".join(scene.limit_violations(W[i])), q=W[i].copy()
            )
        return self._certify(tab, _line_pieces(W))

    def segment_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """True when the straight line from ``a`` to ``b`` (full configurations) is
        certified collision-free in the checker's current state (the OMPL motion validator)."""
        tab = self._prepare(None)
        ch = self.checker
        # a sampled collision is a real one, and sampling finds most of them sooner than the walk
        d = float(np.max(np.abs(b - a)))
        steps = max(1, int(math.ceil(d / PRESAMPLE - 1e-12)))
        t = np.arange(1, steps + 1, dtype=np.float64) / steps
        seg = a[None, :] + t[:, None] * (b - a)[None, :]
        seg[-1] = b
        if not ch.all_valid(seg, order=bisection_order(steps)):
            return False
        return self._certify(tab, _line_pieces(np.stack([a, b])), depth=False).ok

    def path_valid(self, states: np.ndarray, state: SceneState | None = None) -> Certificate:
        """:meth:`certify_path`, with a sampled pass first that rejects colliding paths
        quickly (no depth walk): what a planner needs to judge candidate paths."""
        tab = self._prepare(state)
        mc = self.checker.check_path(np.asarray(states, dtype=np.float64), resolution=PRESAMPLE)
        if not mc.ok:
            return Certificate(
                False,
                segment=mc.waypoint_index,
                fraction=mc.parameter,
                limit="; ".join(mc.violations),
                q=mc.q_violation,
            )
        W = np.asarray(states, dtype=np.float64)
        return self._certify(tab, _line_pieces(W), depth=False)

    def certify_interpolation(
        self,
        it: Interpolation,
        variables: Sequence[str],
        q_base: np.ndarray,
        state: SceneState | None = None,
    ) -> Certificate:
        """Certify the motion a controller executes through ``it`` (ros2_control's rule:
        linear, cubic or quintic between its points) with the joints ``variables``; the
        other joints stay at ``q_base`` (mimic joints follow their masters).  Segments
        are located by point index and the fraction of the segment's duration."""
        tab = self._prepare(state)
        scene = self.scene
        idx = scene.variable_indices(variables)
        base = scene.check_q(q_base).copy()
        mimics = [m for m in scene.mimics if m.index not in set(idx.tolist())]
        over = _limit_overshoot(it, scene, idx, variables)
        if over is not None:
            return over
        if it.n_segments == 0:
            q = scene.motion_states(variables, it.positions[:1], base)[0]
            return self._certify(tab, _line_pieces(q[None, :]))
        return self._certify(tab, _poly_pieces(it, idx, base, mimics, scene.nq))

    def certify_motion(self, motion: Any, q_before: np.ndarray, state: SceneState | None = None) -> Certificate:
        """Certify one plan motion (a :class:`~tmkit_planner.planfile.MotionPlan`) from
        ``q_before``: along ros2_control's interpolation when it is timed, along the
        straight lines between its waypoints when not."""
        if motion.times is not None and len(motion) > 1:
            it = Interpolation(
                motion.times - motion.times[0], motion.waypoints, motion.velocities, motion.accelerations
            )
            return self.certify_interpolation(it, motion.variables, q_before, state)
        states = self.scene.motion_states(motion.variables, motion.waypoints, q_before)
        return self.certify_path(states, state)

    def certify_gap(
        self,
        q1: np.ndarray,
        q2: np.ndarray,
        dt: float,
        velocity: np.ndarray,
        state: SceneState | None = None,
        acceleration: np.ndarray | None = None,
    ) -> GapCheck:
        """Can any motion from ``q1`` to ``q2`` in ``dt`` seconds, within the joint
        velocity limits ``velocity`` and (when given) the acceleration limits
        ``acceleration`` (full configuration, per joint), collide?

        Such a motion stays in a tube around the straight line from ``q1`` to ``q2``: at
        every moment each joint is within :func:`gap_tube` of the line's value (the
        deviation ``e(t)`` is zero at both ends and ``|e''| <= a``, so ``|e| <= a dt^2/8``;
        the velocity limit alone bounds it too).  A pair is certified when (1) its
        distances at both ends cover the relative travel the velocity limits allow in
        ``dt``, or (2) they cover the straight line's travel plus twice the tube's swept
        radius ``sum_j W_j e_j``, or else (3) the straight line is certified with every
        pair's distance reduced by that swept radius.  Endpoint collisions are the state
        check's; a straight line that collides is the caller's to judge."""
        tab = self._prepare(state)
        if not tab.pairs:
            return GapCheck(True)
        q1 = np.asarray(q1, dtype=np.float64)
        q2 = np.asarray(q2, dtype=np.float64)
        dt = max(0.0, float(dt))
        stats = [0, 0]
        d1 = self._gap_end(tab, q1, stats)
        d2 = self._gap_end(tab, q2, stats)
        v = np.abs(np.asarray(velocity, dtype=np.float64))
        speed = tab.W @ v
        room = np.maximum(d1 - self.floor, 0.0) + np.maximum(d2 - self.floor, 0.0)
        ok = speed * dt <= room  # (1) any motion within the velocity limits
        if ok.all():
            return GapCheck(True, evaluations=stats[0])
        e = gap_tube(q2 - q1, dt, v, acceleration)
        swept = tab.W @ e  # (pairs,): how far the tube lets a point stray from the line's
        line = tab.W @ np.abs(q2 - q1)
        ok |= line + 2.0 * swept <= room  # (2) the line's travel and the tube on both sides
        if ok.all():
            return GapCheck(True, evaluations=stats[0], tube=float(swept.max()))
        short = np.flatnonzero(~ok)
        with np.errstate(divide="ignore", invalid="ignore"):
            needed = float(np.min(room[short] / speed[short]))
        fail = GapCheck(
            False,
            tuple(tab.names[i] for i in short.tolist()),
            needed,
            evaluations=stats[0],
            tube=float(swept.max()),
        )
        # (3) the straight line, every pair's distance reduced by its swept radius; a pair the
        # tube reaches at an end cannot be proven (and the walk's touching rule must not apply)
        if ((d1 - swept <= self.floor) | (d2 - swept <= self.floor)).any():
            return fail
        narrowed = _narrowed(tab, swept)
        cert = self._certify(narrowed, _line_pieces(np.stack([q1, q2])), depth=False)
        if cert.ok:
            return GapCheck(True, evaluations=stats[0] + cert.evaluations, tube=float(swept.max()), walked=True)
        return GapCheck(False, fail.pairs, needed, evaluations=stats[0] + cert.evaluations, tube=fail.tube, walked=True)

    def _gap_end(self, tab: _Tables, q: np.ndarray, stats: list) -> np.ndarray:
        """:meth:`_evaluate` of every pair at ``q``, remembered for the last two ``q`` of each
        tables (a stream's steps share their ends: the end of one is the start of the next)."""
        memo = self.__dict__.setdefault("_gap_memo", {})
        key = (id(tab), q.tobytes())
        got = memo.get(key)
        if got is not None and got[0] is tab:
            return got[1]
        d, _ = self._evaluate(tab, q, np.ones(len(tab.pairs), dtype=bool), stats)
        if len(memo) >= 2:
            memo.pop(next(iter(memo)))
        memo[key] = (tab, d)
        return d


def gap_tube(dq: np.ndarray, dt: float, velocity: np.ndarray, acceleration: np.ndarray | None = None) -> np.ndarray:
    """Per joint, how far (rad or m) a motion from ``q1`` to ``q1 + dq`` in ``dt`` seconds
    within the limits can stray from the straight line between them, at any moment.

    With ``e(t) = q(t) - (q1 + dq t/dt)``: ``e(0) = e(dt) = 0``.  Acceleration
    ``|q''| <= a`` gives ``|e''| <= a``, so ``a t (dt - t)/2 -/+ e(t)`` is concave and zero
    at both ends, hence non-negative: ``|e(t)| <= a t (dt - t)/2 <= a dt^2/8``.  Velocity
    ``|q'| <= v`` alone keeps ``q(t)`` within ``v t`` of ``q1`` and ``v (dt - t)`` of ``q2``:
    ``|e(t)| <= dt (v^2 - s^2)/(2 v)`` with ``s = |dq|/dt`` (the two cones meet there).
    The smaller of the two bounds holds."""
    dq = np.abs(np.asarray(dq, dtype=np.float64))
    v = np.abs(np.asarray(velocity, dtype=np.float64))
    dt = max(0.0, float(dt))
    if dt == 0.0:
        return np.zeros_like(dq)
    s = np.minimum(dq / dt, v)
    with np.errstate(divide="ignore", invalid="ignore"):
        by_v = np.where(v > 0, dt * (v * v - s * s) / (2.0 * v), 0.0)
    if acceleration is None:
        return by_v
    by_a = np.abs(np.asarray(acceleration, dtype=np.float64)) * dt * dt / 8.0
    return np.minimum(by_v, by_a)


def _narrowed(tab: _Tables, swept: np.ndarray) -> _Tables:
    """``tab`` with every pair's effective distance reduced by ``swept`` (m): the tables that
    certify a tube around a motion by certifying the motion itself (the same pairs, covers
    and weights; which pairs are tolerant of contact does not change)."""
    out = copy.copy(tab)
    out.offset = np.ascontiguousarray(tab.offset - np.asarray(swept, dtype=np.float64))
    return out


def _poly_pieces(it: Interpolation, idx: np.ndarray, base: np.ndarray, mimics: list, nq: int) -> _Pieces:
    """The segments of ``it`` as full-configuration polynomials, each cut into
    :data:`POLY_PIECES` parts (one for linear segments) with exact speed bounds; the first
    and the last part are cut further, halving towards the segment's ends
    (:data:`END_HALVINGS` times), where a motion starts or stops at rest and the speed
    grows from 0: a part's bound there is ``(|v(a)| + |v(b)| + (b - a) A) / 2`` (``A``
    bounds the acceleration on the segment), or the part's exact speed if lower."""
    n = it.n_segments
    seg_coef = np.zeros((n, 6, nq))
    seg_coef[:, 0, :] = base
    for j in range(n):
        seg_coef[j][:, idx] = it.coefficients(j)
    for m in mimics:
        seg_coef[:, :, m.index] = m.multiplier * seg_coef[:, :, m.master]
        seg_coef[:, 0, m.index] += m.offset
    T = np.diff(it.times)
    if it.kind == "linear":
        x = np.array([0.0, 1.0])
        speeds = np.stack([it.speed_max(j, 1) for j in range(n)])  # (n, 1, k)
    else:
        x, speeds = _end_refined_speeds(it, T)
    pieces = x.size - 1
    coef = np.repeat(seg_coef, pieces, axis=0)
    seg = np.repeat(np.arange(n), pieces)
    u0 = (T[:, None] * x[None, :-1]).reshape(-1)
    U = (T[:, None] * np.diff(x)[None, :]).reshape(-1)
    rate = np.zeros((n * pieces, nq))
    rate[:, idx] = speeds.reshape(n * pieces, -1)
    for m in mimics:
        rate[:, m.index] = abs(m.multiplier) * rate[:, m.master]
    return _Pieces(coef, u0, U, rate, seg, T[seg])


def _end_refined_speeds(it: Interpolation, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cut of every segment (fractions ``x``) and the speed bound of each part and
    coordinate ``(n, parts, k)``, as :func:`_poly_pieces` says.  Near each end the
    polynomial is taken in the time ``w`` from that end, and on a part ``[wa, wb]`` the
    acceleration is bounded by ``sum i (i - 1) |e_i| wb^(i - 2)`` (``e``: its coefficients in ``w``)."""
    P, K = POLY_PIECES, END_HALVINGS
    n = T.shape[0]
    coarse = np.stack([it.speed_max(j, P) for j in range(n)])  # (n, P, k)
    c = np.stack([it.coefficients(j) for j in range(n)])  # (n, 6, k), in tau
    # the same polynomials in w = T - tau (the time to the segment's end)
    Tp = T[:, None]
    e = np.zeros_like(c)
    for m in range(6):
        e[:, m] = (-1) ** m * sum(math.comb(i, m) * c[:, i] * Tp ** (i - m) for i in range(m, 6))
    w = np.array([0.0, *(0.5**m / P for m in range(K, -1, -1))])  # 0, 2^-K / P, ..., 1 / P
    wt = Tp * w[None, :]  # (n, K + 2)
    sides = []
    for poly in (c, e):
        v = np.zeros((*wt.shape, c.shape[2]))
        for i in range(5, 0, -1):  # the velocity at the cuts (Horner)
            v = v * wt[..., None] + i * poly[:, i][:, None, :]
        v = np.abs(v)
        wb = wt[:, 1:, None]
        A = sum(i * (i - 1) * np.abs(poly[:, i][:, None, :]) * wb ** (i - 2) for i in range(2, 6))
        sides.append(0.5 * (v[:, :-1] + v[:, 1:] + (wt[:, 1:] - wt[:, :-1])[..., None] * A))  # (n, K + 1, k)
    first = np.minimum(sides[0], coarse[:, :1])
    last = np.minimum(sides[1][:, ::-1], coarse[:, -1:])
    out = np.concatenate([first, coarse[:, 1:-1], last], axis=1)
    inner = w[1:-1]
    x = np.concatenate([[0.0], inner, np.arange(1, P) / P, 1.0 - inner[::-1], [1.0]])
    return x, out


def _limit_overshoot(it: Interpolation, scene: Any, idx: np.ndarray, variables: Sequence[str]) -> Certificate | None:
    """The first segment where the interpolation leaves a joint's limits (between points
    inside them a cubic or quintic can overshoot), as a failed certificate; None if none.
    Each segment's range is bounded from its end points and speed bound, and where that
    bound crosses a limit the polynomial's extrema are found exactly."""
    lo, hi = scene.lower[idx], scene.upper[idx]
    P = it.positions
    for j in range(it.n_segments):
        T = it.segment_duration(j)
        v = it.speed_bound(j)
        mid = 0.5 * (P[j] + P[j + 1])
        half = 0.5 * v * T
        cross = np.flatnonzero((mid + half > hi) | (mid - half < lo))
        if cross.size == 0:
            continue
        c = it.coefficients(j)
        for k in cross.tolist():
            poly = np.polynomial.Polynomial(c[:, k])
            ts = [r.real for r in poly.deriv().roots() if abs(r.imag) < 1e-12 and 0.0 < r.real < T]
            for tau in [0.0, T, *ts]:
                x = float(poly(tau))
                if x > hi[k] + 1e-12 or x < lo[k] - 1e-12:
                    side, lim = ("above upper", hi[k]) if x > hi[k] else ("below lower", lo[k])
                    return Certificate(
                        False,
                        segment=j,
                        fraction=tau / T if T > 0 else 0.0,
                        limit=f"{variables[k]} {side} limit {lim:g} on the {it.kind} interpolation (value {x:.6g})",
                    )
    return None
