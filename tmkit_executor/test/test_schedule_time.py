"""Unit tests of a schedule at any time: state_at, step_at, sample, tick_at and Schedule.from_execution."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tmkit_executor.bag import ACTION_FAILED, ACTION_FINISHED, ACTION_STARTED, Event, Execution, JointSamples
from tmkit_executor.stream import EventKind, Schedule, ScheduleError, build_schedule
from tmkit_planner import planfile
from tmkit_planner.planfile import Action, MotionPlan, Plan
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import load_scene

PLAN = Path(__file__).resolve().parent / "data" / "sussman_planned.tmp"
J = ("panda_joint1", "panda_joint2")


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def sussman(scene):
    return build_schedule(scene, planfile.parse_file(PLAN), rate=250.0)


def _timed(scene, **kw) -> Schedule:
    """One timed motion of two joints from the start (times 0, 0.3, 1.0) at 10 Hz."""
    q0 = scene.start_q[[scene.joint_index(n) for n in J]]
    w = np.array([q0, q0 + np.array([0.2, -0.1]), q0 + np.array([0.5, 0.1])])
    return build_schedule(scene, Plan([Action("GO"), MotionPlan(J, w, times=[0.0, 0.3, 1.0], **kw)]), rate=10.0)


@pytest.mark.parametrize(
    "rule",
    ["linear", "cubic", "quintic"],
)
def test_state_between_ticks_follows_the_interpolation_rule(scene, rule):
    v = np.array([[0.0, 0.0], [0.4, 0.1], [0.0, 0.0]])
    a = np.array([[0.0, 0.0], [0.0, 0.5], [0.0, 0.0]])
    kw = {"linear": {}, "cubic": {"velocities": v}, "quintic": {"velocities": v, "accelerations": a}}[rule]
    s = _timed(scene, **kw)
    m = s.motions[0]
    w = m.motion.waypoints
    it = Interpolation(m.motion.times, w, m.motion.velocities, m.motion.accelerations)
    cols = [scene.joint_index(n) for n in J]
    for t in (0.05, 0.17, 0.3, 0.64, 0.999):
        st = s.state_at(t)
        q, qd, wi, at = it.sample_at(t)
        np.testing.assert_allclose(st.q[cols], q, atol=1e-12)
        np.testing.assert_allclose(st.qd[cols], qd, atol=1e-12)
        others = np.setdiff1d(np.arange(scene.nq), cols + [mm.index for mm in scene.mimics])
        np.testing.assert_array_equal(st.q[others], scene.start_q[others])  # unnamed joints hold
        assert st.step.waypoint_index == wi and st.step.at_waypoint == at and st.step.motion == 0
        assert st.step.op_index == 1 and st.step.action == "GO"
    mid = s.state_at(0.15).q[cols]
    if rule == "linear":  # halfway between the first two points
        np.testing.assert_allclose(mid, (w[0] + w[1]) / 2, atol=1e-12)
    else:  # cubic and quintic: the Hermite value differs from the chord unless the ends' slopes agree
        assert not np.allclose(mid, (w[0] + w[1]) / 2, atol=1e-6)
        if rule == "cubic":
            h = 0.3
            want = (w[0] + w[1]) / 2 + h / 8 * (v[0] - v[1])  # cubic Hermite at its middle
            np.testing.assert_allclose(mid, want, atol=1e-12)


def test_state_at_a_tick_is_the_tick(sussman):
    for k in [*range(0, len(sussman), 53), len(sussman) - 1]:
        st = sussman.state_at(sussman.time(k))
        np.testing.assert_array_equal(st.q, sussman.positions[k])
        np.testing.assert_array_equal(st.qd, sussman.velocities[k])
        assert st.step.tick == k and st.step.op_index == sussman.op_index[k]
        assert st.step.waypoint_index == sussman.waypoint_index[k] and st.step.at_waypoint == sussman.at_waypoint[k]
        assert sussman.tick_at(sussman.time(k)) == k and sussman.tick_at(sussman.time(k) + 0.5 / sussman.rate) == k


def test_between_motions_the_robot_holds_and_reparents_count_from_their_time(scene, sussman):
    reps = [e for e in sussman.events if e.kind is EventKind.REPARENT]
    assert [(e.frame, e.new_parent) for e in reps][:2] == [("block_c", "panda_hand_tcp"), ("block_c", "table")]
    for e in reps:
        before, after = sussman.states[e.state_index - 1], sussman.states[e.state_index]
        k = e.tick - 1  # the last tick before the reparent, streamed in the state before it
        assert sussman.state_index[k] == e.state_index - 1
        if e.tick < len(sussman):  # (the last reparent follows the last motion)
            assert sussman.state_index[e.tick] == e.state_index
            assert sussman.state_at(sussman.time(e.tick)).state == after
        assert sussman.state_at(e.time - 1e-6).state == before
        at = sussman.state_at(e.time)
        assert at.state == after and at.state.parent(e.frame) == e.new_parent and at.state_index == e.state_index
        np.testing.assert_array_equal(at.q, sussman.positions[k])  # the robot is where the tick before left it
        # halfway to the next motion's first tick: still held at the end of the previous one
        half = sussman.state_at(e.time + 0.5 / sussman.rate)
        np.testing.assert_allclose(half.q, sussman.positions[k], atol=1e-12)
        assert half.state == after and half.step.tick == min(k + 1, len(sussman) - 1) - (e.tick < len(sussman))
    assert reps[-1].tick == len(sussman) and sussman.state_at(sussman.duration).state == sussman.final_state


def test_the_end_and_outside_the_plan(scene, sussman):
    end = sussman.state_at(sussman.duration)
    np.testing.assert_allclose(end.q, sussman.final_q, atol=1e-12)
    assert end.state == sussman.final_state and end.step.tick == len(sussman) - 1
    for t, k in ((-5.0, 0), (sussman.duration + 100.0, len(sussman) - 1), (float("inf"), len(sussman) - 1)):
        st = sussman.state_at(t)
        assert st.time == min(max(t, 0.0), sussman.duration) and st.step.tick == k
        np.testing.assert_array_equal(st.q, sussman.positions[k])
        assert sussman.tick_at(t) == k
    assert sussman.state_at(-1.0).state == sussman.states[0]
    with pytest.raises(ValueError, match="nan"):
        sussman.state_at(float("nan"))
    empty = build_schedule(scene, planfile.parse_string("a nothing\nr block_c table\n"), rate=250.0)
    st = empty.state_at(3.0)
    assert len(empty) == 0 and empty.tick_at(0.0) == -1 and st.time == 0.0 and st.step.tick == -1
    np.testing.assert_array_equal(st.q, scene.start_q)
    assert st.state == empty.final_state


def test_sample_by_period_and_at_times(sussman):
    sm = sussman.sample(0.1)
    assert sm.times[0] == 0.0 and sm.times[-1] == sussman.duration
    np.testing.assert_allclose(np.diff(sm.times[:-1]), 0.1, atol=1e-12)
    assert len(sm) == int(np.ceil(sussman.duration / 0.1 - 1e-12)) + (0 if sussman.duration % 0.1 == 0 else 1)
    for i in (0, 7, len(sm) - 1):
        st = sussman.state_at(sm.times[i])
        np.testing.assert_array_equal(sm.positions[i], st.q)
        np.testing.assert_array_equal(sm.velocities[i], st.qd)
        assert sm.state_index[i] == st.state_index and sm.op_index[i] == st.step.op_index
    at = sussman.sample([2.0, -1.0, 1e9])
    assert at.times.tolist() == [2.0, 0.0, sussman.duration] and at.positions.shape == (3, len(sussman.joint_names))
    with pytest.raises(ValueError, match="sample period"):
        sussman.sample(0.0)
    with pytest.raises(ValueError, match="sample period"):
        sussman.sample(float("inf"))


def test_step_at_names_the_op_motion_and_waypoint(sussman):
    for i, m in enumerate(sussman.motions):
        t = sussman.time(m.first_tick) + 0.5 * m.duration
        st = sussman.step_at(t)
        assert st.motion == i and st.op_index == m.op_index
        assert st.action == sussman.action_of_op(m.op_index) and st.action
        j = int(np.searchsorted(m.interpolation.times - m.interpolation.times[0], 0.5 * m.duration, side="right")) - 1
        assert st.waypoint_index == j and not st.at_waypoint
        first = sussman.step_at(sussman.time(m.first_tick))
        assert first.motion == i and first.waypoint_index == 0 and first.at_waypoint


# ------------------------------------------------------------------ a recorded run


def _recorded(s: Schedule, base: int = 1_700_000_000_000_000_000) -> Execution:
    """What an executor streaming ``s`` records: its ticks and events, stamped (ns)."""
    times = np.array([base + round(k * 1e9 / s.rate) for k in range(len(s))], dtype=np.int64)
    samples = JointSamples(times, s.joint_names, np.asarray(s.positions))
    status = {EventKind.ACTION_STARTED: ACTION_STARTED, EventKind.ACTION_FINISHED: ACTION_FINISHED}
    events = []
    for e in s.events:
        t = base + round(e.time * 1e9)
        if e.kind is EventKind.REPARENT:
            events.append(Event(t, "reparent", e.op_index, frame=e.frame, new_parent=e.new_parent))
        else:
            events.append(Event(t, "action", e.op_index, text=e.action, status=status[e.kind]))
    return Execution(events, samples, True)


def test_a_recorded_run_is_the_schedule_it_recorded(scene, sussman):
    rec = Schedule.from_execution(scene, _recorded(sussman))
    assert len(rec) == len(sussman) and rec.motions == [] and rec.n_ops == sussman.n_ops
    np.testing.assert_allclose(np.asarray(rec.times), np.asarray(sussman.times), atol=1e-9)
    assert rec.duration == pytest.approx(sussman.duration, abs=1e-9) and rec.rate == pytest.approx(250.0)
    np.testing.assert_array_equal(np.asarray(rec.positions), np.asarray(sussman.positions))
    assert [(e.kind, e.op_index, e.tick, e.frame, e.new_parent) for e in rec.events] == [
        (e.kind, e.op_index, e.tick, e.frame, e.new_parent) for e in sussman.events
    ]
    for a, b in zip(rec.events, sussman.events, strict=True):
        assert a.time == pytest.approx(b.time, abs=1e-9)
        if a.kind is EventKind.REPARENT:  # the frame keeps its world pose, as the executor computed it
            np.testing.assert_allclose(a.pose, b.pose, atol=1e-9)
    for k in range(0, len(sussman), 41):
        assert rec.states[rec.state_index[k]] == sussman.states[sussman.state_index[k]]
        assert rec.action_at_tick(k) == sussman.action_at_tick(k)
        # a recording knows the ops its events named: the latest one before the state
        assert rec.op_index[k] == max(e.op_index for e in sussman.events if e.tick <= k)
        assert rec.tick_at(rec.time(k)) == k and rec.tick_at(rec.time(k) + 1e-4) == k
    # between recorded states the recording holds; reparents count from their time, as in the plan
    k = len(sussman) // 3
    held = rec.state_at(sussman.time(k) + 0.5 / sussman.rate)
    np.testing.assert_array_equal(held.q, sussman.positions[k])
    assert held.step.tick == k and held.step.motion == -1 and not np.any(held.qd)
    for e in (e for e in sussman.events if e.kind is EventKind.REPARENT):
        assert rec.state_at(e.time).state == sussman.state_at(e.time).state
        assert rec.state_at(e.time - 1e-6).state == sussman.state_at(e.time - 1e-6).state


def test_a_recorded_run_in_any_order_with_partial_states_and_a_failure(scene, sussman):
    ex = _recorded(sussman)
    rng = np.random.default_rng(3)
    perm = rng.permutation(len(ex.samples.times))
    names = ("panda_finger_joint1", *[n for n in sussman.joint_names if n.startswith("panda_joint")])
    cols = [sussman.joint_names.index(n) for n in names]
    shuffled = JointSamples(ex.samples.times[perm], names, ex.samples.positions[perm][:, cols])
    last = ex.events[-1]
    failed = Event(last.time_ns, "action", last.op_index, text=last.text, status=ACTION_FAILED)
    rec = Schedule.from_execution(scene, Execution([*reversed(ex.events[:-1]), failed], shuffled, True))
    np.testing.assert_allclose(np.asarray(rec.positions), np.asarray(sussman.positions), atol=1e-12)
    ends = [e for e in rec.events if e.kind is EventKind.ACTION_FINISHED]
    assert ends[-1].failed and not any(e.failed for e in ends[:-1])
    assert rec.action_at_tick(len(rec) - 1) == sussman.action_at_tick(len(sussman) - 1)  # failed after the last state


def test_a_recorded_run_that_does_not_fit_the_scene_is_refused(scene, sussman):
    ex = _recorded(sussman)
    with pytest.raises(ScheduleError, match="no joint states"):
        Schedule.from_execution(scene, Execution(ex.events, None, True))
    with pytest.raises(ScheduleError, match=r"does not have \(.*panda_joint1"):
        Schedule.from_execution(load_scene("ur5_blocks"), ex)
    bad = [Event(ex.events[0].time_ns, "reparent", 4, frame="no_such_frame", new_parent="table"), *ex.events]
    with pytest.raises(ScheduleError, match=r"^op 4: reparent: .*no_such_frame"):
        Schedule.from_execution(scene, Execution(bad, ex.samples, True))
