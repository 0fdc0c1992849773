"""The bounding-volume filter: covers contain the geometry, it never passes a
colliding state, and the checker's answers equal the full-mesh answers."""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from tmkit_planner.checker import Checker, prefilter
from tmkit_planner.scene import load_scene


@pytest.fixture(scope="module", params=["panda_blocks", "ur5_blocks"])
def scene(request):
    return load_scene(request.param)


def _mesh_valid(checker: Checker, q: np.ndarray) -> bool:
    """The full-mesh answer, without the filter."""
    sm = checker.scene
    if checker._static_collisions or (q < sm.lower).any() or (q > sm.upper).any():
        return False
    return not pin.computeCollisions(checker.model, sm.model.createData(), checker._broadphase, q, True)


def _triangle_points(geometry, placement: pin.SE3, rng: np.random.Generator, per_tri: int = 20) -> np.ndarray:
    V = np.asarray(geometry.vertices()) @ np.asarray(placement.rotation).T + np.asarray(placement.translation)
    T = np.array([[geometry.tri_indices(i)[j] for j in range(3)] for i in range(geometry.num_tris)])
    u = rng.uniform(size=(len(T), per_tri, 2))
    flip = u.sum(axis=2) > 1
    u[flip] = 1 - u[flip]
    a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    pts = a[:, None] + u[..., :1] * (b - a)[:, None] + u[..., 1:] * (c - a)[:, None]
    return np.concatenate([V, pts.reshape(-1, 3)])


def _covered(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=2)
    return (d <= radii[None, :] + 1e-12).any(axis=1)


def test_mesh_covers_contain_every_triangle(scene):
    rng = np.random.default_rng(3)
    meshes = 0
    for go in scene.geometry_model.geometryObjects:
        if not isinstance(go.geometry, coal.BVHModelBase):
            continue
        meshes += 1
        c, r = prefilter.sphere_cover(go.geometry, go.placement)
        pts = _triangle_points(go.geometry, go.placement, rng)
        assert _covered(pts, c, r).all(), go.name
        assert len(r) <= prefilter.MAX_SLABS
    assert meshes > 0


@pytest.mark.parametrize(
    "shape",
    [
        coal.Box(0.3, 0.05, 0.02),
        coal.Box(0.05, 0.05, 0.05),
        coal.Cylinder(0.04, 0.3),
        coal.Sphere(0.07),
        coal.Capsule(0.02, 0.2),
    ],
    ids=["long box", "cube", "cylinder", "sphere", "capsule"],
)
def test_shape_covers_contain_the_shape(shape):
    rng = np.random.default_rng(4)
    pl = pin.SE3(pin.utils.rpyToMatrix(0.3, -0.2, 1.1), np.array([0.1, -0.2, 0.3]))
    c, r = prefilter.sphere_cover(shape, pl)
    # points of the solid, sampled in its local AABB and kept when inside
    shape.computeLocalAABB()
    lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    P = rng.uniform(lo, hi, size=(20000, 3))
    probe = coal.Sphere(1e-9)

    def inside_point(p):
        res = coal.DistanceResult()
        coal.distance(shape, coal.Transform3s(), probe, coal.Transform3s(np.eye(3), p), coal.DistanceRequest(), res)
        return res.min_distance <= 0

    inside = np.array([inside_point(p) for p in P[:3000]])
    P = P[:3000][inside]
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    if isinstance(shape, coal.Box):
        P = np.concatenate([P, corners])
    world = P @ np.asarray(pl.rotation).T + np.asarray(pl.translation)
    assert len(world) > 100
    assert _covered(world, c, r).all()


@pytest.mark.slow
def test_filter_never_passes_a_colliding_state(scene):
    """Uniform random states: every state the full meshes find colliding is flagged."""
    checker = Checker(scene)
    assert checker._filter is not None
    rng = np.random.default_rng(11)
    Q = scene.random_q(rng, 3000)
    flagged = checker._filter.maybe_colliding(Q)
    data = scene.model.createData()
    colliding = np.array(
        [pin.computeCollisions(scene.model, data, checker._broadphase, np.ascontiguousarray(q), True) for q in Q]
    )
    # the pairs left out of the filter (covers overlapping almost always) get their own exact check
    hard_hit = np.array([not checker._hard_pairs_ok(np.ascontiguousarray(q)) for q in Q])
    assert colliding.any() and (~colliding).any()
    assert not (colliding & ~flagged & ~hard_hit).any()
    # and it passes a real share of the free states (else it would be useless)
    assert (~flagged).sum() > 0.3 * (~colliding).sum()


def test_is_valid_and_batch_equal_the_full_mesh_answer(scene):
    checker = Checker(scene)
    rng = np.random.default_rng(12)
    Q = scene.random_q(rng, 2000)
    Q[:50] += rng.uniform(-0.5, 0.5, size=(50, scene.nq))  # some outside the limits
    batch = checker.states_valid(Q)
    for q, b in zip(Q, batch, strict=True):
        q = np.ascontiguousarray(q)
        ref = _mesh_valid(checker, q)
        assert checker.is_valid(q) == ref
        assert bool(b) == ref


