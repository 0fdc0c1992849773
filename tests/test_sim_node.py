"""System tests of ``tmkit node sim`` over DDS: the controller's topic interface and its
FollowJointTrajectory action in (tolerances, result codes, feedback, preemption, cancel), the
robot's ``joint_states`` out, reparents as kinematic grasps, the simulated world on ``sim/world``."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance
from std_msgs.msg import String
from sysproc import QOS, Ros, expect_line, start_tmkit, stop_proc
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tmkit_msgs.msg import Reparent
from tmkit_planner.scene import load_scene
from tmkit_ros.actions import ActionClient
from tmkit_ros.interfaces import EVENT_QOS, WORLD_QOS
from tmkit_ros.worldmsg import WorldStateMsg, msg_to_world

pytestmark = pytest.mark.system

ARM = [f"panda_joint{i}" for i in range(1, 8)]
RATE = 200.0


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_sim")
    r.worlds = []
    r.node.create_subscription(WorldStateMsg, "/sim/world", r.worlds.append, WORLD_QOS)
    r.traj_pub = r.node.create_publisher(JointTrajectory, "/arm/joint_trajectory", QOS)
    r.reparent_pub = r.node.create_publisher(Reparent, "/tmkit/reparent", EVENT_QOS)
    r.fault_pub = r.node.create_publisher(String, "/sim/fault", 10)
    r.fjt = ActionClient(r.node, FollowJointTrajectory, "/arm/follow_joint_trajectory")
    yield r
    r.close()


@pytest.fixture(scope="module")
def sim(ros):
    p = start_tmkit(
        "node",
        "sim",
        "--ros-args",
        "-p",
        "scene:=panda_blocks",
        "-p",
        "controller:=arm",
        "-p",
        f"rate:={RATE}",
        stderr=subprocess.STDOUT,
    )
    try:
        expect_line(p, "sim ready:", timeout=60, contains=True)
        ros.wait_subscribers("/arm/joint_trajectory")
        yield p
    finally:
        stop_proc(p)


def _send(ros, q_from: np.ndarray, q_to: np.ndarray, seconds: int) -> None:
    m = JointTrajectory()
    m.joint_names = ARM
    for t, q in ((0, q_from), (seconds, q_to)):
        pt = JointTrajectoryPoint()
        pt.positions = [float(x) for x in q]
        pt.velocities = [0.0] * 7
        pt.time_from_start = Duration(sec=t)
        m.points.append(pt)
    ros.traj_pub.publish(m)


def _arm_now(ros) -> np.ndarray:
    _, names, pos = ros.rec.joint_states[-1]
    return np.array([pos[names.index(j)] for j in ARM])


def test_joint_states_come_from_the_sim_with_every_joint_and_rising_stamps(ros, sim):
    ros.clear()
    ros.wait_more_joint_states(50)
    scene = load_scene("panda_blocks")
    stamps = [s for s, _, _ in ros.rec.joint_states[:50]]
    assert (np.diff(stamps) > 0).all()
    assert ros.rec.joint_states[0][1] == scene.joint_names
    assert np.allclose(ros.rec.joint_states[-1][2], scene.start_q, atol=1e-3)
    # one state per controller period, stamped at the simulated instant
    gaps = np.diff(stamps)
    assert np.median(gaps) == pytest.approx(1e9 / RATE, rel=1e-6)


def test_a_trajectory_on_the_controller_topic_moves_the_arm_and_a_grasped_block_goes_along(ros, sim):
    ros.wait_more_joint_states(1)
    q0 = _arm_now(ros)
    ros.worlds.clear()
    ros.wait_for(lambda: len(ros.worlds) > 0, 10, "sim/world")
    w0 = msg_to_world(ros.worlds[-1])
    c0 = np.array(w0.poses[w0.frames.index("block_c")][:3])
    r = Reparent()
    r.frame, r.new_parent = "block_c", "panda_hand_tcp"
    ros.reparent_pub.publish(r)
    goal = q0 + np.array([0.3, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    _send(ros, q0, goal, 1)
    ros.wait_for(lambda: np.abs(_arm_now(ros) - goal).max() < 2e-3, 20, "the arm at the goal")
    ros.worlds.clear()
    ros.wait_for(lambda: len(ros.worlds) > 0, 10, "sim/world")
    w = msg_to_world(ros.worlds[-1])
    assert dict(w.held) == {"block_c": "panda_hand_tcp"}
    c = np.array(w.poses[w.frames.index("block_c")][:3])
    assert np.linalg.norm(c - c0) > 0.05  # carried by the hand, off the tower
    # released over nothing: it falls and lands lower
    r.new_parent = "table"
    ros.reparent_pub.publish(r)
    ros.wait_for(
        lambda: (
            ros.worlds
            and not msg_to_world(ros.worlds[-1]).held
            and msg_to_world(ros.worlds[-1]).poses[w.frames.index("block_c")][2] < c[2] - 0.05
        ),
        20,
        "block_c to fall",
    )


@pytest.mark.parametrize(
    ("cmd", "expected"),
    [
        (["node", "sim", "--ros-args", "-p", "scene:=no_such_scene"], "tmkit sim: error:"),
        (["node", "sim", "--ros-args", "-p", "rate:=300.0"], "not a multiple of rate"),
        (
            ["node", "sim", "--ros-args", "-p", "joint_path_tolerances:=elbow=0.1"],
            "joint_path_tolerances: unknown joint 'elbow'",
        ),
        (["node", "executor", "--ros-args", "-p", "mode:=robot"], "parameter mode: 'robot'"),
        (
            ["node", "executor", "--ros-args", "-p", "mode:=controller", "-p", "joint_path_tolerances:=elbow=0.1"],
            "joint_path_tolerances: unknown joint 'elbow'",
        ),
    ],
)
def test_bad_settings_stop_the_node_at_start_with_the_reason(cmd, expected):
    p = start_tmkit(*cmd)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 2, err
    assert expected in err
    assert "Traceback" not in err


# --------------------------------------------------------------------------- FollowJointTrajectory


def _fjt_goal(q_from, q_to, seconds: float, names=ARM, path=(), goal=(), goal_time: float = 0.0, stamp_ns: int = 0):
    g = FollowJointTrajectory.Goal()
    g.trajectory.joint_names = list(names)
    if stamp_ns:
        g.trajectory.header.stamp.sec, g.trajectory.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    for t, q in ((0.0, q_from), (seconds, q_to)):
        pt = JointTrajectoryPoint()
        pt.positions = [float(x) for x in q]
        pt.velocities = [0.0] * len(names)
        pt.time_from_start = Duration(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
        g.trajectory.points.append(pt)
    g.path_tolerance = [JointTolerance(name=n, position=float(v)) for n, v in path]
    g.goal_tolerance = [JointTolerance(name=n, position=float(v)) for n, v in goal]
    g.goal_time_tolerance = Duration(sec=int(goal_time), nanosec=int(round((goal_time % 1) * 1e9)))
    return g


def _send_fjt(ros, goal, feedback=None):
    assert ros.fjt.wait_for_server(timeout_sec=20)
    fut = ros.fjt.send_goal_async(goal, feedback_callback=feedback)
    ros.wait_for(fut.done, 20, "the goal response")
    h = fut.result()
    assert h.accepted
    return h


def _fjt_result(ros, h, timeout=30.0):
    fut = h.get_result_async()
    ros.wait_for(fut.done, timeout, "the goal result")
    return fut.result()


@pytest.fixture
def faults_cleared(ros, sim):
    yield
    ros.fault_pub.publish(String(data="unlock"))
    ros.wait_more_joint_states(5)


def test_the_action_follows_a_trajectory_with_feedback_and_succeeds_within_its_goal_tolerance(ros, sim):
    ros.wait_more_joint_states(1)
    q0 = _arm_now(ros)
    target = q0 + np.array([0.2, -0.1, 0.0, 0.0, 0.0, 0.0, 0.1])
    feedback = []
    h = _send_fjt(
        ros,
        _fjt_goal(q0, target, 1.0, goal=[(j, 0.002) for j in ARM], goal_time=1.0),
        feedback=lambda m: feedback.append(m.feedback),
    )
    r = _fjt_result(ros, h)
    assert r.status == GoalStatus.STATUS_SUCCEEDED, r.result.error_string
    assert r.result.error_code == FollowJointTrajectory.Result.SUCCESSFUL
    assert np.abs(_arm_now(ros) - target).max() < 0.002
    assert feedback, "no feedback while the goal ran"
    fb = feedback[len(feedback) // 2]
    assert list(fb.joint_names) == ARM
    d, a, e = (np.array(x.positions) for x in (fb.desired, fb.actual, fb.error))
    assert np.allclose(e, d - a) and len(d) == 7
    assert np.abs(d - q0).max() > 0.01  # mid-motion


@pytest.mark.parametrize(
    ("case", "code", "words"),
    [
        ("unknown joint", "INVALID_JOINTS", "unknown joints elbow"),
        ("no points", "INVALID_GOAL", "empty trajectory"),
        ("in the past", "OLD_HEADER_TIMESTAMP", "in the past"),
        ("tolerance of a joint not moved", "INVALID_GOAL", "panda_finger_joint1"),
    ],
)
def test_a_goal_the_controller_cannot_run_aborts_with_its_result_code(ros, sim, case, code, words):
    ros.wait_more_joint_states(1)
    q0 = _arm_now(ros)
    if case == "unknown joint":
        g = _fjt_goal(q0[:2], q0[:2], 1.0, names=["panda_joint1", "elbow"])
    elif case == "no points":
        g = FollowJointTrajectory.Goal()
        g.trajectory.joint_names = ARM
    elif case == "in the past":
        g = _fjt_goal(q0, q0, 1.0, stamp_ns=ros.node.get_clock().now().nanoseconds - 10_000_000_000)
    else:
        g = _fjt_goal(q0, q0, 1.0, path=[("panda_finger_joint1", 0.01)])
    r = _fjt_result(ros, _send_fjt(ros, g))
    assert r.status == GoalStatus.STATUS_ABORTED
    assert r.result.error_code == getattr(FollowJointTrajectory.Result, code)
    assert words in r.result.error_string
    ros.wait_more_joint_states(5)
    assert np.abs(_arm_now(ros) - q0).max() < 1e-3  # nothing moved


def test_a_blocked_joint_outside_its_path_tolerance_aborts_and_the_arm_holds(ros, sim, faults_cleared):
    ros.wait_more_joint_states(1)
    q0 = _arm_now(ros)
    target = q0 + np.array([-0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3])
    ros.fault_pub.publish(String(data="lock panda_joint1"))
    ros.wait_more_joint_states(5)
    r = _fjt_result(ros, _send_fjt(ros, _fjt_goal(q0, target, 1.5, path=[("panda_joint1", 0.01)])))
    assert r.status == GoalStatus.STATUS_ABORTED
    assert r.result.error_code == FollowJointTrajectory.Result.PATH_TOLERANCE_VIOLATED
    assert "panda_joint1" in r.result.error_string
    ros.wait_more_joint_states(100)
    assert abs(_arm_now(ros)[6] - target[6]) > 0.1  # held: joint 7 did not go on to its goal


def test_a_goal_not_reached_within_the_goal_time_aborts(ros, sim, faults_cleared):
    ros.wait_more_joint_states(1)
    q0 = _arm_now(ros)
    target = q0 + np.array([0.0, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    ros.fault_pub.publish(String(data="lock panda_joint2"))
    ros.wait_more_joint_states(5)
    g = _fjt_goal(q0, target, 0.5, path=[(j, -1.0) for j in ARM], goal=[("panda_joint2", 0.001)], goal_time=0.2)
    r = _fjt_result(ros, _send_fjt(ros, g))
    assert r.status == GoalStatus.STATUS_ABORTED
    assert r.result.error_code == FollowJointTrajectory.Result.GOAL_TOLERANCE_VIOLATED
    assert "panda_joint2" in r.result.error_string


def test_a_new_goal_preempts_the_running_one_and_a_cancel_holds_the_arm(ros, sim):
    ros.wait_more_joint_states(1)
    q0 = _arm_now(ros)
    first = _send_fjt(ros, _fjt_goal(q0, q0 + np.array([0.4, 0, 0, 0, 0, 0, 0]), 3.0))
    ros.wait_for(lambda: abs(_arm_now(ros)[0] - q0[0]) > 0.02, 20, "the arm to move")
    q1 = _arm_now(ros)
    target = q1 + np.array([0, -0.3, 0, 0, 0, 0, 0])
    second = _send_fjt(ros, _fjt_goal(q1, target, 3.0))
    r1 = _fjt_result(ros, first)
    assert r1.status == GoalStatus.STATUS_ABORTED
    assert r1.result.error_code == FollowJointTrajectory.Result.INVALID_GOAL and "preempted" in r1.result.error_string
    ros.wait_for(lambda: abs(_arm_now(ros)[1] - q1[1]) > 0.02, 20, "the arm to follow the second goal")
    fut = second.cancel_goal_async()
    ros.wait_for(fut.done, 20, "the cancel response")
    r2 = _fjt_result(ros, second)
    assert r2.status == GoalStatus.STATUS_CANCELED
    ros.wait_more_joint_states(100)
    a, b = _arm_now(ros), None
    ros.wait_more_joint_states(25)
    b = _arm_now(ros)
    assert np.abs(a - b).max() < 1e-3  # at rest
    assert abs(b[1] - target[1]) > 0.05  # short of the second goal: held where the cancel came
