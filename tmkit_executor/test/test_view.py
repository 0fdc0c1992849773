"""Unit tests of the browser view's ROS-free parts: view model, timelines (plan file, bag), camera, CLI errors."""

from __future__ import annotations

import itertools
import math
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from click.testing import CliRunner

from tmkit_cli import main as cli
from tmkit_executor.stream import build_schedule
from tmkit_executor.view.model import Poser, ViewError, ViewModel, ee_paths, violation_bodies
from tmkit_executor.view.timeline import timeline_from_bag, timeline_from_schedule
from tmkit_executor.view.viewer import Camera, project
from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene

PLAN = Path(__file__).resolve().parent / "data" / "sussman_planned.tmp"


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def schedule(scene):
    return build_schedule(scene, planfile.parse_file(PLAN), rate=250.0)


def _world(scene, q, state, name):
    return Checker(scene).frame_pose(name, q, state)


def test_violation_bodies_from_checker_texts(scene):
    bodies = violation_bodies(
        scene, ["collision panda_hand <-> block_b", "panda_joint4 above upper limit -0.0698 (value 0.1)"]
    )
    assert bodies == {"panda_hand", "block_b", "panda_link4"}
    assert violation_bodies(scene, ["something else entirely"]) == frozenset()


def test_joint_states_update_named_joints_and_note_unknown_ones(scene):
    m = ViewModel(scene)
    v0 = m.version
    m.set_joint_positions(["panda_joint2", "not_a_joint"], [0.5, 1.0])
    s = m.snapshot()
    assert s.version > v0 and s.joint_state_count == 1
    expected = scene.start_q.copy()
    expected[scene.joint_index("panda_joint2")] = 0.5
    np.testing.assert_array_equal(s.q, expected)
    assert any("not_a_joint" in n for n in s.notes)
    with pytest.raises(ViewError, match="2 joints but has 1 positions"):
        m.set_joint_positions(["panda_joint1", "panda_joint2"], [0.1])


def test_reparent_keeps_world_pose_then_follows_the_hand(scene):
    m = ViewModel(scene)
    q = scene.start_q.copy()
    before = _world(scene, q, scene.initial_state, "block_c")
    m.reparent("block_c", "panda_hand_tcp")
    s = m.snapshot()
    assert s.state.parent("block_c") == "panda_hand_tcp"
    after = _world(scene, s.q, s.state, "block_c")
    np.testing.assert_allclose(after.homogeneous, before.homogeneous, atol=1e-12)
    # moving the arm moves the held block with the hand
    q2 = q.copy()
    q2[scene.joint_index("panda_joint1")] += 0.4
    m.set_q(q2)
    poser = Poser(scene)
    s2 = m.snapshot()
    moved = poser.object_poses(s2.q, s2.state)["block_c"][0]
    hand = _world(scene, q2, s2.state, "panda_hand_tcp")
    rel = hand.inverse() * _world(scene, q2, s2.state, "block_c")
    np.testing.assert_allclose(
        rel.homogeneous, (_world(scene, q, s.state, "panda_hand_tcp").inverse() * before).homogeneous, atol=1e-9
    )
    assert np.linalg.norm(moved - before.translation) > 0.05
    with pytest.raises(ViewError, match="unknown frame 'nope'"):
        m.reparent("nope", "world")
    with pytest.raises(ViewError, match="7 finite numbers"):
        m.reparent("block_c", "world", [0, 0, 0])


def test_apply_world_sets_parents_and_poses_atomically(scene):
    m = ViewModel(scene)
    pose = (0.3, -0.2, 0.5, 0.0, 0.0, math.sin(0.25), math.cos(0.25))
    m.apply_world({"block_a": "world"}, {"block_a": pose}, joints={"panda_joint1": 0.2}, version=7)
    s = m.snapshot()
    assert s.world_version == 7 and s.state.parent("block_a") == "world"
    assert s.q[scene.joint_index("panda_joint1")] == 0.2
    w = _world(scene, s.q, s.state, "block_a")
    np.testing.assert_allclose(w.translation, pose[:3], atol=1e-12)
    version = m.version
    with pytest.raises(ViewError, match="unknown frame 'ghost'"):
        m.apply_world({"block_b": "world", "ghost": "world"}, {})
    with pytest.raises(ViewError, match="pose of 'block_b'"):
        m.apply_world({}, {"block_b": (0.0, 0.0, float("nan"), 0, 0, 0, 1)})
    assert m.version == version and m.snapshot().state.parent("block_b") == s.state.parent("block_b")


