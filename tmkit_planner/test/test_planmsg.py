"""Plan <-> TaskMotionPlan and MotionPlan <-> JointTrajectory conversions."""

import numpy as np
import pytest
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tmkit_msgs.msg import PlanOp, TaskMotionPlan
from tmkit_planner import planfile as pf
from tmkit_ros import planmsg


def _plan():
    return pf.Plan(
        [
            pf.Action("PICK-UP block_a"),
            pf.MotionPlan(("j1", "j2"), [[0.1, 0.2], [1 / 3, -2e-9], [5e-324, -0.0]]),
            pf.Reparent("block_a", "hand"),
            pf.Action("NOOP"),
        ]
    )


def test_plan_message_round_trip_is_lossless():
    plan = _plan()
    msg = planmsg.plan_to_msg(plan)
    assert [op.type for op in msg.ops] == [PlanOp.ACTION, PlanOp.MOTION_PLAN, PlanOp.REPARENT, PlanOp.ACTION]
    assert msg.ops[1].motion.joint_names == ["j1", "j2"]
    assert list(msg.ops[1].motion.points[1].positions) == [1 / 3, -2e-9]
    assert (msg.ops[2].frame, msg.ops[2].new_parent) == ("block_a", "hand")
    assert msg.header.frame_id == "world"
    back = planmsg.msg_to_plan(msg)
    assert back == plan
    assert pf.dumps(back) == pf.dumps(plan)


def test_timed_trajectory():
    mp = pf.MotionPlan(
        ("a",), [[0.0], [1.0]], times=[0.0, 1.25], velocities=np.zeros((2, 1)), accelerations=np.ones((2, 1))
    )
    traj = planmsg.motion_to_trajectory(mp)
    assert planmsg.trajectory_times(traj).tolist() == [0.0, 1.25]
    assert (traj.points[1].time_from_start.sec, traj.points[1].time_from_start.nanosec) == (1, 250_000_000)
    assert list(traj.points[0].accelerations) == [1.0]
    assert planmsg.trajectory_to_motion(traj) == mp  # timing kept
    assert planmsg.trajectory_to_motion(traj).geometry() == pf.MotionPlan(("a",), [[0.0], [1.0]])
    with pytest.raises(ValueError, match="2 waypoints"):
        planmsg.motion_to_trajectory(mp, times=[0.0])
    with pytest.raises(ValueError, match="shape"):
        planmsg.motion_to_trajectory(mp, velocities=np.zeros((3, 1)))
    with pytest.raises(ValueError, match="need times"):
        pf.MotionPlan(("a",), [[0.0], [1.0]], velocities=np.zeros((2, 1)))
    with pytest.raises(ValueError, match="non-negative"):
        planmsg.seconds_to_duration(-1.0)


def test_timed_plan_message_round_trip_is_lossless():
    from tmkit_planner.trajectory.limits import Limits
    from tmkit_planner.trajectory.timing import densify, time_motion

    geo = pf.MotionPlan(("j1", "j2"), densify(np.array([[0.0, 0.0], [1 / 3, 0.2], [0.5, -0.7]]), 0.05))
    timed = time_motion(geo, Limits.from_velocity([1.0, 2.0]))
    plan = pf.Plan([pf.Action("MOVE"), timed, pf.Reparent("x", "y")])
    msg = planmsg.plan_to_msg(plan)
    back = planmsg.msg_to_plan(msg)
    assert back == plan  # times, velocities, accelerations: all equal
    again = planmsg.plan_to_msg(back)
    for p, q in zip(msg.ops[1].motion.points, again.ops[1].motion.points, strict=True):
        assert p == q
    # the plan file holds the same waypoints (no resampling)
    assert pf.parse_string(pf.dumps(plan)) == plan.geometry()
    assert len(msg.ops[1].motion.points) == len(geo)


def _traj(names, rows):
    tr = JointTrajectory(joint_names=names)
    pts = []
    for t, pos, vel in rows:
        p = JointTrajectoryPoint(positions=pos, velocities=vel)
        p.time_from_start = planmsg.seconds_to_duration(t)
        pts.append(p)
    tr.points = pts
    return tr


def test_bad_timing_in_messages_is_named():
    with pytest.raises(ValueError, match=r"point 1: time_from_start .* not after point 0"):
        planmsg.trajectory_to_motion(_traj(["a"], [(0.5, [0.0], []), (0.5, [1.0], [])]))
    with pytest.raises(ValueError, match="point 1: velocity of a is not finite"):
        planmsg.trajectory_to_motion(_traj(["a"], [(0.0, [0.0], [0.0]), (0.5, [1.0], [float("nan")])]))
    with pytest.raises(ValueError, match="point 0: position of b is not finite"):
        planmsg.trajectory_to_motion(_traj(["a", "b"], [(0.0, [0.0, float("inf")], [])]))
    with pytest.raises(ValueError, match="point 1 has 0 velocities"):
        planmsg.trajectory_to_motion(_traj(["a"], [(0.0, [0.0], [0.0]), (0.5, [1.0], [])]))


