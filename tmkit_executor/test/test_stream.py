"""Unit tests of the ROS-free streaming core: schedules, events, the real-time loop."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from tmkit_executor.stream import (
    EventKind,
    ScheduleError,
    StreamStatus,
    TimedMotion,
    build_schedule,
    run_stream,
    tick_offset_ns,
)
from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.scene import load_scene
from tmkit_planner.timing import time_parameterize

DATA = Path(__file__).resolve().parents[2] / "tmkit_planner" / "test" / "data"
EXAMPLES = Path(__file__).resolve().parents[1] / "tmkit_executor" / "examples"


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


def test_every_waypoint_is_on_its_tick_with_exact_values(scene):
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    rate = 400.0
    s = build_schedule(scene, plan, rate=rate)
    assert s.joint_names == scene.joint_names and s.positions.shape == (len(s), scene.nq)
    prev_last = -1
    for m in s.motions:
        op = plan.ops[m.op_index]
        idx = scene.variable_indices(op.variables)
        assert m.first_tick == prev_last + 1  # each motion starts on the tick after the previous one
        assert np.array_equal(s.positions[m.waypoint_ticks][:, idx], op.waypoints)
        assert s.at_waypoint[m.waypoint_ticks].all()
        # the times are those of the Ruckig parameterization with quantum = 1/rate
        v = np.array(scene.model.velocityLimit)[idx]
        from tmkit_executor.stream import motion_limits

        tp = time_parameterize(op.waypoints, motion_limits(scene, idx, 1.0), quantum=1 / rate)
        assert np.array_equal(m.waypoint_ticks - m.first_tick, np.rint(tp.times * rate).astype(int))
        assert (v > 0).all()
        prev_last = m.last_tick
    assert len(s) == prev_last + 1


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


def test_timed_motions_keep_their_times_and_land_on_ticks(scene):
    names = ("panda_joint1",)
    w = np.array([[0.0], [0.1], [0.3]])
    tm = TimedMotion(np.array([0.0, 0.1003, 0.5]))
    s = build_schedule(scene, Plan([MotionPlan(names, w)]), rate=100.0, timed={0: tm})
    m = s.motions[0]
    assert list(m.waypoint_ticks) == [0, 10, 50]
    j = scene.joint_index("panda_joint1")
    assert np.array_equal(s.positions[m.waypoint_ticks, j], w[:, 0])
    assert np.isclose(s.positions[5, j], 0.05)  # linear between points without velocities
    with pytest.raises(ScheduleError, match="decreases"):
        build_schedule(scene, Plan([MotionPlan(names, w)]), timed={0: TimedMotion(np.array([0.0, 0.2, 0.1]))})


def test_run_stream_delivers_ticks_and_events_in_order_on_time(scene):
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    s = build_schedule(scene, plan, rate=2000.0)
    sink = ListSink()
    r = run_stream(s, sink, checker=Checker(scene))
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
    assert r.last_state.parent("block_c") == "table"


def test_run_stream_stops_before_the_first_invalid_state(scene):
    plan = planfile.parse_file(DATA / "panda_carry_into_table.tmp")
    s = build_schedule(scene, plan, rate=2000.0)
    ck = Checker(scene)
    bad = next(k for k in range(len(s)) if not ck.is_valid(s.positions[k], s.states[s.state_index[k]]))
    sink = ListSink()
    r = run_stream(s, sink, checker=Checker(scene))
    assert r.status is StreamStatus.VIOLATION and r.violation_tick == bad
    assert r.ticks == bad and [it[1] for it in sink.items if it[0] == "state"][-1] == bad - 1
    assert any("table" in v and "block_c" in v for v in r.violation.violations)
    assert r.last_state.parent("block_c") == "panda_hand_tcp"


def test_cancel_stops_within_one_period(scene):
    plan = planfile.parse_file(EXAMPLES / "sussman_panda.tmp")
    s = build_schedule(scene, plan, rate=100.0)
    cancel = threading.Event()
    sink = ListSink()
    timer = threading.Timer(0.3, cancel.set)
    timer.start()
    r = run_stream(s, sink, cancel=cancel)
    assert r.status is StreamStatus.CANCELLED
    assert 20 <= r.ticks <= 40  # 0.3 s at 100 Hz, give or take scheduling
    assert r.wall_s < 0.3 + 0.05
    assert np.array_equal(r.last_q, s.positions[r.ticks - 1])