def test_plan_paths_follow_the_end_effector_and_progress_follows_stamps(scene, schedule):
    m = ViewModel(scene)
    m.set_schedule(schedule)
    s = m.snapshot()
    assert len(s.paths) == len(schedule.motions) > 0
    data = pin.Data(scene.model)
    fid = scene.robot_frame_id(scene.end_effector)
    for path, span in zip(s.paths, schedule.motions, strict=True):
        for tick, point in ((span.first_tick, path[0]), (span.last_tick, path[-1])):
            pin.framesForwardKinematics(scene.model, data, schedule.positions[tick])
            np.testing.assert_allclose(point, data.oMf[fid].translation, atol=1e-12)
    # the executor stamps: first action event at base + its schedule time; states at base + k / rate
    base = 1_000_000_000_000
    first = schedule.events[0]
    m.set_action(first.op_index, first.action, started=True, stamp_ns=base + int(first.time * 1e9))
    assert m.snapshot().action == first.action
    k = len(schedule) // 2
    m.set_joint_positions(schedule.joint_names, schedule.positions[k], stamp_ns=base + round(k * 1e9 / schedule.rate))
    assert m.snapshot().progress == pytest.approx(k / schedule.rate / schedule.duration, abs=1e-9)


def test_check_reports_mark_and_clear_bodies(scene):
    m = ViewModel(scene)
    m.set_check(False, ["collision panda_leftfinger <-> table"])
    s = m.snapshot()
    assert not s.check_ok and s.bad_bodies == {"panda_leftfinger", "table"} and s.violations
    m.set_check(True, [])
    assert m.snapshot().bad_bodies == frozenset() and m.snapshot().violations == ()


