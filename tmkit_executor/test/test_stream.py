"""Unit tests of the ROS-free streaming core: schedules, events, the real-time loop."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from simclock import SimClock

from tmkit_executor.stream import (
    EventKind,
    ScheduleError,
    StreamStatus,
    build_schedule,
    check_schedule_path,
    run_stream,
    tick_offset_ns,
)
from tmkit_planner import planfile
from tmkit_planner.checker import Checker, check_plan_with
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import load_scene
from tmkit_planner.trajectory.limits import joint_limits
from tmkit_planner.trajectory.timing import time_waypoints

DATA = Path(__file__).resolve().parents[2] / "tmkit_planner" / "test" / "data"
EXAMPLES = Path(__file__).resolve().parents[1] / "tmkit_executor" / "examples"


def _simulated_time() -> dict:
    """``run_stream``'s clock and sleep, simulated: the stream plays at once, on its deadlines."""
    c = SimClock()
    return {"clock": c.now_ns, "sleep": c.sleep}


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


class ListSink:
    def __init__(self):
        self.items: list[tuple] = []

    def state(self, tick, q, qd, offset_ns):
        self.items.append(("state", tick, q.copy(), offset_ns))

    def event(self, ev, offset_ns):
        self.items.append(("event", ev, offset_ns))


def test_untimed_motions_stream_their_timing_through_the_waypoints(scene):
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    rate = 400.0
    s = build_schedule(scene, plan, rate=rate)
    assert s.joint_names == scene.joint_names and s.positions.shape == (len(s), scene.nq)
    prev_last = -1
    for m in s.motions:
        op = plan.ops[m.op_index]
        idx = scene.variable_indices(op.variables)
        assert m.first_tick == prev_last + 1  # each motion starts on the tick after the previous one
        # the streamed motion: the plan's waypoints, timed under the URDF limits (no resampling)
        assert np.array_equal(m.motion.waypoints, op.waypoints)
        want = time_waypoints(op.waypoints, joint_limits(scene, op.variables))
        assert np.allclose(m.motion.times, want.times)
        # first and last ticks are exactly the first and last waypoints
        assert np.array_equal(s.positions[m.first_tick][idx], op.waypoints[0])
        assert np.array_equal(s.positions[m.last_tick][idx], op.waypoints[-1])
        # every tick is the controller-rule interpolation at its time
        it = Interpolation(m.motion.times, m.motion.waypoints, m.motion.velocities, m.motion.accelerations)
        for k in range(m.first_tick, m.last_tick + 1, 7):
            q, qd, _ = it.sample(m.local_time(k))
            assert np.allclose(s.positions[k][idx], q) and np.allclose(s.velocities[k][idx], qd)
        prev_last = m.last_tick
    assert len(s) == prev_last + 1


def test_a_dense_sweep_streams_as_fast_as_its_corner_twin(scene):
    names = ("panda_joint1",)
    w = np.linspace(0.0, 1.0, 201)[:, None]
    dense = build_schedule(scene, Plan([MotionPlan(names, w)]), rate=250.0)
    twin = build_schedule(scene, Plan([MotionPlan(names, w[[0, -1]])]), rate=250.0)
    assert dense.duration <= 1.2 * twin.duration
    v = np.abs(dense.velocities[:, scene.joint_index("panda_joint1")])
    assert v.max() > 0.5 * 2.175  # it does not creep from waypoint to waypoint
    assert np.all(v <= 2.175 * (1 + 1e-6))


