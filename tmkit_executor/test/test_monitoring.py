"""The monitor's checks without ROS: violations, velocities, reparents in stream-time order, worlds.

Real scene, Pinocchio and coal; reports and log lines are collected in lists; the clock is
a counter the test advances (no sleeps)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tmkit_executor.monitoring import MAX_LISTED, QUIET_S, Monitor, ReparentNote
from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldModel

S = 1_000_000_000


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


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture
def mon(scene):
    out, clock = Collect(), Clock()
    m = Monitor(scene, out, clearance_period=math.inf, clock=clock)
    m.out_, m.clock_ = out, clock  # the test's handles
    return m


def _colliding(scene):
    q = scene.start_q.copy()
    q[1], q[3] = 1.6, -0.3  # the arm reaches down through the table
    assert not Checker(scene).is_valid(q, scene.initial_state)
    return q


def _send(m: Monitor, q, t_ns):
    return m.on_joint_state(m.scene.joint_names, [float(x) for x in q], t_ns)


def test_valid_states_pass_and_a_run_of_invalid_ones_is_one_violation(scene, mon):
    q0, bad = scene.start_q.copy(), _colliding(scene)
    assert _send(mon, q0, 1 * S) is True
    # a slow move into the table: 10 s later, so no velocity limit is exceeded
    assert _send(mon, bad, 11 * S) is False
    assert _send(mon, bad, 12 * S) is False
    assert mon.stats.invalid_states == 2 and mon.stats.violations == 1
    assert len(mon.out_.reports) == 1
    r = mon.out_.reports[0]
    assert not r.ok and r.stamp_ns == 11 * S and r.time == pytest.approx(10.0)
    assert any("collision" in v for v in r.violations), r.violations
    assert _send(mon, q0, 22 * S) is False, "the straight line back through the table is checked too"
    _send(mon, q0, 23 * S)
    _send(mon, bad, 33 * S)
    assert mon.stats.violations >= 2 and len(mon.out_.reports) == mon.stats.violations
    assert mon.stats.states_checked == 6


def test_a_jump_faster_than_the_velocity_limits_is_a_violation(scene, mon):
    q0 = scene.start_q.copy()
    q1 = q0.copy()
    q1[0] += 0.2  # 0.2 rad in 1 ms
    assert _send(mon, q0, 1 * S)
    assert _send(mon, q1, 1 * S + 1_000_000) is False
    assert "panda_joint1" in " ".join(mon.out_.reports[-1].violations)


def test_a_new_publisher_starts_a_new_stream_and_the_step_to_it_is_not_judged(scene, mon):
    """A restarted executor (a new publisher GID) starts where it starts: the jump from the
    old stream's last state is no motion, so neither velocity nor the line is judged; the
    next step of the new stream is."""
    q0 = scene.start_q.copy()
    q1 = q0.copy()
    q1[0] += 0.2  # 0.2 rad in 1 ms: a violation within one stream
    names = scene.joint_names
    assert mon.on_joint_state(names, q0.tolist(), 1 * S, "gid-a") is True
    assert mon.on_joint_state(names, q1.tolist(), 1 * S + 1_000_000, "gid-b") is True
    assert mon.stats.violations == 0 and mon.stats.states_checked == 2
    assert any("new joint_states publisher" in t for lvl, t in mon.out_.logs if lvl == "info")
    assert mon.on_joint_state(names, q0.tolist(), 1 * S + 2_000_000, "gid-b") is False
    assert "panda_joint1" in " ".join(mon.out_.reports[-1].violations)


def test_non_finite_values_are_violations(scene, mon):
    q = scene.start_q.copy()
    q[2] = math.nan
    assert _send(mon, q, 1 * S) is False
    assert mon.out_.reports and mon.out_.reports[-1].violations


def test_states_with_mismatched_names_are_ignored_and_unknown_joints_logged_once(scene, mon):
    assert mon.on_joint_state(["panda_joint1", "panda_joint2"], [0.0], 1 * S) is None
    assert mon.on_joint_state(["panda_joint1"], [0.0, 1.0], 2 * S) is None
    assert mon.stats.states_checked == 0
    assert sum("names but" in t for _, t in mon.out_.logs) == 1
    names = [*scene.joint_names, "not_a_joint"]
    for k in range(3):
        mon.on_joint_state(names, [*scene.start_q.tolist(), 5.0], (3 + k) * S)
    assert sum("not_a_joint" in t for _, t in mon.out_.logs) == 1
    assert mon.stats.states_checked == 3 and mon.stats.violations == 0


def test_a_late_reparent_is_applied_at_the_configuration_of_its_stamp(scene, mon):
    q_a = scene.start_q.copy()
    q_b = q_a.copy()
    q_b[0] += 0.6
    _send(mon, q_a, 1 * S)
    _send(mon, q_b, 2 * S)
    mon.on_reparent(ReparentNote("block_c", scene.end_effector, S + S // 2))  # between the two, arriving late
    chk = Checker(scene)
    expected = chk.reparent(scene.initial_state, q_a, "block_c", scene.end_effector).pose("block_c")
    wrong = chk.reparent(scene.initial_state, q_b, "block_c", scene.end_effector).pose("block_c")
    got = mon.state.pose("block_c")
    assert mon.state.parent("block_c") == scene.end_effector and mon.stats.reparents == 1
    assert np.allclose(got.translation, expected.translation, atol=1e-9)
    assert not np.allclose(got.translation, wrong.translation, atol=1e-3)
    # the identity pose of the note is not the monitor's own: a warning, the reparent still applies
    assert any(level == "warning" and "differs" in text for level, text in mon.out_.logs)
    # the state stamped after it was judged with the old attachment: said, and counted
    assert mon.stats.late_reparents == 1
    assert any(level == "warning" and "arrived after states up to" in text for level, text in mon.out_.logs)


def test_an_early_reparent_waits_for_the_states_after_it_or_for_a_quiet_stream(scene, mon):
    q = scene.start_q.copy()
    _send(mon, q, 1 * S)
    mon.on_reparent(ReparentNote("block_c", scene.end_effector, 3 * S))
    assert mon.pending == 1 and mon.state.parent("block_c") != scene.end_effector
    _send(mon, q, 2 * S)  # before the reparent's stamp: still pending
    assert mon.pending == 1
    mon.flush_pending()  # the stream is not quiet yet
    assert mon.pending == 1
    mon.clock_.t += QUIET_S + 0.01
    mon.flush_pending()
    assert mon.pending == 0 and mon.state.parent("block_c") == scene.end_effector
    # with states after its stamp, a reparent is applied before the first of them is checked
    mon.on_reparent(ReparentNote("block_c", "table", 4 * S))
    assert mon.pending == 1
    _send(mon, q, 5 * S)
    assert mon.pending == 0 and mon.state.parent("block_c") == "table"


def test_an_unknown_frame_in_a_reparent_is_logged_and_ignored(scene, mon):
    before = mon.state
    mon.on_reparent(ReparentNote("no_such_frame", "table", 0, op_index=4))
    assert mon.state is before and mon.stats.reparents == 0
    assert any(level == "error" and "op 4" in text for level, text in mon.out_.logs)


def test_worlds_replace_the_state_unless_from_another_scene_or_older_than_applied_reparents(scene, mon):
    chk = Checker(scene)
    q = scene.start_q.copy()
    held = chk.reparent(scene.initial_state, q, "block_c", scene.end_effector)
    wm = WorldModel.start(scene, q, scene.initial_state)
    w = wm.update(scene, q, held, 5 * S)
    assert mon.on_world(w) is True
    assert mon.state.parent("block_c") == scene.end_effector and mon.stats.worlds == 1
    assert mon.on_world(w) is False, "the same version twice"
    other = type(w)(**{**w.__dict__, "scene": "ur5_blocks", "version": w.version + 1})
    assert mon.on_world(other) is False
    assert any("ur5_blocks" in text for level, text in mon.out_.logs if level == "error")
    # a reparent stamped after a world: an older world does not undo it
    _send(mon, q, 8 * S)
    mon.on_reparent(ReparentNote("block_c", "table", 7 * S))  # states after it were checked: applied now
    assert mon.state.parent("block_c") == "table"
    stale = wm.update(scene, q, scene.initial_state, 6 * S)
    assert mon.on_world(stale) is False and mon.state.parent("block_c") == "table"


def test_a_world_sent_during_a_stream_holds_from_its_stamp_on(scene, mon):
    chk = Checker(scene)
    q = scene.start_q.copy()
    held = chk.reparent(scene.initial_state, q, "block_c", scene.end_effector)
    wm = WorldModel.start(scene, q, scene.initial_state)
    start = mon.state.parent("block_c")
    _send(mon, q, 1 * S)
    assert mon.on_world(wm.update(scene, q, held, 3 * S)) is True
    assert mon.pending == 1 and mon.state.parent("block_c") == start
    _send(mon, q, 2 * S)  # stamped before the world: judged without it
    assert mon.pending == 1 and mon.state.parent("block_c") == start and mon.stats.worlds == 0
    _send(mon, q, 4 * S)
    assert mon.pending == 0 and mon.state.parent("block_c") == scene.end_effector and mon.stats.worlds == 1
    # a world stamped before states already checked holds at once
    assert mon.on_world(wm.update(scene, q, scene.initial_state, 3 * S + 1)) is True
    assert mon.pending == 0 and mon.state.parent("block_c") == start and mon.stats.worlds == 2
    # a world with the reparent it follows (same stamp): both apply before the first later state
    mon.on_reparent(ReparentNote("block_c", scene.end_effector, 5 * S))
    assert mon.on_world(wm.update(scene, q, held, 5 * S)) is True
    assert mon.pending == 2
    _send(mon, q, 6 * S)
    assert mon.pending == 0 and mon.state.parent("block_c") == scene.end_effector
    assert mon.stats.reparents == 1 and mon.stats.worlds == 3


def test_source_conflicts_and_the_summary(scene, mon):
    bad = _colliding(scene)
    _send(mon, scene.start_q, 1 * S)
    _send(mon, bad, 11 * S)
    mon.unchecked("2 publishers on /joint_states", 12 * S)
    mon.unchecked(None, 12 * S)
    assert mon.stats.source_conflicts == 1 and mon.stats.unchecked_states == 2
    summary = mon.summary_report()
    assert not summary.ok and summary.states_checked == 2 and summary.stamp_ns == 11 * S
    assert "2 publishers on /joint_states" in summary.violations
    assert "2 publishers" in mon.out_.reports[-1].violations[0]
    assert "1 times two joint_states publishers (2 states not checked)" in mon.stats.summary()


def test_a_clean_summary_is_ok_and_carries_the_clearance(scene):
    out, clock = Collect(), Clock()
    m = Monitor(scene, out, clearance_period=1.0, clock=clock)
    for k in range(3):
        m.on_joint_state(scene.joint_names, scene.start_q.tolist(), (k + 1) * S)
    assert m.stats.clearance_queries == 1, "at most one clearance query per period"
    clock.t += 1.0
    m.on_joint_state(scene.joint_names, scene.start_q.tolist(), 4 * S)
    assert m.stats.clearance_queries == 2
    s = m.summary_report()
    assert s.ok and s.violations == [] and s.states_checked == 4
    assert s.min_distance is not None and s.min_distance > 0 and s.time == pytest.approx(3.0)


def test_the_list_of_seen_violations_is_bounded(mon):
    mon.stats.note([f"v{i}" for i in range(MAX_LISTED + 5)])
    mon.stats.note(["v0"])
    assert mon.stats.seen == [f"v{i}" for i in range(MAX_LISTED)]


def test_a_step_too_long_to_certify_is_a_gap_not_a_collision(scene, mon):
    """Near the table, states 2 s apart cannot be certified (the arm could have gone
    anywhere the velocity limits allow): counted and warned about once per run, not a
    violation; 2 ms apart far from everything they are certified."""
    q0 = scene.start_q.copy()
    q1 = q0.copy()
    q1[0] += 0.001
    assert _send(mon, q0, 1 * S) and _send(mon, q1, 1 * S + 2_000_000)
    assert mon.stats.uncertified_gaps == 0
    for k in range(3):
        assert _send(mon, q1 if k % 2 else q0, (3 + 2 * k) * S) is True
    assert mon.stats.violations == 0 and not mon.out_.reports
    assert mon.stats.uncertified_gaps == 3 and mon.stats.gap_episodes == 1
    warnings = [t for lvl, t in mon.out_.logs if lvl == "warning" and "uncertified gap" in t]
    assert len(warnings) == 1 and "certifiable up to" in warnings[0]
    assert "3 steps too long to certify (1 runs; not collisions)" in mon.stats.summary()
    # a certified step ends the run: the next long gap is a new one
    assert _send(mon, q1, 7 * S + 2_000_000) and mon.stats.uncertified_gaps == 3
    assert _send(mon, q0, 12 * S) and mon.stats.gap_episodes == 2


def test_a_robots_servo_a_hair_past_a_limit_is_at_the_limit_within_limit_tolerance(scene):
    """A finger sent to its open limit settles 2e-5 m past it: a violation for an exact
    stream (limit_tolerance 0), at the limit for a robot's stream (limit_tolerance 1e-3);
    further than the tolerance it is a violation either way."""
    q = scene.start_q.copy()
    q[7] = q[8] = 0.04 + 2e-5  # the Panda's fingers open at their 0.04 m limit
    far = scene.start_q.copy()
    far[7] = far[8] = 0.04 + 2e-3
    for tol, ok in ((0.0, False), (1e-3, True)):
        m = Monitor(scene, Collect(), clearance_period=math.inf, clock=Clock(), limit_tolerance=tol)
        assert _send(m, q, 1 * S) is ok
        assert _send(m, far, 2 * S) is False
        assert "panda_finger_joint1 above upper limit" in " ".join(m.out.reports[-1].violations)


def test_a_continuous_joint_reported_wrapped_crosses_the_wrap_by_a_small_step():
    """A driver may report a continuous joint in (-pi, pi]: the monitor follows it across the
    wrap the short way (the same poses), not as a turn in one step."""
    scene = load_scene("kinova_blocks")
    assert scene.continuous[0]
    out, clock = Collect(), Clock()
    m = Monitor(scene, out, clearance_period=math.inf, clock=clock)
    q = scene.start_q.copy()
    angles = np.arange(q[0], 3.6, 0.02)  # base joint at 0.4 rad/s, past pi
    for i, a in enumerate(angles):
        q[0] = a
        wrapped = q.copy()
        wrapped[0] = math.atan2(math.sin(a), math.cos(a))
        assert m.on_joint_state(scene.joint_names, [float(x) for x in wrapped], (1 + i) * S // 20) is True, a
    assert wrapped[0] < 0 < angles[-1], "the last reports were wrapped"
    assert m.q[0] == pytest.approx(angles[-1], abs=1e-9), "the angle the robot turned to, unbounded"
    assert m.stats.violations == 0 and out.reports == [], out.reports
    assert m.stats.states_checked == len(angles)


def test_a_rule_added_to_the_list_judges_every_state_after_the_default_ones(scene, mon):
    from tmkit_executor.monitor.rules import StateStep

    class AboveTable:  # the example of docs/architecture.md, "Where to put new code"
        name, index, low = "above table", 0, 0.0

        def check(self, step: StateStep) -> list[str]:
            return [] if step.q[self.index] >= self.low else [f"joint {self.index} below {self.low:g}"]

    assert [r.name for r in mon.rules] == ["step", "state", "motion"]
    mon.rules.append(AboveTable())
    q = scene.start_q.copy()
    q[0] = 0.1
    assert _send(mon, q, 1 * S) is True
    q[0] = -0.1
    assert _send(mon, q, 11 * S) is False
    assert mon.stats.violations == 1 and mon.stats.seen == ["joint 0 below 0"]
    bad = _colliding(scene)
    bad[0] = -0.1
    assert _send(mon, bad, 21 * S) is False  # the state rule, before it, names the collision
    assert mon.stats.violations == 2 and all(v.startswith("collision") for v in mon.stats.seen[1:])