def test_timeline_of_a_plan_is_the_streamed_schedule(scene, schedule):
    tl = timeline_from_schedule(scene, schedule)
    assert len(tl) == len(schedule) and tl.duration == pytest.approx(schedule.duration)
    m = ViewModel(scene)
    for k in (0, 1, len(schedule) // 3, len(schedule) - 1):
        assert tl.apply(m, k / schedule.rate) == k
        s = m.snapshot()
        np.testing.assert_array_equal(s.q, schedule.positions[k])
        assert s.state == schedule.states[schedule.state_index[k]]
        assert s.action == schedule.action_of_op(int(schedule.op_index[k]))
    assert tl.index_at(-1.0) == 0 and tl.index_at(1e9) == len(schedule) - 1
    empty = build_schedule(scene, planfile.parse_string("a nothing\n"), rate=250.0)
    with pytest.raises(ViewError, match="no motion to play"):
        timeline_from_schedule(scene, empty)


def test_timeline_of_a_long_plan_is_not_materialised(scene):
    import tracemalloc

    from tmkit_planner.planfile import MotionPlan, Plan

    q0 = scene.group_values(scene.start_q)
    w = np.array([q0, q0 + np.full(len(q0), 0.1)])
    hours = build_schedule(scene, Plan([MotionPlan(scene.group, w, times=[0.0, 7200.0])]), rate=250.0)
    assert len(hours) == 1_800_001  # its positions alone would take 130 MB
    tracemalloc.start()
    try:
        tl = timeline_from_schedule(scene, hours)
        m = ViewModel(scene)
        for t in (0.0, 3600.0, 7200.0):
            k = tl.apply(m, t)
            np.testing.assert_array_equal(m.snapshot().q, hours.positions[k])
        assert tl.times[k] == 7200.0 and tl.actions[k] == ""
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 5_000_000, f"a timeline of a long plan took {peak} bytes"


def _write_bag(path, schedule, violation_tick=None):
    """What an executor streaming ``schedule`` publishes, written as a bag (no DDS)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from tmkit_executor.bag import BagWriter, TopicSpec
    from tmkit_executor.stream import EventKind
    from tmkit_msgs.msg import ActionEvent, CheckReport
    from tmkit_msgs.msg import Reparent as ReparentMsg

    bag = BagWriter(path)
    js = bag.add_topic(TopicSpec("/joint_states", "sensor_msgs/msg/JointState"))
    act = bag.add_topic(TopicSpec("/tmkit/action", "tmkit_msgs/msg/ActionEvent"))
    rep = bag.add_topic(TopicSpec("/tmkit/reparent", "tmkit_msgs/msg/Reparent"))
    chk = bag.add_topic(TopicSpec("/tmkit/check", "tmkit_msgs/msg/CheckReport"))
    base = 1_700_000_000_000_000_000

    def stamped(msg, ns):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        return msg

    def emit_events(upto):
        nonlocal ei
        while ei < len(schedule.events) and schedule.events[ei].tick <= upto:
            ev = schedule.events[ei]
            t = base + round(ev.time * 1e9)
            if ev.kind is EventKind.REPARENT:
                m = ReparentMsg(op_index=ev.op_index, frame=ev.frame, new_parent=ev.new_parent)
                bag.write(rep, t, serialize_message(stamped(m, t)))
            else:
                status = ActionEvent.STARTED if ev.kind is EventKind.ACTION_STARTED else ActionEvent.FINISHED
                bag.write(
                    act,
                    t,
                    serialize_message(stamped(ActionEvent(op_index=ev.op_index, action=ev.action, status=status), t)),
                )
            ei += 1

    ei = 0
    n = len(schedule) if violation_tick is None else violation_tick
    for k in range(n):
        emit_events(k)
        t = base + round(k * 1e9 / schedule.rate)
        msg = JointState(name=list(schedule.joint_names), position=schedule.positions[k].tolist())
        bag.write(js, t, serialize_message(stamped(msg, t)))
    if violation_tick is None:
        emit_events(len(schedule))
    else:
        t = base + round(violation_tick * 1e9 / schedule.rate)
        r = CheckReport(
            ok=False, op_index=int(schedule.op_index[violation_tick]), violations=["collision panda_hand <-> table"]
        )
        bag.write(chk, t, serialize_message(stamped(r, t)))
    bag.close()


def test_timeline_of_a_bag_shows_what_the_plan_shows(tmp_path, scene, schedule):
    _write_bag(tmp_path / "bag", schedule)
    tl = timeline_from_bag(scene, tmp_path / "bag")
    assert len(tl) == len(schedule)
    np.testing.assert_allclose(tl.times, np.arange(len(schedule)) / schedule.rate, atol=1e-9)
    np.testing.assert_allclose(tl.positions, schedule.positions, atol=0)
    poser = Poser(scene)
    for k in range(0, len(schedule), 97):  # the objects stand (or ride) where the schedule has them
        got = poser.object_poses(tl.positions[k], tl.states[tl.state_index[k]])
        want = poser.object_poses(schedule.positions[k], schedule.states[schedule.state_index[k]])
        for name in want:
            np.testing.assert_allclose(got[name][0], want[name][0], atol=1e-9)
        assert tl.actions[k] == schedule.action_of_op(int(schedule.op_index[k]))
    assert len(tl.paths) == len(schedule.motions)
    for got, want in zip(tl.paths, ee_paths(scene, schedule), strict=True):
        np.testing.assert_allclose(got[[0, -1]], want[[0, -1]], atol=1e-9)


def test_bag_check_reports_turn_bodies_red_from_their_time(tmp_path, scene, schedule):
    tick = len(schedule) // 2
    _write_bag(tmp_path / "bag", schedule, violation_tick=tick)
    tl = timeline_from_bag(scene, tmp_path / "bag")
    m = ViewModel(scene)
    tl.apply(m, 0.0)
    assert m.snapshot().bad_bodies == frozenset()
    tl.apply(m, tick / schedule.rate)
    assert m.snapshot().bad_bodies == {"panda_hand", "table"}


def test_bag_of_another_robot_is_refused(tmp_path, schedule):
    _write_bag(tmp_path / "bag", schedule)
    with pytest.raises(ViewError, match=r"does not have .*panda_joint1.*--scene"):
        timeline_from_bag(load_scene("ur5_blocks"), tmp_path / "bag")


def test_projection_centers_the_target():
    cam = Camera(np.array([2.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), math.radians(60))
    px = project(np.array([[0.0, 0.0, 1.0], [0.0, 0.5, 1.0], [0.0, 0.0, 1.5]]), cam, 800, 600)
    np.testing.assert_allclose(px[0], [400, 300])
    assert px[1][0] > 400 and px[1][1] == pytest.approx(300)  # +y is to the right seen from +x looking at -x
    assert px[2][1] < 300  # up is up
    # a point at the top edge of the field of view lands on row 0
    top = np.array([[0.0, 0.0, 1.0 + 2.0 * math.tan(math.radians(30))]])
    assert project(top, cam, 800, 600)[0][1] == pytest.approx(0.0, abs=1e-9)


def test_cli_errors_are_located(tmp_path):
    r = CliRunner()
    bad = tmp_path / "bad.tmp"
    bad.write_text("m panda_joint1\np 0.1 0.2\n")
    res = r.invoke(cli, ["view", str(bad), "--scene", "panda_blocks", "--port", "0"])
    assert res.exit_code == 1 and f"{bad}:2:" in res.output
    res = r.invoke(cli, ["view", str(PLAN), "--scene", "no_such_scene"])
    assert res.exit_code == 2 and "no_such_scene" in res.output
    empty_bag = tmp_path / "empty"
    empty_bag.mkdir()
    res = r.invoke(cli, ["view", str(empty_bag)])
    assert res.exit_code == 1 and "error" in res.output


def test_player_plays_to_the_end_and_seeks(scene):
    from tmkit_executor.view.timeline import Player

    q0 = scene.start_q
    names = " ".join(scene.group)
    a = " ".join(repr(float(v)) for v in scene.group_values(q0))
    b = " ".join(repr(float(v) + (0.2 if i == 0 else 0.0)) for i, v in enumerate(scene.group_values(q0)))
    plan = planfile.parse_string(f"a TURN\nm {names}\np {a}\np {b}\n")
    tl = timeline_from_schedule(scene, build_schedule(scene, plan, rate=250.0))
    m = ViewModel(scene)
    seen: list[float] = []
    at_end = threading.Event()

    def on_time(t: float) -> None:
        seen.append(t)
        if t >= tl.duration:
            at_end.set()

    player = Player(tl, m, on_time=on_time)
    try:
        player.seek(1e9)
        assert player.time == tl.duration
        np.testing.assert_array_equal(m.snapshot().q, tl.positions[-1])
        player.seek(0.0)
        player.play()
        assert at_end.wait(60), "the player did not reach the end"
        assert not player.playing
        assert player.time == tl.duration and seen and seen[-1] == tl.duration
        assert m.snapshot().action == "TURN" and m.snapshot().progress == 1.0
        assert all(x <= y for x, y in itertools.pairwise(seen))  # time only moves forward
    finally:
        player.close()
