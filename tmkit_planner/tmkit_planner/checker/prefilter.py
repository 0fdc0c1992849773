"""Conservative bounding volumes: a fast "cannot collide" test (ROS-free).

The exact collision check (Pinocchio + coal on the full meshes) costs tens of
microseconds per configuration.  Most states of a motion are far from any
contact, and proving that needs much less: every geometry is covered by a few
spheres (in the frame of the joint it hangs from), boxes fixed in the world
stay boxes, and a compiled kernel (:mod:`.kernels`) runs the forward kinematics and the
sphere tests for a whole batch of configurations.  A configuration whose
covering volumes are separated for every active collision pair cannot
collide; only the other ones go to the exact check.

The filter never accepts a colliding state: the covers contain every triangle
of a mesh (each triangle is clipped to slabs along the mesh's principal axis
and a sphere is fitted around each clipped piece), boxes are covered by
spheres around slabs of the box, and a pair is only passed when the
separation of the covers exceeds the pair's security margin plus
:data:`SAFETY` metres.  Each pair is tested first with one sphere enclosing
each geometry, then with the finer covers.

:func:`supported` says whether a model has only the joints the kernel knows
(one-dof revolute and prismatic, aligned or not).  :class:`PairFilter` is
built for one scene state (placements of environment objects, active pairs,
margins) and answers :meth:`PairFilter.maybe_colliding`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin

from .kernels import load as load_kernels

__all__ = ["SAFETY", "PairFilter", "joint_kind", "sphere_cover", "supported"]

#: Extra separation (m) a pair of covers must have to be passed without the exact check.
SAFETY = 1e-6
#: Target length (m) of the slabs a mesh is cut into along its principal axis.
SLAB_LENGTH = 0.05
#: Most slabs (spheres) per geometry.
MAX_SLABS = 8

_REVOLUTE = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
_PRISMATIC = {"JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0), "JointModelPZ": (0.0, 0.0, 1.0)}


def joint_kind(jm) -> tuple[str, np.ndarray] | None:
    """``("r", axis)`` for a one-dof revolute joint model, ``("p", axis)`` for a prismatic
    one (the axis in the joint's frame), None for any other (the kernels do not know it)."""
    name = jm.shortname()
    if name in _REVOLUTE:
        return "r", np.array(_REVOLUTE[name])
    if name in _PRISMATIC:
        return "p", np.array(_PRISMATIC[name])
    if name == "JointModelRevoluteUnaligned":
        return "r", np.asarray(jm.extract().axis, dtype=np.float64).copy()
    if name == "JointModelPrismaticUnaligned":
        return "p", np.asarray(jm.extract().axis, dtype=np.float64).copy()
    return None


def supported(model: pin.Model) -> bool:
    """True when every joint of ``model`` (after the universe) is one-dof revolute or prismatic."""
    return all(joint_kind(model.joints[j]) is not None for j in range(1, model.njoints))


def _principal_frame(points: np.ndarray) -> np.ndarray:
    """Rows: orthonormal axes, the first along the largest spread of ``points``."""
    centered = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(centered, full_matrices=False)
    if vt.shape[0] < 3:
        return np.eye(3)
    return vt


def _fit_sphere(points: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, float]:
    local = points @ axes.T
    center_local = 0.5 * (local.min(axis=0) + local.max(axis=0))
    center = center_local @ axes
    radius = float(np.sqrt(((points - center) ** 2).sum(axis=1)).max())
    return center, radius


def _mesh_cover(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spheres containing every triangle: slabs along the principal axis, each
    clipped piece of every triangle (its vertices in the slab and its edges'
    crossings of the slab planes) inside one sphere."""
    axes = _principal_frame(vertices)
    t = vertices @ axes[0]
    lo, hi = float(t.min()), float(t.max())
    length = hi - lo
    k = int(min(MAX_SLABS, max(1, math.ceil(length / SLAB_LENGTH))))
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    a, b = vertices[edges[:, 0]], vertices[edges[:, 1]]
    ta, tb = t[edges[:, 0]], t[edges[:, 1]]
    centers, radii = [], []
    cuts = np.linspace(lo, hi, k + 1)
    for i in range(k):
        s0, s1 = cuts[i], cuts[i + 1]
        pts = [vertices[(t >= s0) & (t <= s1)]]
        for plane in (s0, s1):
            cross = (np.minimum(ta, tb) <= plane) & (np.maximum(ta, tb) >= plane) & (ta != tb)
            if cross.any():
                u = (plane - ta[cross]) / (tb[cross] - ta[cross])
                pts.append(a[cross] + u[:, None] * (b[cross] - a[cross]))
        P = np.concatenate(pts)
        if P.shape[0] == 0:
            continue
        c, r = _fit_sphere(P, axes)
        centers.append(c)
        radii.append(r)
    return np.asarray(centers), np.asarray(radii)


def _box_cover(center: np.ndarray, axes: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Spheres covering a box (center, rows of ``axes`` its axes, half extents)."""
    order = np.argsort(half)[::-1]
    h0 = float(half[order[0]])
    rest = float(np.hypot(half[order[1]], half[order[2]]))
    k = int(min(MAX_SLABS, max(1, math.ceil(h0 / max(rest, 1e-9)))))
    hs = h0 / k
    r = math.hypot(hs, rest)
    offsets = (np.arange(k) * 2 + 1 - k) * hs
    centers = center[None, :] + offsets[:, None] * axes[order[0]][None, :]
    return centers, np.full(k, r)


def sphere_cover(geometry, placement: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    """Spheres ``(centers (k, 3), radii (k,))`` in the parent-joint frame that
    contain ``geometry`` placed at ``placement``."""
    R = np.asarray(placement.rotation)
    p = np.asarray(placement.translation)
    if isinstance(geometry, coal.BVHModelBase) and geometry.num_tris > 0:
        V = np.asarray(geometry.vertices(), dtype=np.float64)
        T = np.array([[geometry.tri_indices(i)[j] for j in range(3)] for i in range(geometry.num_tris)], dtype=np.intp)
        c, r = _mesh_cover(V @ R.T + p, T)
        return c, r
    if isinstance(geometry, coal.Sphere):
        return p[None, :].copy(), np.array([float(geometry.radius)])
    if isinstance(geometry, coal.Box):
        return _box_cover(p, R.T, np.asarray(geometry.halfSide, dtype=np.float64))
    # anything else: its local AABB as a box
    geometry.computeLocalAABB()
    lo = np.asarray(geometry.aabb_local.min_, dtype=np.float64)
    hi = np.asarray(geometry.aabb_local.max_, dtype=np.float64)
    return _box_cover(R @ (0.5 * (lo + hi)) + p, R.T, 0.5 * (hi - lo))


# ---------------------------------------------------------------------- kernel
# Layout of the packed tables (one int array IT, one float array FT; offsets in IT's header).
# Per pair: kind (0 spheres, 1 sphere set against a world box), the enclosing
# spheres (or box) of both sides, and the ranges of both sides' fine spheres
# in the list "members".
_I_NAMES = (
    "parents",
    "idx_q",
    "kind",
    "sph_joint",
    "p_kind",
    "p_ca",
    "p_cb",
    "p_a0",
    "p_a1",
    "p_b0",
    "p_b1",
    "members",
)
_F_NAMES = ("axis", "R0", "p0", "sph_c", "radius", "box_R", "box_p", "box_h", "p_margin")
_HDR = 6 + len(_I_NAMES) + len(_F_NAMES)  # nj, n_sph, n_box, n_pairs, n_members, nq + offsets


def _enclosing(centers: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One sphere containing the given spheres."""
    c = 0.5 * (centers.min(axis=0) + centers.max(axis=0))
    r = float((np.sqrt(((centers - c) ** 2).sum(axis=1)) + radii).max())
    return c[None, :], np.array([r])


def kinematic_tables(model: pin.Model) -> dict:
    """The joint tables of the kernel for ``model`` (build once, pass to every
    :class:`PairFilter` of the model).  Raises ValueError for unsupported joints."""
    if not supported(model):
        raise ValueError("the bounding-volume filter supports one-dof revolute and prismatic joints only")
    nj = model.njoints
    kinds = [None] + [joint_kind(model.joints[j]) for j in range(1, nj)]
    out: dict[str, list] = {"parents": [], "idx_q": [], "kind": [], "axis": [], "R0": [], "p0": []}
    for j in range(nj):
        out["parents"].append(max(0, int(model.parents[j])))
        out["idx_q"].append(max(0, int(model.joints[j].idx_q)) if j else 0)
        kind = kinds[j]
        out["kind"].append(0 if kind is None else (1 if kind[0] == "r" else 2))
        out["axis"].extend((np.zeros(3) if kind is None else kind[1]).tolist())
        out["R0"].extend(np.asarray(model.jointPlacements[j].rotation).ravel().tolist())
        out["p0"].extend(np.asarray(model.jointPlacements[j].translation).ravel().tolist())
    return out


class PairFilter:
    """ "Cannot collide" test for the active pairs of one scene state.

    ``model``: the Pinocchio model (see :func:`supported`).  ``covers[g]``:
    spheres of geometry ``g`` in its joint frame (from :func:`sphere_cover`
    with the current placement); ``joints[g]``: its joint; ``boxes[g]``:
    ``(R, p, half)`` of ``g`` in its joint frame when ``g`` is a box, else None
    (a box is tested as a box only when it is fixed in the world, joint 0).
    ``pairs``: ``(ga, gb, margin)`` of every active pair.  ``kinematics``:
    :func:`kinematic_tables` of ``model`` when already built.  ``limits``:
    ``(lower, upper)`` of the configurations, which :meth:`candidates_one` and
    :meth:`candidates` check first (default: none).  ``keys``: what those name each
    pair by (default: its position in ``pairs``), such as the caller's pair index.
    """

    def __init__(
        self,
        model: pin.Model,
        covers: Sequence[tuple[np.ndarray, np.ndarray]],
        joints: Sequence[int],
        boxes: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray] | None],
        pairs: Sequence[tuple[int, int, float]],
        kinematics: dict | None = None,
        limits: tuple[np.ndarray, np.ndarray] | None = None,
        keys: Sequence[int] | None = None,
    ):
        kin = kinematics if kinematics is not None else kinematic_tables(model)
        nj = model.njoints
        ints: dict[str, list] = {k: [] for k in _I_NAMES}
        floats: dict[str, list] = {k: [] for k in _F_NAMES}
        for k in ("parents", "idx_q", "kind"):
            ints[k] = kin[k]
        for k in ("axis", "R0", "p0"):
            floats[k] = kin[k]
        # spheres: the fine covers, then one enclosing sphere per geometry
        fine_ids: list[list[int]] = []
        coarse_id: list[int] = []
        n_s = 0
        for g, (c, r) in enumerate(covers):
            ids = list(range(n_s, n_s + len(r)))
            fine_ids.append(ids)
            ints["sph_joint"].extend([int(joints[g])] * len(r))
            floats["sph_c"].extend(np.asarray(c, dtype=np.float64).reshape(-1).tolist())
            n_s += len(r)
        radius = np.concatenate([np.asarray(r, dtype=np.float64) for _, r in covers]) if covers else np.zeros(0)
        radius = list(radius)
        for g, (c, r) in enumerate(covers):
            if len(r) == 1:
                coarse_id.append(fine_ids[g][0])
                continue
            ec, er = _enclosing(np.asarray(c), np.asarray(r))
            ints["sph_joint"].append(int(joints[g]))
            floats["sph_c"].extend(ec[0].tolist())
            radius.append(float(er[0]))
            coarse_id.append(n_s)
            n_s += 1
        box_id: dict[int, int] = {}
        for g, b in enumerate(boxes):
            if b is not None and joints[g] == 0:
                box_id[g] = len(box_id)
                R, p, half = b
                floats["box_R"].extend(np.asarray(R, dtype=np.float64).ravel().tolist())
                floats["box_p"].extend(np.asarray(p, dtype=np.float64).ravel().tolist())
                floats["box_h"].extend(np.asarray(half, dtype=np.float64).ravel().tolist())
        vol = {g: float(np.prod(boxes[g][2])) for g in box_id}  # type: ignore[index]
        members = ints["members"]
        floats["radius"] = radius
        for ga, gb, margin in pairs:
            floats["p_margin"].append(max(0.0, float(margin)) + SAFETY)
            use_box = other = None
            if gb in box_id and (ga not in box_id or vol[gb] >= vol[ga]):
                use_box, other = gb, ga
            elif ga in box_id:
                use_box, other = ga, gb
            if use_box is not None:
                ints["p_kind"].append(1)
                ints["p_ca"].append(coarse_id[other])
                ints["p_cb"].append(box_id[use_box])
                side_a, side_b = fine_ids[other], []
            else:
                ints["p_kind"].append(0)
                ints["p_ca"].append(coarse_id[ga])
                ints["p_cb"].append(coarse_id[gb])
                side_a, side_b = fine_ids[ga], fine_ids[gb]
            ints["p_a0"].append(len(members))
            members.extend(side_a)
            ints["p_a1"].append(len(members))
            ints["p_b0"].append(len(members))
            members.extend(side_b)
            ints["p_b1"].append(len(members))
        header = [nj, n_s, len(box_id), len(pairs), len(members), model.nq]
        offs_i, pos = [], _HDR
        for k in _I_NAMES:
            offs_i.append(pos)
            pos += len(ints[k])
        offs_f, pos = [], 0
        for k in _F_NAMES:
            offs_f.append(pos)
            pos += len(floats[k])
        self._I = np.concatenate(
            [np.asarray(header + offs_i + offs_f, dtype=np.int64)]
            + [np.asarray(ints[k], dtype=np.int64) for k in _I_NAMES]
        )
        self._F = np.concatenate([np.asarray(floats[k], dtype=np.float64) for k in _F_NAMES] + [np.zeros(1)])
        self.n_pairs = len(pairs)
        self.n_spheres = n_s
        self.nq = model.nq
        self._one = np.zeros(1, dtype=np.bool_)
        self._R = np.empty((nj, 3, 3))
        self._P = np.empty((nj, 3))
        self._C = np.empty((max(1, n_s), 3))
        self._counts = np.zeros(max(1, len(pairs)), dtype=np.int64)
        # the tables pass the kernels' argument check once; each call converts its configurations
        # (C-contiguous float64 of nq columns: the kernels do not check bounds) and needs no more
        k = load_kernels()
        if self.n_pairs:
            k.run(np.zeros((1, self.nq)), self._I, self._F, self._one, self._counts, self._R, self._P, self._C, False)
            k.lower_bounds(
                np.zeros((1, self.nq)), self._I, self._F, np.empty(self.n_pairs), self._R, self._P, self._C, 0.1
            )
        nq = model.nq
        lo, hi = (np.full(nq, -np.inf), np.full(nq, np.inf)) if limits is None else limits
        lo, hi = np.asarray(lo, np.float64).ravel(), np.asarray(hi, np.float64).ravel()
        if lo.shape != (nq,) or hi.shape != (nq,):
            raise ValueError(f"limits of {nq} values each expected, got {lo.size} and {hi.size}")
        # the candidate kernels' tables: X the limits, each world box's half extents along the
        # world axes, then their scratch arrays; K each pair's key, then room for one per pair
        extents = [
            np.abs(np.asarray(b[0], np.float64)) @ np.asarray(b[2], np.float64)
            for g, b in enumerate(boxes)
            if g in box_id
        ]
        scratch = np.zeros(9 * nj + 3 * nj + 3 * max(1, n_s))
        self._X = np.ascontiguousarray(np.concatenate([lo, hi, *extents, scratch]))
        keys = np.asarray(np.arange(len(pairs)) if keys is None else keys, dtype=np.int64)
        if keys.shape != (len(pairs),):
            raise ValueError(f"{len(pairs)} pair keys expected, got {keys.size}")
        self._K = np.ascontiguousarray(np.concatenate([keys, np.zeros(max(1, len(pairs)), dtype=np.int64)]))
        self._k = k.unchecked
        k.candidates_one(np.zeros(nq), self._I, self._F, self._X, self._K)

    def maybe_colliding(self, Q: np.ndarray) -> np.ndarray:
        """Boolean ``(N,)`` for configurations ``Q`` ``(N, nq)``: False where no
        active pair can collide (proven by the covers), True where the exact
        check must decide."""
        Q = self._rows(Q)
        out = np.zeros(Q.shape[0], dtype=np.bool_)
        if Q.shape[0] and self.n_pairs:
            self._k.run(Q, self._I, self._F, out, self._counts, self._R, self._P, self._C, False)
        return out

    def pair_hit_rates(self, Q: np.ndarray) -> np.ndarray:
        """For each pair (in the order given), the fraction of the rows of ``Q``
        where its covers overlap."""
        Q = self._rows(Q)
        counts = np.zeros(self.n_pairs, dtype=np.int64)
        if Q.shape[0] and self.n_pairs:
            self._k.run(
                Q, self._I, self._F, np.zeros(Q.shape[0], dtype=np.bool_), counts, self._R, self._P, self._C, True
            )
        return counts / max(1, Q.shape[0])

    def lower_bounds(self, q: np.ndarray, coarse_above: float = 0.1) -> np.ndarray:
        """For one configuration ``q`` ``(nq,)``: a lower bound of the distance (m) of every
        pair (in the order given), from the covers (negative where they overlap).  Pairs
        whose enclosing spheres are more than ``coarse_above`` apart get that separation
        (cheaper, looser); the others the fine covers' separation."""
        out = np.empty(max(1, self.n_pairs))
        if self.n_pairs:
            self._k.lower_bounds(
                self._row(q),
                self._I,
                self._F,
                out,
                self._R,
                self._P,
                self._C,
                float(coarse_above),
            )
        return out[: self.n_pairs]

    def _rows(self, Q: np.ndarray) -> np.ndarray:
        Q = np.ascontiguousarray(Q, dtype=np.float64)
        if Q.ndim != 2 or Q.shape[1] != self.nq:
            raise ValueError(f"configurations of shape (N, {self.nq}) expected, got {Q.shape}")
        return Q

    def _row(self, q: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(q, dtype=np.float64)
        if q.shape != (self.nq,):
            raise ValueError(f"a configuration of {self.nq} values expected, got shape {q.shape}")
        return q.reshape(1, -1)

    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The packed tables and scratch arrays ``(IT, FT, R, P, C)`` of the kernels (for a
        compiled caller, such as the certified walk, that evaluates the covers itself)."""
        return self._I, self._F, self._R, self._P, self._C

    def maybe_colliding_one(self, q: np.ndarray) -> bool:
        """:meth:`maybe_colliding` for one configuration ``q`` ``(nq,)``."""
        if not self.n_pairs:
            return False
        self._k.run(
            self._row(q),
            self._I,
            self._F,
            self._one,
            self._counts,
            self._R,
            self._P,
            self._C,
            False,
        )
        return bool(self._one[0])

    def one_state_kernel(self) -> tuple:
        """``(kernel, IT, FT, X, K, n_pairs)``: the unchecked :meth:`candidates_one` kernel and
        its arguments after ``q``, for a caller that checks ``q`` itself (a C-contiguous
        float64 vector of ``nq`` values; anything else is read wrongly).  The kernel returns
        -1 outside the limits, else the number of candidate pairs, their keys at
        ``K[n_pairs:]``."""
        return (self._k.candidates_one, self._I, self._F, self._X, self._K, self.n_pairs)

    def candidates_one(self, q: np.ndarray) -> np.ndarray | None:
        """For one configuration ``q`` ``(nq,)``: None outside the limits, else the keys
        (in the order given) of the pairs whose covers overlap: the only pairs that can
        collide (empty: none can)."""
        n = self._k.candidates_one(self._row(q)[0], self._I, self._F, self._X, self._K)
        return None if n < 0 else self._K[self.n_pairs : self.n_pairs + n].copy()

    def candidates(self, Q: np.ndarray, out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """For configurations ``Q`` ``(N, nq)``: ``(count, cand)``; ``count[n]`` is -1 where row
        ``n`` is outside the limits, else how many pairs' covers overlap, their keys (in the
        order given) one row after the other in ``cand``.  ``out``: room for the keys (at
        least ``N * n_pairs`` int64 values) to reuse."""
        Q = self._rows(Q)
        count = np.empty(Q.shape[0], dtype=np.int64)
        need = max(1, Q.shape[0] * self.n_pairs)
        if out is None or out.shape[0] < need or out.dtype != np.int64 or not out.flags.c_contiguous:
            out = np.empty(need, dtype=np.int64)
        n = self._k.candidates(Q, self._I, self._F, self._X, self._K, out, count)
        return count, out[:n]