def test_bad_messages_name_the_op():
    msg = TaskMotionPlan()
    bad = PlanOp(type=7)
    msg.ops = [PlanOp(type=PlanOp.ACTION, action="ok"), bad]
    with pytest.raises(ValueError, match="op 1: unknown op type 7"):
        planmsg.msg_to_plan(msg)
    empty = PlanOp(type=PlanOp.MOTION_PLAN, motion=JointTrajectory(joint_names=["a"]))
    msg.ops = [empty]
    with pytest.raises(ValueError, match=r"op 0: .*no points"):
        planmsg.msg_to_plan(msg)
    ragged = JointTrajectory(joint_names=["a", "b"], points=[JointTrajectoryPoint(positions=[1.0])])
    msg.ops = [PlanOp(type=PlanOp.MOTION_PLAN, motion=ragged)]
    with pytest.raises(ValueError, match="1 positions for 2 joint names"):
        planmsg.msg_to_plan(msg)
    msg.ops = [PlanOp(type=PlanOp.REPARENT, frame="a b", new_parent="c")]
    with pytest.raises(ValueError, match=r"op 0: .*blanks"):
        planmsg.msg_to_plan(msg)


def test_plain_arrays_round_trip_through_the_one_trajectory_builder_and_reader():
    pos = np.array([[0.0, 1 / 3], [0.5, -2e-9], [1.0, 5e-324]])
    vel = np.array([[0.0, 0.0], [0.25, -0.1], [0.0, 0.0]])
    acc = np.array([[1.0, 0.0], [0.0, 0.5], [-1.0, 0.0]])
    msg = planmsg.trajectory_msg(["a", "b"], pos, [0.0, 0.5, 1.25], vel, acc, start_ns=3_000_000_007, frame_id="w")
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 7, "w")
    back = planmsg.trajectory_arrays(msg)
    assert back.joint_names == ("a", "b") and back.stamp_ns == 3_000_000_007
    assert back.times.tolist() == [0.0, 0.5, 1.25]
    assert np.array_equal(back.positions, pos) and np.array_equal(back.velocities, vel)
    assert np.array_equal(back.accelerations, acc)
    # positions only, no times, no stamp: an untimed motion, "start on arrival"
    bare = planmsg.trajectory_arrays(planmsg.trajectory_msg(["a"], [[0.1], [0.2]]))
    assert bare.times.tolist() == [0.0, 0.0] and bare.velocities is None and bare.accelerations is None
    assert bare.stamp_ns == 0
    # the motion builder is the same builder: a motion's message reads back as its arrays
    mp = pf.MotionPlan(("a", "b"), pos, times=[0.0, 0.5, 1.25], velocities=vel, accelerations=acc)
    again = planmsg.trajectory_arrays(planmsg.motion_to_trajectory(mp))
    assert np.array_equal(again.positions, pos) and again.times.tolist() == [0.0, 0.5, 1.25]
    # an empty trajectory reads as no points (the controller decides what that means)
    empty = planmsg.trajectory_arrays(JointTrajectory(joint_names=["a", "b"]))
    assert empty.positions.shape == (0, 2) and empty.times.shape == (0,) and empty.velocities is None


def test_the_trajectory_builder_and_reader_name_bad_input():
    with pytest.raises(ValueError, match=r"positions must have shape \(n, 2\)"):
        planmsg.trajectory_msg(["a", "b"], [[0.0], [1.0]])
    with pytest.raises(ValueError, match="1 times for 2 points"):
        planmsg.trajectory_msg(["a"], [[0.0], [1.0]], [0.0])
    with pytest.raises(ValueError, match="velocities must have shape"):
        planmsg.trajectory_msg(["a"], [[0.0], [1.0]], [0.0, 1.0], np.zeros((3, 1)))
    with pytest.raises(ValueError, match="non-negative"):
        planmsg.trajectory_msg(["a"], [[0.0]], [-0.5])
    with pytest.raises(ValueError, match="1 positions for 2 joint names"):
        ragged = JointTrajectory(joint_names=["a", "b"], points=[JointTrajectoryPoint(positions=[1.0])])
        planmsg.trajectory_arrays(ragged)
    partial = _traj(["a"], [(0.0, [0.0], [0.0]), (0.5, [1.0], [])])
    with pytest.raises(ValueError, match="point 1 has 0 velocities"):
        planmsg.trajectory_arrays(partial)
    assert planmsg.trajectory_arrays(partial, drop_partial=True).velocities is None  # a controller's reading
    wide = _traj(["a"], [(0.0, [0.0], [0.0, 1.0])])
    with pytest.raises(ValueError, match="point 0 has 2 velocities"):
        planmsg.trajectory_arrays(wide, drop_partial=True)
