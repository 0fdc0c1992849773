"""Certified motions: collision-free between samples is proven, and a graze thinner than any
sampling is found, with its pair, where it starts and how deep it goes.

The obstacles are built here around the Panda's own geometry: the robot vertex farthest
from ``panda_joint1``'s axis (on ``panda_link6``) sweeps a circle when joint 1 turns, and
a 1 mm sphere (or a 0.5 mm plate) is put where that circle clips it by 0.1 mm, at an
angle between two samples of a 0.01 rad check.  Ground truth is sampling every 1e-5 rad.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tmkit_planner.checker import FLOOR, Checker, MotionCertifier, check_plan
from tmkit_planner.planfile import MotionPlan, Plan
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.args import resolve_scene

SWEEP = 0.2  # rad of panda_joint1 in the sweeps


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


def _outer_vertex(scene):
    """(radius about joint 1's axis, height) of the robot vertex farthest from that axis at the start."""
    ch = Checker(scene)
    gm, gd = ch.geometry_model, ch.geometry_data
    pin.updateGeometryPlacements(ch.model, ch.data, gm, gd, scene.start_q)
    best = (0.0, 0.0, 0.0)
    for g in range(scene.n_robot_geometries):
        geom = gm.geometryObjects[g].geometry
        if not hasattr(geom, "vertices"):
            continue
        M = gd.oMg[g]
        W = np.asarray(geom.vertices()) @ np.asarray(M.rotation).T + np.asarray(M.translation)
        r = np.hypot(W[:, 0], W[:, 1])
        i = int(np.argmax(r))
        if r[i] > best[0]:
            best = (float(r[i]), float(W[i, 2]), float(math.atan2(W[i, 1], W[i, 0])))
    return best


def _scene_with(tmp_path, frame_yaml: str):
    text = resolve_scene("panda_blocks").read_text()
    text = text.replace("allowed_collisions:", frame_yaml + "allowed_collisions:")
    path = tmp_path / "obstacle.yaml"
    path.write_text(text)
    return load_scene(path)


@pytest.fixture(scope="module")
def pin_scene(panda, tmp_path_factory):
    """A 1 mm sphere clipped 0.1 mm deep by the outer vertex, 0.1053 rad into the sweep."""
    R, z, theta = _outer_vertex(panda)
    rad, depth, ang = 0.0005, 0.0001, theta + 0.1053
    c = ((R + rad - depth) * math.cos(ang), (R + rad - depth) * math.sin(ang), z)
    frame = (
        "  - name: pin\n    parent: world\n"
        f"    pose: {{translation: [{c[0]!r}, {c[1]!r}, {c[2]!r}]}}\n"
        f"    geometry: {{type: sphere, radius: {rad}}}\n"
    )
    return _scene_with(tmp_path_factory.mktemp("pin"), frame)


@pytest.fixture(scope="module")
def plate_scene(panda, tmp_path_factory):
    """A 0.5 mm thick radial plate that the outer vertex enters by 0.1 mm, between samples."""
    R, z, theta = _outer_vertex(panda)
    ang = theta + 0.1047
    h = 0.02  # the plate's radial extent; its inner edge 0.1 mm inside the vertex's circle
    r_mid = R - 0.0001 + h / 2
    c = (r_mid * math.cos(ang), r_mid * math.sin(ang), z)
    qz, qw = math.sin(ang / 2), math.cos(ang / 2)
    frame = (
        "  - name: plate\n    parent: world\n"
        f"    pose: {{translation: [{c[0]!r}, {c[1]!r}, {c[2]!r}], quaternion: [0.0, 0.0, {qz!r}, {qw!r}]}}\n"
        f"    geometry: {{type: box, size: [{h}, 0.0005, 0.02]}}\n"
    )
    return _scene_with(tmp_path_factory.mktemp("plate"), frame)


def _sweep(scene):
    a = scene.start_q.copy()
    b = a.copy()
    b[scene.joint_index("panda_joint1")] += SWEEP
    return a, b


def _ground_truth(checker, a, b, step=1e-5):
    """Fractions of the straight line a -> b where a state collides (sampled every ``step`` rad)."""
    n = int(math.ceil(float(np.max(np.abs(b - a))) / step)) + 1
    t = np.linspace(0.0, 1.0, n)
    Q = a[None, :] + t[:, None] * (b - a)[None, :]
    Q[-1] = b  # exactly the end (a rounding past a joint limit is not a collision)
    ok = checker.states_valid(Q)
    return t[~ok]


def _window_start(checker, a, b, step=1e-6, coarse=1e-5):
    """The first colliding fraction of the straight line a -> b sampled every ``step`` rad,
    found with the ``coarse`` sampling and refined at ``step`` over the coarse step before
    it (the same value as sampling the whole line at ``step`` when no collision window
    thinner than ``coarse`` comes first)."""
    span = float(np.max(np.abs(b - a)))
    hit = _ground_truth(checker, a, b, coarse).min()
    before = 1.0 / math.ceil(span / coarse)  # the coarse sampling's step in fractions
    t = np.linspace(0.0, 1.0, int(math.ceil(span / step)) + 1)
    t = t[(t > hit - before) & (t <= hit)]
    ok = checker.states_valid(a[None, :] + t[:, None] * (b - a)[None, :])
    return t[~ok].min()


@pytest.mark.parametrize("which", ["pin_scene", "plate_scene"])
def test_a_graze_between_samples_passes_sampling_and_is_caught_certified(which, request):
    scene = request.getfixturevalue(which)
    ch = Checker(scene)
    a, b = _sweep(scene)
    bad = _ground_truth(ch, a, b)
    assert bad.size, "the obstacle must really be hit"
    assert (bad.max() - bad.min()) * SWEEP < 0.01  # the window is thinner than the 0.01 rad sampling
    assert ch.check_path(np.stack([a, b]), resolution=0.01).ok  # sampling steps over it
    cert = MotionCertifier(ch).certify_path(np.stack([a, b]))
    assert not cert.ok
    obstacle = "pin" if which == "pin_scene" else "plate"
    assert set(cert.pair) == {"panda_link6", obstacle}
    # the first colliding parameter: never after the true window starts, and at most about
    # 1 mm of the vertex's travel before it (the bodies are within FLOOR there)
    assert bad.min() - 0.015 <= cert.fraction <= bad.min() + 1e-9
    assert 0.05e-3 <= cert.depth <= 0.15e-3  # 0.1 mm deep, found on the walk after it
    # tmkit check's plan check says so, naming op, segment and pair
    plan = Plan([MotionPlan(scene.joint_names, np.stack([a, b]))])
    rep = check_plan(scene, plan)
    assert not rep.ok and rep.certified and rep.op_index == 0 and rep.waypoint_index == 0
    assert rep.violations[0].startswith(f"collision panda_link6 <-> {obstacle} (depth 0.")
    assert rep.collision_pair == cert.pair and rep.depth == pytest.approx(cert.depth)
    assert "0.0001 of the way" not in rep.summary()  # the fraction is given to 6 places
    assert f"op 0, waypoint 0 + {rep.parameter:.6f}" in rep.summary()


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
def test_each_interpolation_rule_is_certified_along_its_own_curve(pin_scene, panda, kind):
    """The same sweep, timed by each of ros2_control's rules: through the pin it is refused,
    away from it (in the scene without the pin) it is certified with a clearance."""
    names = ("panda_joint1",)
    j1 = panda.joint_index("panda_joint1")
    q0 = panda.start_q[j1]
    w = np.array([[q0], [q0 + SWEEP / 2], [q0 + SWEEP]])
    t = np.array([0.0, 1.0, 2.0])
    v = None if kind == "linear" else np.array([[0.0], [SWEEP / 2], [0.0]])
    acc = np.zeros_like(w) if kind == "quintic" else None
    it = Interpolation(t, w, v, acc)
    assert it.kind == kind
    hit = MotionCertifier(Checker(pin_scene)).certify_interpolation(it, names, pin_scene.start_q)
    assert not hit.ok and set(hit.pair) == {"panda_link6", "pin"} and hit.segment == 1
    free = MotionCertifier(Checker(panda)).certify_interpolation(it, names, panda.start_q)
    assert free.ok and free.min_clearance is not None and free.min_clearance > 0
    # the same as a timed plan motion, through the plan check
    rep = check_plan(pin_scene, Plan([MotionPlan(names, w, t, v, acc)]))
    assert not rep.ok and rep.op_index == 0 and rep.waypoint_index == 1


def test_an_overshoot_past_a_joint_limit_between_points_is_refused(panda):
    """A cubic between two points inside the limits can leave them: refused, named."""
    names = ("panda_joint4",)
    j4 = panda.joint_index("panda_joint4")
    hi = panda.upper[j4]
    w = np.array([[hi - 0.01], [hi - 0.01]])
    it = Interpolation(np.array([0.0, 1.0]), w, np.array([[1.0], [-1.0]]))
    cert = MotionCertifier(Checker(panda)).certify_interpolation(it, names, panda.start_q)
    assert not cert.ok and cert.limit is not None and "panda_joint4 above upper limit" in cert.limit
    assert 0 < cert.fraction < 1


def test_contacts_by_design_pass(panda):
    """Lifting a block off the one below, setting it down within the contact tolerance,
    and a planned Sussman plan (grasps, stacking) are certified."""
    from pathlib import Path

    from tmkit_planner import planfile

    data = Path(__file__).resolve().parents[2] / "tmkit_executor" / "test" / "data" / "sussman_planned.tmp"
    rep = check_plan(panda, planfile.parse_file(data))
    assert rep.ok and rep.certified, rep.summary()
    assert rep.min_distance is not None and rep.min_distance >= 0
    assert rep.clearance_at is not None and rep.summary().startswith("plan valid: ")
    assert "certified collision-free between their waypoints" in rep.summary()


def test_a_place_that_slides_into_its_support_is_refused_though_every_state_is_within_tolerance(panda):
    """A planned Sussman plan whose last motion (op 16, STACK block_a block_b) comes in
    almost level: the straight line between its last two waypoints takes block_a 0.27 mm
    into block_b before it rises to the place.  Every state of it is valid (the support
    rule allows contact_tolerance at a state), the motion is not: penetration is refused,
    named with its pair and depth."""
    from pathlib import Path

    from tmkit_planner import planfile

    plan = planfile.parse_file(Path(__file__).parent / "data" / "sussman_place_dips.tmp")
    rep = check_plan(panda, plan)
    assert not rep.ok and rep.certified and rep.op_index == 16 and rep.waypoint_index == 1
    assert set(rep.collision_pair) == {"block_a", "block_b"}
    assert rep.depth == pytest.approx(0.271e-3, abs=0.002e-3)
    assert rep.violations[0].startswith("collision block_a <-> block_b (depth 0.27")
    # the deepest state is valid as a state: the supported-object rule still holds at states
    ch = Checker(panda)
    state = rep.final_state
    motion = plan.ops[16]
    q = panda.motion_states(motion.variables, motion.waypoints, rep.final_q)
    line = q[1][None, :] + np.linspace(0.0, 1.0, 2001)[:, None] * (q[2] - q[1])[None, :]
    assert ch.states_valid(line, state).all()


@pytest.mark.slow
def test_a_pair_touching_at_an_end_is_certified_on_the_rest(pin_scene):
    """A motion that starts touching the pin (within the floor, not into it) and moves away."""
    ch = Checker(pin_scene)
    cert = MotionCertifier(ch)
    a, b = _sweep(pin_scene)
    # the last free state before the window, then back out the way it came
    t_touch = _window_start(ch, a, b, step=1e-6) - 2e-6
    q_touch = a + t_touch * (b - a)
    assert ch.is_valid(q_touch)
    res = cert.certify_path(np.stack([q_touch, a]))
    assert res.ok, res.message
    # touching is no licence to go in: on through the pin (a mesh against a sphere) is refused
    through = cert.certify_path(np.stack([q_touch, b]))
    assert not through.ok and set(through.pair) == {"panda_link6", "pin"}
    assert 0.05e-3 <= through.depth <= 0.15e-3


def test_the_gap_between_received_states_is_certified_or_said_to_be_too_long(panda):
    """Two states 2 ms apart far from everything are certified for any motion within the
    velocity limits; the same two states 2 s apart are not (the arm could have gone far),
    which is a gap, not a collision."""
    from tmkit_planner.trajectory.limits import joint_limits

    ch = Checker(panda)
    cert = MotionCertifier(ch)
    v = joint_limits(panda, panda.joint_names).velocity
    a, b = _sweep(panda)
    q1 = a
    q2 = a + 0.001 * (b - a)
    assert cert.certify_gap(q1, q2, 0.002, v).certified
    far = cert.certify_gap(q1, q2, 2.0, v)
    assert not far.certified and far.pairs and far.needed_dt is not None and 0.002 < far.needed_dt < 2.0


@pytest.mark.slow
@settings(max_examples=12)
@given(
    seed=st.integers(0, 10_000),
    length=st.floats(0.05, 0.6),
)
def test_certified_valid_implies_no_collision_at_fine_sampling(panda, seed, length):
    """Random straight motions from random valid states of panda_blocks: whenever the
    certifier says collision-free, sampling every 1e-5 rad finds no collision."""
    ch = Checker(panda)
    cert = MotionCertifier(ch)
    rng = np.random.default_rng(seed)
    for _ in range(50):
        a = panda.random_q(rng)
        if ch.is_valid(a):
            break
    else:
        return
    d = rng.normal(size=panda.nq)
    d[[panda.joint_index("panda_finger_joint1"), panda.joint_index("panda_finger_joint2")]] = 0.0
    b = np.clip(a + length * d / np.max(np.abs(d)), panda.lower, panda.upper)
    res = cert.certify_path(np.stack([a, b]))
    if res.ok:
        assert _ground_truth(ch, a, b).size == 0


@pytest.mark.slow
def test_interpenetrating_meshes_at_the_end_are_a_collision_not_a_touch(panda):
    """Coal gives 0, not a negative distance, for two meshes that interpenetrate: a motion
    ending with panda_link5 inside panda_link1 must not pass as 'touching at an end'.
    (A random motion of tmkit bench certify that the first version passed.)"""
    a = np.array([-1.7684290365161548, 1.1198521746784338, -1.3742900978113632, -2.895369452428699,
                  -1.9134031545689747, 0.9139786395868373, -2.003853644525355, 0.013258859209150313,
                  0.013258859209150313])  # fmt: skip
    b = np.array([-1.5747004590181497, 1.2661991849001022, -1.3888655693212058, -3.0718, -2.169947439490668,
                  1.0210467981335407, -2.1515238322390924, 0.013258859209150313, 0.013258859209150313])  # fmt: skip
    ch = Checker(panda)
    assert ch.is_valid(a) and ("panda_link1", "panda_link5") in ch.collisions(b)
    cert = MotionCertifier(ch).certify_path(np.stack([a, b]))
    assert not cert.ok and set(cert.pair) == {"panda_link1", "panda_link5"}
    assert _ground_truth(ch, a, b).min() >= cert.fraction - 1e-9


# ---------------------------------------------------------------- contact, not penetration


def _pair_distance(ch, state, q, a, b):
    """Coal's signed distance (m) of frames or links ``a`` and ``b`` at ``q`` (the least over
    their geometries' pairs; boxes, so negative is the penetration)."""
    scene = ch.scene
    ch.set_state(state)
    pin.updateGeometryPlacements(ch.model, ch.data, ch.geometry_model, ch.geometry_data, q)
    ks = [k for k, names in enumerate(scene.pair_names) if set(names) == {a, b}]
    assert ks, (a, b)
    return min(pin.computeDistance(ch.geometry_model, ch.geometry_data, k).min_distance for k in ks)


def _lowering(ch, state, q0, joint, a, b, depth):
    """``q0`` with ``joint`` moved until ``a`` is ``depth`` (m) into ``b`` (bisection, to 1 nm)."""
    j = ch.scene.joint_index(joint)
    target = _pair_distance(ch, state, q0, a, b) - depth

    def at(x):
        q = q0.copy()
        q[j] += x
        return q

    sign = 1.0 if _pair_distance(ch, state, at(1e-3), a, b) < _pair_distance(ch, state, at(-1e-3), a, b) else -1.0
    lo, hi = 0.0, 0.0
    step = 1e-4 * sign
    for _ in range(20):
        if _pair_distance(ch, state, at(hi), a, b) <= target:
            break
        lo, hi = hi, hi + step
        step *= 2
    else:
        raise AssertionError(f"moving {joint} does not take {a} {depth} m into {b}")
    while abs(hi - lo) > 1e-12:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _pair_distance(ch, state, at(mid), a, b) > target else (lo, mid)
    return at(hi)


@pytest.fixture(scope="module")
def resting(panda):
    """block_b held by the robot where it stands on the table (the table is its support:
    a state may sink it by contact_tolerance), and q0 with the robot at its start."""
    ch = Checker(panda)
    state = ch.reparent(panda.initial_state, panda.start_q, "block_b", "panda_hand_tcp")
    assert dict(state.grasped_from)["block_b"] == "table"
    return ch, state, panda.start_q.copy()


def test_a_resting_block_pressed_into_its_support_is_refused_lifting_or_sliding_it_passes(resting):
    """Contact, not penetration: pressing a resting block 0.5 mm into the table (half the
    contact tolerance a state may have) and back is refused, naming the pair and the depth;
    lifting it off, sliding it along the table (joint 1 turns about the vertical) and
    setting it down pressed within the tolerance (the end is a state) pass."""
    ch, state, q0 = resting
    cert = MotionCertifier(ch)
    assert abs(_pair_distance(ch, state, q0, "block_b", "table")) < 1e-9  # resting
    pressed = _lowering(ch, state, q0, "panda_joint2", "block_b", "table", 0.5e-3)
    assert ch.is_valid(pressed, state)  # as a state: within contact_tolerance
    res = cert.certify_path(np.stack([q0, pressed, q0]), state)
    assert not res.ok and set(res.pair) == {"block_b", "table"}
    assert res.depth == pytest.approx(0.5e-3, abs=1e-6)
    assert "collision table <-> block_b" in res.message and "depth 0.5 mm" in res.message
    # the first colliding parameter is where the penetration passes the floor, not later
    assert res.segment == 0 and res.fraction < 0.05
    lifted = q0.copy()
    lifted[ch.scene.joint_index("panda_joint2")] -= 0.05
    up = cert.certify_path(np.stack([q0, lifted]), state)
    assert up.ok, up.message
    slid = q0.copy()
    slid[ch.scene.joint_index("panda_joint1")] -= 0.05
    assert abs(_pair_distance(ch, state, slid, "block_b", "table")) < 1e-9
    slide = cert.certify_path(np.stack([q0, slid]), state)
    assert slide.ok, slide.message
    down = cert.certify_path(np.stack([q0, pressed]), state)
    assert down.ok, down.message


def test_a_block_resting_with_overlap_may_keep_it_but_not_go_deeper(panda, tmp_path):
    """block_b resting 0.2 mm into the table (mesh overlap, say; a valid state): lifting it
    and sliding it pass, 0.5 mm more on the way is refused with the depth reached."""
    text = resolve_scene("panda_blocks").read_text()
    old = "translation: [-0.05, -0.15, 0.125]"
    assert text.count(old) == 1
    path = tmp_path / "overlap.yaml"
    path.write_text(text.replace(old, "translation: [-0.05, -0.15, 0.1248]"))
    scene = load_scene(path)
    ch = Checker(scene)
    state = ch.reparent(scene.initial_state, scene.start_q, "block_b", "panda_hand_tcp")
    q0 = scene.start_q.copy()
    assert _pair_distance(ch, state, q0, "block_b", "table") == pytest.approx(-0.2e-3, abs=1e-9)
    cert = MotionCertifier(ch)
    lifted, slid = q0.copy(), q0.copy()
    lifted[scene.joint_index("panda_joint2")] -= 0.05
    slid[scene.joint_index("panda_joint1")] -= 0.05
    assert cert.certify_path(np.stack([q0, lifted]), state).ok
    assert cert.certify_path(np.stack([q0, slid, q0]), state).ok
    deeper = _lowering(ch, state, q0, "panda_joint2", "block_b", "table", 0.5e-3)
    res = cert.certify_path(np.stack([q0, deeper, q0]), state)
    assert not res.ok and set(res.pair) == {"block_b", "table"}
    assert res.depth == pytest.approx(0.7e-3, abs=1e-6)


@pytest.fixture(scope="module")
def plate_under_fingers(panda, tmp_path_factory):
    """A plate (a plain obstacle: no support of anything) under the fingertips at the start,
    parallel to the hand and 2 um below them (within the floor: touching)."""
    ch = Checker(panda)
    q = panda.start_q
    pin.updateGeometryPlacements(ch.model, ch.data, ch.geometry_model, ch.geometry_data, q)
    pin.framesForwardKinematics(ch.model, ch.data, q)
    hand = ch.data.oMf[ch.model.getFrameId("panda_hand")]
    tip = -math.inf  # the fingertips' reach along the hand's z axis
    for g, go in enumerate(ch.geometry_model.geometryObjects):
        if go.name.startswith(("panda_leftfinger", "panda_rightfinger")):
            half = np.asarray(go.geometry.halfSide)
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
            M = hand.inverse() * ch.geometry_data.oMg[g]
            local = corners @ np.asarray(M.rotation).T + np.asarray(M.translation)
            tip = max(tip, float(local[:, 2].max()))
    thick = 0.01
    centre = [float(c) for c in hand.act(np.array([0.0, 0.0, tip + 2e-6 + thick / 2]))]
    x, y, z, w = (float(c) for c in pin.Quaternion(hand.rotation).coeffs())
    frame = (
        "  - name: plate\n    parent: world\n"
        f"    pose: {{translation: [{centre[0]!r}, {centre[1]!r}, {centre[2]!r}], "
        f"quaternion: [{x!r}, {y!r}, {z!r}, {w!r}]}}\n"
        f"    geometry: {{type: box, size: [0.12, 0.3, {thick}]}}\n"
    )
    return _scene_with(tmp_path_factory.mktemp("plate_under"), frame)


def test_a_touching_pair_keeps_contact_but_never_presses_in(plate_under_fingers):
    """Fingertips touching a plain obstacle at the start: opening the fingers slides them
    along it (in contact the whole way) and passes; pressing them 0.5 mm in and back (the
    whole contact tolerance was granted before) is refused, naming pair and depth."""
    scene = plate_under_fingers
    ch = Checker(scene)
    state = scene.initial_state
    q0 = scene.start_q.copy()
    d0 = _pair_distance(ch, state, q0, "panda_leftfinger", "plate")
    assert 0 < d0 <= FLOOR and ch.is_valid(q0, state)
    cert = MotionCertifier(ch)
    f = scene.joint_index("panda_finger_joint1")
    closed = q0.copy()
    closed[f] = scene.lower[f]
    assert _pair_distance(ch, state, closed, "panda_leftfinger", "plate") == pytest.approx(d0, abs=1e-9)
    slide = cert.certify_path(np.stack([q0, closed, q0]), state)
    assert slide.ok, slide.message
    pressed = _lowering(ch, state, q0, "panda_joint4", "panda_leftfinger", "plate", 0.5e-3)
    depth = -min(_pair_distance(ch, state, pressed, f, "plate") for f in ("panda_leftfinger", "panda_rightfinger"))
    res = cert.certify_path(np.stack([q0, pressed, q0]), state)
    assert not res.ok and "plate" in res.pair and {"panda_leftfinger", "panda_rightfinger"} & set(res.pair)
    assert res.depth == pytest.approx(depth, abs=1e-6) and res.depth > 0.4e-3


def test_the_depth_of_a_timed_motion_is_its_deepest_across_segments(pin_scene):
    """A timed motion with a waypoint just after the outer vertex enters the pin: the depth
    walk goes on across the waypoint (and the polynomial pieces) to the deepest point, the
    pin's 0.1 mm, and not what it was at the end of the first piece."""
    names = ("panda_joint1",)
    ch = Checker(pin_scene)
    a, b = _sweep(pin_scene)
    j1 = pin_scene.joint_index("panda_joint1")
    enter = a[j1] + SWEEP * _window_start(ch, a, b, step=1e-6)
    w = np.array([[a[j1]], [enter + 2e-5], [b[j1]]])
    t = (w[:, 0] - w[0, 0]) / SWEEP  # constant speed: 1 s for the sweep
    for kind, v, acc in [("linear", None, None), ("quintic", np.full_like(w, SWEEP), np.zeros_like(w))]:
        it = Interpolation(t, w, v, acc)
        assert it.kind == kind
        res = MotionCertifier(ch).certify_interpolation(it, names, pin_scene.start_q)
        assert not res.ok and set(res.pair) == {"panda_link6", "pin"} and res.segment == 0
        assert res.depth == pytest.approx(1e-4, abs=1e-6), kind


@pytest.fixture(scope="module")
def near_motions(tmp_path_factory):
    """Motions past thin obstacles (0.05-5 mm, some clipping), drawn from a fixed seed."""
    from tmkit_planner.bench.certify import near_set

    return near_set(7, 6, tmp_path_factory.mktemp("near"))


def test_near_obstacle_motions_are_judged_as_ground_truth_judges_them(near_motions):
    """Every near-obstacle motion: certified free exactly when sampling every 1e-5 rad finds
    no collision (no miss, and on these no false alarm either)."""
    from tmkit_planner.bench.certify import _truth

    shapes = set()
    for m in near_motions:
        cert = MotionCertifier(m.checker).certify_path(np.stack(m.line), m.state)
        assert cert.ok == _truth(m), (m.info, cert.message)
        shapes.add(m.info["shape"])
    assert len(shapes) >= 2