def test_schedule_memory_does_not_grow_with_duration(scene):
    import tracemalloc

    names = ("panda_joint1",)
    w = np.array([[0.0], [0.1]])
    short = Plan([MotionPlan(names, w, times=[0.0, 10.0])])
    long = Plan([MotionPlan(names, w, times=[0.0, 100000.0])])
    sizes = []
    for plan in (short, long):
        tracemalloc.start()
        s = build_schedule(scene, plan, rate=250.0)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        sizes.append(peak)
        assert len(s) == int(round(plan.ops[0].times[-1] * 250)) + 1
    assert sizes[1] < 2 * sizes[0] + 100_000  # 25 M ticks would be > 400 MB if materialised
    assert np.isclose(s.positions[len(s) // 2][scene.joint_index("panda_joint1")], 0.05)


def test_collisions_are_checked_along_the_interpolation_not_only_at_ticks(scene):
    # a timed motion whose waypoints and straight line are free but whose cubic
    # interpolation swings the arm down through the table between two points
    j2 = scene.joint_index("panda_joint2")
    q0 = scene.start_q
    names = ("panda_joint2",)
    w = np.array([[q0[j2]], [q0[j2]]]) + np.array([[0.0], [0.01]])
    v = np.array([[40.0], [40.0]])  # far out and back within the segment
    plan = Plan([MotionPlan(names, w, times=[0.0, 1.0], velocities=v)])
    ck = Checker(scene)
    assert check_plan_with(ck, Plan([MotionPlan(names, w)])).ok  # the polyline is fine
    bad = check_plan_with(ck, plan)  # the plan check judges the interpolation a controller executes
    assert not bad.ok and bad.op_index == 0 and bad.waypoint_index == 0 and 0 < bad.parameter < 1
    s = build_schedule(scene, plan, rate=1.0)  # only two ticks: both at the waypoints
    assert all(ck.is_valid(s.positions[k], s.states[0]) for k in range(len(s)))
    r = check_schedule_path(s, ck, 0.01)
    assert not r.ok and r.op_index == 0 and r.waypoint_index == 0
    assert "between waypoints 0 and 1" in r.violations[0]


def test_unnamed_joints_hold_and_mimic_joints_follow(scene):
    plan = Plan([MotionPlan(("panda_joint1", "panda_finger_joint1"), [[0.0, 0.04], [0.3, 0.01]])])
    s = build_schedule(scene, plan, rate=500.0)
    j2 = scene.joint_index("panda_joint2")
    f1, f2 = scene.joint_index("panda_finger_joint1"), scene.joint_index("panda_finger_joint2")
    assert np.all(s.positions[:, j2] == scene.start_q[j2])
    assert np.array_equal(s.positions[:, f2], s.positions[:, f1])
    assert s.positions[-1, f1] == 0.01


def test_events_are_in_plan_order_between_the_right_motions(scene):
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    s = build_schedule(scene, plan, rate=250.0)
    kinds = [(e.kind, e.op_index) for e in s.events]
    assert kinds == [
        (EventKind.ACTION_STARTED, 0),
        (EventKind.REPARENT, 2),
        (EventKind.REPARENT, 4),
        (EventKind.ACTION_FINISHED, 0),
    ]
    m1, m3, m5 = s.motions
    r1, r2 = s.events[1], s.events[2]
    assert r1.tick == m1.last_tick + 1 == m3.first_tick and r1.time == s.time(m1.last_tick)
    assert r2.tick == m3.last_tick + 1 == m5.first_tick
    assert s.events[-1].tick == len(s)
    # the pose comes from the scene graph at the state the reparent happens at
    ck = Checker(scene)
    want = ck.reparent(scene.initial_state, s.positions[m1.last_tick], "block_c", "panda_hand_tcp")
    assert np.allclose(r1.pose, want.poses[want.index("block_c")], atol=1e-12)
    assert s.states[r1.state_index].parent("block_c") == "panda_hand_tcp"
    assert (s.state_index[m3.first_tick : m3.last_tick + 1] == r1.state_index).all()
    assert s.final_state.parent("block_c") == "table"


def test_actions_close_before_the_next_starts(scene):
    plan = planfile.parse_file(EXAMPLES / "sussman_panda.tmp")
    s = build_schedule(scene, plan, rate=100.0)
    seq = [e.kind for e in s.events]
    assert seq == [EventKind.ACTION_STARTED, EventKind.ACTION_FINISHED] * 6
    assert s.action_of_op(3) == plan.ops[2].text == "PUT-DOWN block_c"


def test_names_the_op_with_unknown_joints_and_frames(scene):
    with pytest.raises(ScheduleError, match=r"op 1: motion: variables not in robot .*: elbow_joint"):
        build_schedule(scene, Plan([Action("x"), MotionPlan(("elbow_joint",), [[0.0]])]))
    with pytest.raises(ScheduleError, match=r"op 0: .*unknown frame 'block_z'"):
        build_schedule(scene, Plan([Reparent("block_z", "table")]))
    with pytest.raises(ScheduleError, match="speed_scale"):
        build_schedule(scene, Plan([Action("x")]), speed_scale=1.5)


def test_timed_motions_keep_their_times(scene):
    names = ("panda_joint1",)
    w = np.array([[0.0], [0.1], [0.3]])
    s = build_schedule(scene, Plan([MotionPlan(names, w, times=[0.0, 0.1003, 0.5])]), rate=100.0)
    m = s.motions[0]
    assert list(m.waypoint_ticks) == [0, 11, 50] and len(s) == 51
    j = scene.joint_index("panda_joint1")
    assert s.positions[0][j] == 0.0 and s.positions[50][j] == 0.3
    assert np.isclose(s.positions[5][j], 0.05 / 0.1003 * 0.1)  # linear between points without velocities
    assert np.isclose(s.velocities[5][j], 0.1 / 0.1003)


def test_run_stream_delivers_ticks_and_events_in_order_on_time(scene):
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    s = build_schedule(scene, plan, rate=2000.0)
    sink = ListSink()
    r = run_stream(s, sink, checker=Checker(scene), **_simulated_time())
    assert r.status is StreamStatus.DONE and r.ticks == len(s) and r.checks == len(s)
    assert r.events == len(s.events) and r.ops_done == len(plan.ops)
    ticks = [it[1] for it in sink.items if it[0] == "state"]
    assert ticks == list(range(len(s)))
    # each event comes right after the state before it
    order = [("s", it[1]) if it[0] == "state" else ("e", it[1].tick) for it in sink.items]
    for i, (kind, t) in enumerate(order):
        if kind == "e" and t > 0:
            assert ("s", t - 1) in order[:i] and ("s", t) not in order[:i]
    offsets = [it[3] for it in sink.items if it[0] == "state"]
    assert offsets == [tick_offset_ns(k, 2000.0) for k in range(len(s))]
    assert r.missed_ticks == 0 and not r.lateness_ns.any(), "every tick on its deadline"
    assert r.last_state.parent("block_c") == "table"


def test_run_stream_stops_before_the_first_invalid_state(scene):
    plan = planfile.parse_file(DATA / "panda_carry_into_table.tmp")
    s = build_schedule(scene, plan, rate=2000.0)
    ck = Checker(scene)
    bad = next(k for k in range(len(s)) if not ck.is_valid(s.positions[k], s.states[s.state_index[k]]))
    sink = ListSink()
    r = run_stream(s, sink, checker=Checker(scene), **_simulated_time())
    assert r.status is StreamStatus.VIOLATION and r.violation_tick == bad
    assert r.ticks == bad and [it[1] for it in sink.items if it[0] == "state"][-1] == bad - 1
    assert any("table" in v and "block_c" in v for v in r.violation.violations)
    assert r.last_state.parent("block_c") == "panda_hand_tcp"


def test_cancel_stops_before_the_next_tick(scene):
    plan = planfile.parse_file(EXAMPLES / "sussman_panda.tmp")
    s = build_schedule(scene, plan, rate=1000.0)
    cancel = threading.Event()

    class CancelAt(ListSink):
        def state(self, tick, q, qd, offset_ns):
            super().state(tick, q, qd, offset_ns)
            if tick == 30:
                cancel.set()

    sink = CancelAt()
    r = run_stream(s, sink, cancel=cancel, **_simulated_time())
    assert r.status is StreamStatus.CANCELLED
    assert r.ticks == 31  # the tick after the cancel is not published
    assert np.array_equal(r.last_q, s.positions[30])


def test_non_finite_states_are_never_published(scene):
    names = ("panda_joint1",)
    plan = Plan([MotionPlan(names, [[0.0], [0.1]], times=[0.0, 0.1])])
    s = build_schedule(scene, plan, rate=100.0)
    # corrupt the streamed motion as a buggy producer could (bypassing validation)
    bad = s.motions[0].interpolation
    bad._c[0, 1, 0] = np.nan
    s._cache = None
    sink = ListSink()
    r = run_stream(s, sink, **_simulated_time())
    assert r.status is StreamStatus.VIOLATION and r.violation_tick == 1
    assert "non-finite" in r.violation.violations[0] and "panda_joint1" in r.violation.violations[0]
    assert all(np.isfinite(it[2]).all() for it in sink.items if it[0] == "state")


def test_lift_off_from_a_block_is_valid_whatever_was_checked_before(scene):
    """Regression: at the exact face contact of a block lifted off the block it stood
    on, a warm-started GJK (the previous query's guess) made EPA fail and report a
    collision a fresh query does not see, so the stored Sussman plan was refused at
    op 4 by the executor's path check. Checking is history-independent now."""
    plan = planfile.parse_file(Path(__file__).resolve().parent / "data" / "sussman_planned.tmp")
    schedule = build_schedule(scene, plan, rate=250.0, checker=Checker(scene))
    assert check_schedule_path(schedule, Checker(scene), 0.01).ok
    lift = schedule.motions[1]  # op 4: block_c leaves block_a
    assert lift.op_index == 4
    state = schedule.states[lift.state_index]
    _, _, q = next(iter(lift.interpolation.iter_dense(0.01)))
    states = scene.motion_states(lift.motion.variables, q[:6], lift.q_base)
    for checker_kind in (dict(prefilter=True), dict(prefilter=False)):
        in_order = Checker(scene, **checker_kind).states_valid(states, state)
        alone = [Checker(scene, **checker_kind).is_valid(s, state) for s in states]
        assert in_order.tolist() == alone == [True] * len(states)


def test_speed_scale_slows_timed_motions_on_the_same_path(scene):
    """A timed motion at speed scale 0.5 takes twice as long, through the same states
    (times / s, velocities x s, accelerations x s^2)."""
    names = ("panda_joint1",)
    j1 = scene.joint_index("panda_joint1")
    q0 = scene.start_q[j1]
    w = np.array([[q0], [q0 + 0.1], [q0 + 0.2]])
    v = np.array([[0.0], [0.1], [0.0]])
    a = np.zeros_like(w)
    plan = Plan([MotionPlan(names, w, times=[0.0, 1.0, 2.0], velocities=v, accelerations=a)])
    full = build_schedule(scene, plan, rate=100.0)
    half = build_schedule(scene, plan, rate=100.0, speed_scale=0.5)
    assert full.duration == pytest.approx(2.0, abs=0.011) and half.duration == pytest.approx(4.0, abs=0.011)
    m_full, m_half = full.motions[0].motion, half.motions[0].motion
    assert np.allclose(m_half.times, 2.0 * m_full.times)
    assert np.allclose(m_half.velocities, 0.5 * m_full.velocities)
    # the state at scaled time 2t is the state at t
    for k in (0, 37, 100, 150, 200):
        assert np.allclose(half.positions[2 * k], full.positions[k], atol=1e-9)
