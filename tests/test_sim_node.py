"""System tests of ``tmkit node sim`` over DDS: the controller's topic interface in, the robot's
``joint_states`` out, reparents as kinematic grasps, the simulated world on ``sim/world``."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from sysproc import QOS, Ros, expect_line, start_tmkit, stop_proc
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tmkit_msgs.msg import Reparent
from tmkit_planner.scene import load_scene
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
            ["node", "executor", "--ros-args", "-p", "mode:=controller", "-p", "controller_interface:=action"],
            "'action' needs control_msgs, which is not installed",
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
