"""The monitor as a referee that keeps up and proves every step (no ROS).

A 1 mm sphere is put 5 mm outside the circle that the Panda's outer vertex (on
``panda_link6``) sweeps when ``panda_joint1`` turns; the arm sweeps past it at 95 % of
joint 1's velocity limit.  Every step between received states must be proven clear from
the velocity and acceleration limits (0 uncertified at 250 Hz and 1 kHz), a stream that
jumps through the sphere between two clear states at 10 Hz is a violation, and a backlog
or a stop while behind is worked through or counted, never dropped.  Real scene,
Pinocchio and coal; the clock is a counter the test advances (no sleeps)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pinocchio as pin
import pytest

from tmkit_executor.monitoring import Monitor, ReparentNote
from tmkit_planner.checker import Checker, MotionCertifier
from tmkit_planner.checker.certify import gap_tube
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.args import resolve_scene
from tmkit_planner.trajectory.limits import joint_limits

S = 1_000_000_000
CLEAR = 0.005  # the sphere's distance from the vertex's circle
RADIUS = 0.0005  # a 1 mm sphere


class Collect:
    def __init__(self) -> None:
        self.reports = []
        self.logs: list[tuple[str, str]] = []

    def report(self, report):
        self.reports.append(report)

    def log(self, level, text):
        self.logs.append((level, text))


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _outer_vertex(scene):
    """(radius about joint 1's axis, height, angle) of the robot vertex farthest from that axis."""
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


def _sphere_scene(path, offset: float):
    """panda_blocks with a 1 mm sphere ``offset`` m outside the outer vertex's circle (inside
    it when negative), 0.1 rad into the sweep."""
    base = load_scene("panda_blocks")
    R, z, theta = _outer_vertex(base)
    ang = theta + 0.1
    c = ((R + RADIUS + offset) * math.cos(ang), (R + RADIUS + offset) * math.sin(ang), z)
    frame = (
        "  - name: pin\n    parent: world\n"
        f"    pose: {{translation: [{c[0]!r}, {c[1]!r}, {c[2]!r}]}}\n"
        f"    geometry: {{type: sphere, radius: {RADIUS}}}\n"
    )
    text = resolve_scene("panda_blocks").read_text().replace("allowed_collisions:", frame + "allowed_collisions:")
    path.write_text(text)
    return load_scene(path)


@pytest.fixture(scope="module")
def clear_scene(tmp_path_factory):
    return _sphere_scene(tmp_path_factory.mktemp("clear") / "clear.yaml", CLEAR)


@pytest.fixture(scope="module")
def pin_scene(tmp_path_factory):
    return _sphere_scene(tmp_path_factory.mktemp("pin") / "pin.yaml", -0.0003)


def _monitor(scene, **kw):
    out, clock = Collect(), Clock()
    m = Monitor(scene, out, clearance_period=math.inf, clock=clock, **kw)
    return m, out, clock


def _sweep(scene, rate: float, speed: float = 0.95, span: float = 0.2):
    """States of a constant-speed sweep of joint 1 (``speed`` times its limit) over ``span``
    rad at ``rate`` Hz: a list of (stamp_ns, q)."""
    v = speed * joint_limits(scene, scene.joint_names).velocity[0]
    n = int(math.ceil(span / v * rate))
    out = []
    for k in range(n + 1):
        q = scene.start_q.copy()
        q[0] += v * k / rate
        out.append((S + round(k * S / rate), q))
    return out


def _feed(m: Monitor, states):
    return [m.on_joint_state(m.scene.joint_names, q.tolist(), t) for t, q in states]


def test_the_tube_bound_is_the_acceleration_bound_where_it_is_smaller():
    """``a dt^2/8`` per joint, never more than the velocity limits alone allow."""
    dt, v, a = 0.004, np.array([2.0, 2.0]), np.array([3.0, 3.0])
    e = gap_tube(np.array([0.0, 0.004]), dt, v, a)
    assert e == pytest.approx([3.0 * dt * dt / 8.0] * 2)
    # at the velocity limit the velocity alone allows no deviation at all
    assert gap_tube(np.array([0.0, 0.008]), dt, v)[1] == pytest.approx(0.0, abs=1e-15)
    assert gap_tube(np.array([0.0, 0.0]), dt, v)[0] == pytest.approx(dt * 2.0 / 2.0)


@pytest.mark.parametrize("rate", [250.0, 1000.0])
def test_a_clear_sweep_5mm_from_a_sphere_is_proven_at_every_step(clear_scene, rate):
    states = _sweep(clear_scene, rate)
    ch = Checker(clear_scene)
    # the sweep really passes within ~5 mm of the sphere
    close = min(ch.clearance(q, clear_scene.initial_state).distance for _, q in states[::5])
    assert close < CLEAR + 0.001
    # at 250 Hz the velocity limits alone cannot prove a single step of it
    cert = MotionCertifier(ch)
    v = joint_limits(clear_scene, clear_scene.joint_names).velocity * 1.05
    alone = [cert.certify_gap(a, b, (tb - ta) * 1e-9, v).certified for (ta, a), (tb, b) in itertools.pairwise(states)]
    assert rate > 500 or not any(alone), "the test must need the acceleration bound"
    m, out, _ = _monitor(clear_scene)
    assert all(_feed(m, states))
    assert m.stats.uncertified_gaps == 0 and m.stats.violations == 0 and not out.reports
    assert m.stats.states_checked == m.stats.states_received == len(states)
    assert m.stats.acceleration_exceeded == 0


def test_a_stream_that_jumps_through_the_sphere_at_10_hz_is_a_violation(pin_scene):
    """Two clear states 0.1 s apart (within the velocity limits) whose straight line passes
    through the sphere: the step is a violation, not an uncertified gap."""
    ch = Checker(pin_scene)
    a = pin_scene.start_q.copy()
    a[0] += 0.02
    b = a.copy()
    b[0] += 0.16  # 1.6 rad/s, under joint 1's 2.175 rad/s
    assert ch.is_valid(a, pin_scene.initial_state) and ch.is_valid(b, pin_scene.initial_state)
    m, out, _ = _monitor(pin_scene)
    results = _feed(m, [(S, a), (S + S // 10, b)])
    assert results == [True, False]
    assert m.stats.violations == 1 and "between states: collision" in out.reports[-1].violations[0]
    assert "pin" in out.reports[-1].violations[0]


def test_a_burst_backlog_is_certified_in_one_span_and_counted(clear_scene):
    """A second of the 1 kHz sweep arrives at once, late: the monitor certifies the span from
    its last checked state to the newest in one step; every state is counted."""
    states = _sweep(clear_scene, 1000.0, speed=0.3, span=0.06)
    m, _, clock = _monitor(clear_scene)
    names = clear_scene.joint_names
    t0, q0 = states[0]
    m.receive_state(names, q0.tolist(), t0, "gid", 1)
    assert m.process() == 1 and m.stats.states_checked == 1
    for k, (t, q) in enumerate(states[1:], start=2):
        m.receive_state(names, q.tolist(), t, "gid", k)
    assert m.backlog == len(states) - 1
    m.process()  # not late yet: state by state
    assert m.stats.states_checked == len(states) and m.stats.states_skipped == 0
    # the same again, received 1 s before it is processed
    later = [(t + S, q) for t, q in states]
    for k, (t, q) in enumerate(later, start=len(states) + 1):
        m.receive_state(names, q.tolist(), t, "gid", k)
    clock.t += 1.0
    m.process()
    st = m.stats
    assert m.backlog == 0 and st.states_received == 2 * len(states)
    assert st.states_skipped > 0 and st.states_checked + st.states_skipped == st.states_received
    assert st.max_lag_s >= 1.0 and st.violations == 0 and st.states_lost == 0
    np.testing.assert_allclose(m.q, later[-1][1])
    # a gap in the publisher's sequence numbers is states lost before they arrived
    m.receive_state(names, later[-1][1].tolist(), later[-1][0] + S // 1000, "gid", 2 * len(states) + 5)
    assert st.states_lost == 4


def test_a_span_with_a_state_beyond_a_limit_is_checked_state_by_state(clear_scene):
    """A late burst whose middle state leaves joint 4's limit: no span reaches past the
    states before it, the state is checked and its limit is a violation."""
    m, out, clock = _monitor(clear_scene)
    names = clear_scene.joint_names
    q = clear_scene.start_q.copy()
    upper = clear_scene.upper[3]
    q[3] = upper - 0.0005
    m.on_joint_state(names, q.tolist(), S)
    burst = []
    for k in range(1, 6):
        p = q.copy()
        p[3] = upper - 0.0005 + (0.001 if k == 3 else 0.0)
        burst.append((S + k * S // 100, p))
    m.on_joint_state(names, q.tolist(), S + S // 200)
    for t, p in burst:
        m.receive_state(names, p.tolist(), t)
    clock.t += 1.0
    m.process()
    st = m.stats
    assert st.states_checked + st.states_skipped == st.states_received == 7 and st.states_checked >= 4
    assert st.violations == 1 and "panda_joint4 above upper limit" in " ".join(out.reports[-1].violations)


class Ticking(Clock):
    """A clock that advances 1 ms each time it is read (a slow, busy monitor)."""

    def __call__(self) -> float:
        self.t += 0.001
        return self.t


def test_a_stop_while_behind_drains_the_backlog_or_counts_what_it_left(clear_scene):
    """Stopped with a backlog: state by state while half its budget lasts, then spans;
    with no budget left, every state waiting is counted as left (and said)."""
    states = _sweep(clear_scene, 1000.0, speed=0.3, span=0.06)
    names = clear_scene.joint_names
    for clock, budget, left in ((Clock(), 1.0, 0), (Ticking(), 0.4, 0), (Clock(), 0.0, len(states))):
        out = Collect()
        m = Monitor(clear_scene, out, clearance_period=math.inf, clock=clock)
        for k, (t, q) in enumerate(states, start=1):
            m.receive_state(names, q.tolist(), t, "gid", k)
        assert m.drain(budget) == left
        st = m.stats
        assert st.states_left == left
        assert st.states_checked + st.states_skipped + st.states_left == st.states_received == len(states)
        if left:
            assert any("not checked" in t for lvl, t in out.logs if lvl == "warning")
        elif isinstance(clock, Ticking):
            assert st.states_skipped > 0, "the second half of the budget certifies spans"
        else:
            assert st.states_checked == len(states), "within the first half of the budget: one by one"
        summary = m.summary_report(final=True)
        assert summary.monitor["final"] and summary.monitor["left"] == left
        assert summary.monitor["received"] == len(states)
        m.receive_state(names, states[-1][1].tolist(), states[-1][0] + S, "gid", len(states) + 1)
        assert m.stats.states_received == len(states) and m.backlog == 0, "a stopped monitor takes nothing more"


def test_an_acceleration_above_the_limits_falls_back_to_the_velocity_bound(clear_scene):
    """A sweep that starts at full speed from rest in one 4 ms step implies ~500 rad/s^2: that
    step's bound may not rely on the acceleration limits; it is counted."""
    states = _sweep(clear_scene, 250.0)
    rest = [(states[0][0] - 2 * S // 250, states[0][1]), (states[0][0] - S // 250, states[0][1])]
    m, _, _ = _monitor(clear_scene)
    assert all(_feed(m, rest + states[:5]))
    assert m.stats.acceleration_exceeded == 1


def test_a_backlog_with_a_reparent_ahead_is_spanned_up_to_the_reparent(clear_scene):
    """A reparent stamped in the middle of a late burst waits for the states after it; the
    states before it may still be spanned, and the reparent applies at its stamp."""
    states = _sweep(clear_scene, 1000.0, speed=0.3, span=0.06)
    m, _, clock = _monitor(clear_scene)
    names = clear_scene.joint_names
    m.on_joint_state(names, states[0][1].tolist(), states[0][0])
    for t, q in states[1:]:
        m.receive_state(names, q.tolist(), t, "", 0)
    mid = states[len(states) // 2][0]
    m.on_reparent(ReparentNote("block_c", clear_scene.end_effector, mid))
    assert m.pending == 1
    clock.t += 2.0
    m.process()
    st = m.stats
    assert m.pending == 0 and st.reparents == 1 and m.state.parent("block_c") == clear_scene.end_effector
    assert st.states_skipped > 0 and st.states_checked + st.states_skipped == st.states_received == len(states)


def test_a_certified_step_has_no_collision_on_any_motion_within_the_limits(pin_scene):
    """Soundness: from states around the sphere, motions that bulge off the straight line by
    the most the acceleration limit allows (a parabola in every joint, either way) are
    sampled finely; wherever the step was certified, none of them collides.  Steps whose
    straight line collides are never certified."""
    ch = Checker(pin_scene)
    cert = MotionCertifier(ch)
    lim = joint_limits(pin_scene, pin_scene.joint_names)
    v, a = lim.velocity * 1.05, lim.acceleration * 1.5
    rng = np.random.default_rng(7)
    certified = 0
    for dt in (0.004, 0.02, 0.1):
        for _ in range(12):
            q1 = pin_scene.start_q.copy()
            q1[0] += rng.uniform(0.0, 0.2)
            q2 = q1.copy()
            q2[0] += rng.uniform(-1.0, 1.0) * 0.9 * v[0] * dt
            if not (ch.is_valid(q1, pin_scene.initial_state) and ch.is_valid(q2, pin_scene.initial_state)):
                continue
            g = cert.certify_gap(q1, q2, dt, v, None, a)
            t = np.linspace(0.0, 1.0, 401)
            line = q1[None, :] + t[:, None] * (q2 - q1)[None, :]
            if not g.certified:
                continue
            certified += 1
            assert ch.states_valid(line).all()
            bulge = (a * dt * dt / 2.0)[None, :] * (t * (1.0 - t))[:, None]
            for sign in (rng.choice([-1.0, 1.0], size=pin_scene.nq) for _ in range(4)):
                bent = np.clip(line + sign[None, :] * bulge, pin_scene.lower, pin_scene.upper)  # within the limits
                assert ch.states_valid(bent).all(), (dt, q1[0], q2[0])
    assert certified > 10


def test_a_late_burst_with_an_acceleration_above_the_limits_is_not_spanned_across_it(clear_scene):
    """A burst that turns joint 1 around within one 1 ms step (600 rad/s^2): the tube of a
    span across that turn would rest on a limit the stream breaks, so spans stop before
    it and the turn is checked (and counted) state by state."""
    names = clear_scene.joint_names
    q = clear_scene.start_q.copy()
    states = []
    for k in range(80):
        p = q.copy()
        p[0] += 0.3e-3 * (k if k < 40 else 80 - k)  # 0.3 rad/s out, then at once back
        states.append((S + k * S // 1000, p))
    m, _, clock = _monitor(clear_scene)
    m.on_joint_state(names, states[0][1].tolist(), states[0][0])
    for t, p in states[1:]:
        m.receive_state(names, p.tolist(), t)
    clock.t += 2.0
    m.process()
    st = m.stats
    assert st.states_skipped > 0 and st.states_checked + st.states_skipped == st.states_received == len(states)
    assert st.acceleration_exceeded >= 1 and st.violations == 0