def test_check_path_equals_state_by_state_walk(scene):
    checker = Checker(scene)
    rng = np.random.default_rng(13)
    res = 0.01
    seen_fail = seen_ok = 0
    for _ in range(60):
        a = scene.random_q(rng, 1)[0]
        step = rng.uniform(-0.5, 0.5, size=scene.nq)
        step[[m.index for m in scene.mimics]] = 0.0
        W = np.clip(np.stack([a, a + step, a + 1.5 * step]), scene.lower, scene.upper)
        scene.apply_mimics(W)
        mc = checker.check_path(W, resolution=res)
        # reference: every interpolated state in order, full meshes
        first = None
        k = 0
        for i in range(W.shape[0]):
            if i == 0:
                seg = W[:1]
            else:
                d = float(np.max(np.abs(W[i] - W[i - 1])))
                n = max(1, int(math.ceil(d / res - 1e-12)))
                ts = np.arange(1, n + 1) / n
                seg = W[i - 1] + ts[:, None] * (W[i] - W[i - 1])
                seg[-1] = W[i]
            for q in seg:
                if first is None and not _mesh_valid(checker, np.ascontiguousarray(q)):
                    first = k
                k += 1
        assert mc.ok == (first is None)
        if first is None:
            seen_ok += 1
            assert mc.states_checked == k
        else:
            seen_fail += 1
            assert mc.states_checked == first + 1
            assert not _mesh_valid(checker, mc.q_violation)
        assert checker.all_valid(_dense(W, res)) == mc.ok
    assert seen_fail and seen_ok


def _dense(W: np.ndarray, res: float) -> np.ndarray:
    out = [W[:1]]
    for i in range(1, W.shape[0]):
        d = float(np.max(np.abs(W[i] - W[i - 1])))
        n = max(1, int(math.ceil(d / res - 1e-12)))
        ts = np.arange(1, n + 1) / n
        seg = W[i - 1] + ts[:, None] * (W[i] - W[i - 1])
        seg[-1] = W[i]
        out.append(seg)
    return np.concatenate(out)


def test_filter_follows_held_objects():
    """A held block moves with the hand: the filter must see it there."""
    sm = load_scene("panda_blocks")
    checker = Checker(sm)
    st = sm.initial_state
    q = sm.start_q.copy()
    held = checker.reparent(st, q, "block_a", "panda_hand")
    checker.set_state(held)
    rng = np.random.default_rng(14)
    Q = np.clip(sm.start_q + rng.uniform(-1.2, 1.2, size=(3000, sm.nq)), sm.lower, sm.upper)
    sm.apply_mimics(Q)
    flagged = checker._filter.maybe_colliding(Q)
    data = sm.model.createData()
    colliding = np.array(
        [pin.computeCollisions(sm.model, data, checker._broadphase, np.ascontiguousarray(x), True) for x in Q]
    )
    hard_hit = np.array([not checker._hard_pairs_ok(np.ascontiguousarray(x)) for x in Q])
    assert colliding.any()
    assert not (colliding & ~flagged & ~hard_hit).any()


def test_unsupported_joint_model_is_refused():
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert not prefilter.supported(model)
    with pytest.raises(ValueError, match="revolute and prismatic"):
        prefilter.PairFilter(model, [], [], [], [])


def test_candidates_name_every_colliding_pair(scene):
    """Pair by pair: every active pair that collides on the full meshes is among the state's
    candidates (or among the pairs left out of the filter), in any order of the states."""
    checker = Checker(scene)
    flt = checker._filter
    rng = np.random.default_rng(15)
    Q = scene.random_q(rng, 600)
    gm, gd = checker.geometry_model, checker.geometry_data
    active = np.flatnonzero(checker._active).tolist()
    hard = set(checker._hard_pairs)
    seen = 0
    for q in Q:
        q = np.ascontiguousarray(q)
        cand = flt.candidates_one(q)
        assert cand is not None  # random states are within the limits
        pin.updateGeometryPlacements(checker.model, checker.data, gm, gd, q)
        colliding = {k for k in active if pin.computeCollision(gm, gd, k)}
        assert colliding <= set(cand.tolist()) | hard
        seen += bool(colliding)
    assert seen > 20
    # outside the limits there are no candidates: the state is invalid
    out = scene.upper + 0.1
    assert flt.candidates_one(out) is None and not checker.is_valid(out)


def test_the_fast_path_takes_what_the_checked_path_takes(scene):
    """is_valid on arrays the compiled call cannot take as they are (a strided view, integers,
    float32) gives the answer of the same values as float64; a wrong length is refused."""
    checker = Checker(scene)
    rng = np.random.default_rng(16)
    Q = scene.random_q(rng, 40)
    wide = np.zeros((len(Q), 2 * scene.nq))
    wide[:, ::2] = Q
    for q, w in zip(Q, wide, strict=True):
        ref = checker.is_valid(np.ascontiguousarray(q))
        assert checker.is_valid(w[::2]) == ref
        assert checker.is_valid(q.astype(np.float32)) == checker.is_valid(q.astype(np.float32).astype(np.float64))
    assert checker.is_valid(np.zeros(scene.nq, dtype=np.int64)) == checker.is_valid(np.zeros(scene.nq))
    with pytest.raises(ValueError, match=f"a configuration of {scene.nq} values expected"):
        checker.is_valid(np.zeros(scene.nq + 1))
