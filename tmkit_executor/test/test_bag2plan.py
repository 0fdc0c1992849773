"""Unit tests of bag2plan: path simplification, plan rebuilding, and a bag written without DDS."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tmkit_executor import bag as b2p
from tmkit_planner import planfile as pf


def polyline_deviation(points: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """For every point, the smallest max-norm deviation from any segment of the polyline."""
    if len(waypoints) == 1:
        return np.abs(points - waypoints[0]).max(axis=1)
    return np.min([b2p.segment_deviation(points, a, b) for a, b in itertools.pairwise(waypoints)], axis=0)


def test_straight_line_keeps_its_ends():
    pts = np.linspace([0.0, 0.0, 0.0], [1.0, -2.0, 0.5], 1000)
    assert b2p.simplify(pts, 1e-9).tolist() == [0, 999]


def test_corners_are_kept_and_repeats_dropped():
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    pts = [np.repeat(corners[:1], 20, axis=0)]  # a hold at the start
    for a, b in itertools.pairwise(corners):
        pts.append(np.linspace(a, b, 50, endpoint=False))
    pts.append(corners[-1:])
    pts = np.vstack(pts)
    keep = b2p.simplify(pts, 1e-6)
    np.testing.assert_array_equal(pts[keep][[0, -3, -2, -1]] if len(keep) > 4 else pts[keep], corners)
    assert len(keep) == 4


@pytest.mark.parametrize("tol", [1e-4, 1e-3, 1e-2])
def test_every_point_stays_within_tolerance(tol):
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 3000)[:, None]
    pts = np.sin(2 * np.pi * t * rng.uniform(0.5, 2, 7) + rng.uniform(0, 3, 7))
    pts[1000:1100] += rng.normal(0, 3 * tol, size=(100, 7))  # some noise worth keeping
    keep = b2p.simplify(pts, tol)
    assert keep[0] == 0 and keep[-1] == len(pts) - 1 and np.all(np.diff(keep) > 0)
    assert polyline_deviation(pts, pts[keep]).max() <= tol + 1e-12
    assert len(keep) < len(pts)


def test_short_inputs():
    assert b2p.simplify(np.zeros((0, 3))).tolist() == []
    assert b2p.simplify(np.zeros((1, 3))).tolist() == [0]
    assert b2p.simplify(np.zeros((2, 3))).tolist() == [0, 1]


def _samples(segments: list[np.ndarray], names=("j1", "j2", "fixed"), t0=1000):
    q = np.vstack(segments)
    q = np.hstack([q, np.full((len(q), 1), 0.5)])
    return b2p.JointSamples(t0 + np.arange(len(q)) * 10, names, q)


def test_build_plan_orders_ops_and_drops_static_stretches():
    m1 = np.linspace([0.0, 0.0], [1.0, 0.0], 30)
    hold = np.repeat(m1[-1:], 10, axis=0)
    m2 = np.vstack([np.linspace([1.0, 0.0], [1.0, 1.0], 30), np.linspace([1.0, 1.0], [0.0, 1.0], 31)])
    samples = _samples([m1, hold, m2])
    t = samples.times
    events = [
        b2p.Event(int(t[0]) - 5, "action", 0, text="PICK-UP a"),
        b2p.Event(int(t[30]), "reparent", 2, frame="a", new_parent="hand"),  # during the hold
        b2p.Event(int(t[35]), "action", 0, text="PICK-UP a", status=b2p.ACTION_FINISHED),
        b2p.Event(int(t[40]) - 1, "action", 4, text="PUT a"),
        b2p.Event(int(t[-1]) + 5, "action", 4, text="PUT a", status=b2p.ACTION_FINISHED),
    ]
    plan = b2p.build_plan(events, samples, tolerance=1e-6)
    kinds = [type(op).__name__ for op in plan]
    # the last stretch moves j2, then j1 alone: two motions of their own joints
    assert kinds == ["MotionPlan", "Action", "MotionPlan", "Reparent", "Action", "MotionPlan", "MotionPlan"]
    # the start header: every recorded joint at the first state
    assert plan[0].variables == ("j1", "j2", "fixed") and plan[0].waypoints.tolist() == [[0.0, 0.0, 0.5]]
    assert plan.summary().start_header and plan.summary().motion_plans == 3
    assert plan[1] == pf.Action("PICK-UP a") and plan[4] == pf.Action("PUT a")
    assert plan[3] == pf.Reparent("a", "hand")
    assert plan[2].variables == ("j1", "j2")  # "fixed" never moved
    np.testing.assert_allclose(plan[2].waypoints, [[0, 0], [1, 0]])
    assert plan[5].variables == ("j2",) and plan[6].variables == ("j1",)
    np.testing.assert_allclose(plan[5].waypoints, [[0], [1]])
    np.testing.assert_allclose(plan[6].waypoints, [[1], [0]])
    # the kept waypoints carry their recorded times, from the stretch's first state; a stretch
    # runs from the state at its opening event to the state at its closing one
    dt = (t[1] - t[0]) / 1e9
    np.testing.assert_allclose(plan[2].times, [0.0, 30 * dt])
    # (PUT a is stamped 1 ns before state 40: stamps are rounded to ns, so state 40 is at the event)
    np.testing.assert_allclose(plan[5].times, [0.0, (t[69] - t[40]) / 1e9])
    np.testing.assert_allclose(plan[6].times, [0.0, (t[100] - t[69]) / 1e9])
    untimed = b2p.build_plan(events, samples, tolerance=1e-6, timed=False)
    assert untimed == plan.geometry() and untimed.ops[2].times is None
    headless = b2p.build_plan(events, samples, tolerance=1e-6, start_header=False)
    assert headless.ops == plan.ops[1:]


def test_build_plan_with_given_joints_and_unknown_joint():
    samples = _samples([np.linspace([0.0, 0.0], [1.0, 0.0], 10)])
    plan = b2p.build_plan([], samples, joints=["fixed", "j1"], tolerance=1e-6, start_header=False)
    assert plan[0].variables == ("fixed", "j1")
    np.testing.assert_allclose(plan[0].waypoints, [[0.5, 0.0], [0.5, 1.0]])
    with pytest.raises(ValueError, match="nope"):
        b2p.build_plan([], samples, joints=["nope"])


def test_bag_to_plan_from_a_bag_written_without_dds(tmp_path):
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from tmkit_executor.bag import BagWriter, TopicSpec
    from tmkit_msgs.msg import ActionEvent
    from tmkit_msgs.msg import Reparent as ReparentMsg

    bag = BagWriter(tmp_path / "bag")
    js = bag.add_topic(TopicSpec("/joint_states", "sensor_msgs/msg/JointState"))
    act = bag.add_topic(TopicSpec("/tmkit/action", "tmkit_msgs/msg/ActionEvent"))
    rep = bag.add_topic(TopicSpec("/tmkit/reparent", "tmkit_msgs/msg/Reparent"))
    t = 1_700_000_000_000_000_000

    def stamp(msg, ns):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        return msg

    wps = np.array([[0.0, 0.0], [0.3, -0.2], [0.1, 0.4]])
    bag.write(act, t, serialize_message(stamp(ActionEvent(op_index=0, action="GRASP x"), t)))
    k = 0
    for a, b in itertools.pairwise(wps):
        for s in np.linspace(0, 1, 40, endpoint=False):
            k += 1
            q = a + s * (b - a)
            # names in another order than the first message for half of the states
            names, pos = (["a", "b"], q) if k % 2 else (["b", "a"], q[::-1])
            bag.write(
                js, t + k * 1000, serialize_message(stamp(JointState(name=names, position=pos.tolist()), t + k * 1000))
            )
    k += 1
    bag.write(
        js, t + k * 1000, serialize_message(stamp(JointState(name=["a", "b"], position=wps[-1].tolist()), t + k * 1000))
    )
    k += 1
    bag.write(
        rep, t + k * 1000, serialize_message(stamp(ReparentMsg(op_index=2, frame="x", new_parent="hand"), t + k * 1000))
    )
    bag.close()
    plan = b2p.bag_to_plan(tmp_path / "bag")
    assert [type(op).__name__ for op in plan] == ["MotionPlan", "Action", "MotionPlan", "Reparent"]
    assert plan[0].variables == ("a", "b") and plan[0].waypoints.tolist() == [[0.0, 0.0]]
    assert plan[2].variables == ("a", "b")
    np.testing.assert_allclose(plan[2].waypoints, wps, atol=1e-12)


def test_joint_runs_cut_where_the_moving_joints_change_to_a_disjoint_set():
    arm = np.linspace(0.0, 1.0, 5)
    # the arm (columns 0, 1) moves, rests, then the fingers (2, 3: a mimic pair) close
    seg = np.zeros((9, 4))
    seg[:5, 0], seg[:5, 1] = arm, -arm
    seg[5:, 0], seg[5:, 1] = 1.0, -1.0
    seg[:, 2] = seg[:, 3] = 0.04
    seg[6:, 2] = seg[6:, 3] = [0.035, 0.03, 0.025]
    runs = b2p.joint_runs(seg)
    assert [(a, b, c.tolist()) for a, b, c in runs] == [(0, 4, [0, 1]), (4, 8, [2, 3])]
    # overlapping sets (joint 1 rests while joint 0 goes on) stay one motion over every column
    seg2 = np.zeros((5, 2))
    seg2[:, 0] = arm
    seg2[:3, 1] = [0.0, 0.1, 0.2]
    seg2[3:, 1] = 0.2
    assert [(a, b, c.tolist()) for a, b, c in b2p.joint_runs(seg2)] == [(0, 4, [0, 1])]


def test_build_plan_gives_the_arm_and_the_fingers_their_own_motions():
    names = ("j1", "finger")
    t = np.arange(7, dtype=np.int64) * 1_000_000
    pos = np.array([[0.0, 0.04], [0.5, 0.04], [1.0, 0.04], [1.0, 0.035], [1.0, 0.03], [1.0, 0.03], [1.0, 0.03]])
    events = [b2p.Event(int(t[4]) + 1, "reparent", 1, frame="block", new_parent="hand")]
    plan = b2p.build_plan(events, b2p.JointSamples(t, names, pos), start_header=False)
    kinds = [(type(op).__name__, getattr(op, "variables", None)) for op in plan.ops]
    assert kinds == [("MotionPlan", ("j1",)), ("MotionPlan", ("finger",)), ("Reparent", None)]
    arm, fingers = plan.ops[0], plan.ops[1]
    assert arm.waypoints[:, 0].tolist() == [0.0, 1.0] and fingers.waypoints[:, 0].tolist() == [0.04, 0.03]
    assert fingers.times.tolist() == [0.0, 0.002]  # from the arm's last state on, as recorded
