"""Controller mode over DDS: the real sim node (``tmkit node sim``) and the real executor node
(``mode:=controller``, the controller's topic interface), with faults injected into the robot mid-goal."""

from __future__ import annotations

import signal
import subprocess

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from std_msgs.msg import String
from sysproc import Ros, expect_line, start_exec_node, start_tmkit, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_planner.scene import load_scene
from tmkit_ros.actions import ActionClient
from tmkit_ros.interfaces import WORLD_QOS
from tmkit_ros.worldmsg import WorldStateMsg

pytestmark = pytest.mark.system

SCENE = load_scene("panda_blocks")
ARM = list(SCENE.group)
READY = SCENE.start_q[: len(ARM)]
FEEDBACK_TIMEOUT = 0.3


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_controller")
    r.worlds = []
    r.node.create_subscription(WorldStateMsg, "/tmkit/world", r.worlds.append, WORLD_QOS)
    r.fault = r.node.create_publisher(String, "/sim/fault", 10)
    yield r
    r.close()


@pytest.fixture(scope="module")
def sim(ros):
    p = start_tmkit("node", "sim", "--ros-args", "-p", "scene:=panda_blocks", stderr=subprocess.STDOUT)
    try:
        expect_line(p, "sim ready:", timeout=60, contains=True)
        yield p
    finally:
        stop_proc(p)


def _executor(ros, *extra: str):
    return start_exec_node(
        "-p",
        "scene:=panda_blocks",
        "-p",
        "mode:=controller",
        "-p",
        f"feedback_timeout:={FEEDBACK_TIMEOUT}",
        "-p",
        "idle_rate:=20.0",
        "-p",
        "jump_tolerance:=0.001",
        "-p",
        "robot_source:=tmkit_sim",
        "-p",
        "controller_interface:=topic",  # the topic interface (tests/test_controller_action.py: the actions)
        *extra,
    )


@pytest.fixture(scope="module")
def executor(ros, sim):
    p = _executor(ros)
    assert ros.client.wait_for_server(timeout_sec=30), stop_proc(p)
    ros.wait_subscribers("/joint_trajectory_controller/joint_trajectory")
    yield p
    stop_proc(p)
    assert p.returncode != -signal.SIGKILL, "the executor did not end on SIGTERM within 10 s"
    # a cleanly ended executor leaves the DDS graph as it ends, not when its lease (20 s) runs out
    ros.wait_for(lambda: not ros.client.server_is_ready(), 10, "the executor to be gone")


@pytest.fixture
def robot(ros, sim, executor):
    """The arm idle and followed by the executor; faults cleared afterwards."""
    ros.wait_more_joint_states(5)
    yield
    for f in ("unmute", "unlock"):
        ros.fault.publish(String(data=f))
    ros.wait_more_joint_states(5)


def _q(ros) -> np.ndarray:
    _, names, pos = ros.rec.joint_states[-1]
    return np.array([pos[names.index(j)] for j in ARM])


def _goal_to(ros, target: np.ndarray, here: np.ndarray | None = None) -> ExecutePlan.Goal:
    """A plan from ``here`` (default: where the arm is now; the executor follows the idle arm) to ``target``."""
    here = _q(ros) if here is None else here
    g = ExecutePlan.Goal()
    g.plan_file = (
        "m " + " ".join(ARM) + "\n" + "\n".join("p " + " ".join(repr(float(x)) for x in q) for q in (here, target))
    )
    return g


def _wait_moving(ros, h, start: np.ndarray) -> None:
    """Wait until the arm has moved 0.03 rad from ``start``; fails with the result if the goal ends first."""
    res = h.get_result_async()
    ros.wait_for(lambda: res.done() or np.abs(_q(ros) - start).max() > 0.03, 60, "the arm to move")
    assert not res.done(), f"the goal ended before the arm moved: {res.result().result.message}"


def _rests_short_of(ros, target: np.ndarray) -> np.ndarray:
    """Wait until the arm is at rest (no joint moves 1e-4 rad over 25 states); it must rest
    away from ``target`` (it was held, not left to finish).  Returns where it rests."""

    def at_rest() -> bool:
        js = ros.rec.joint_states
        if len(js) < 25:
            return False
        a, b = (np.array(js[i][2][: len(ARM)]) for i in (-25, -1))
        return np.abs(a - b).max() < 1e-4

    ros.wait_for(at_rest, 20, "the arm to rest")
    here = _q(ros)
    assert np.abs(here - target).max() > 0.05
    return here


def test_states_of_another_publisher_are_not_the_robots(ros, robot):
    """A stray /joint_states publisher (here a node of the test's, claiming the arm is 0.5 rad
    away) beside the sim: the executor follows only robot_source, so the goal runs as if
    the stray were not there."""
    from sensor_msgs.msg import JointState

    here = _q(ros)
    stray = JointState(name=list(SCENE.joint_names), position=[*(READY + 0.5).tolist(), 0.04, 0.04])
    with ros.side_publisher(JointState, "/joint_states", period=0.02, msg=stray):
        ros.wait_for(lambda: any(p[0] == stray.position[0] for _, _, p in ros.rec.joint_states[-20:]), 20, "a stray")
        target = READY + np.array([0.2, -0.2, 0, 0, 0, 0, 0])
        r = ros.result(ros.send_goal(_goal_to(ros, target, here=here)), 60)
        assert r.status == GoalStatus.STATUS_SUCCEEDED, r.result.message
        ros.wait_more_joint_states(5)
        sim_states = [pos for _, names, pos in ros.rec.joint_states[-50:] if pos[0] != stray.position[0]]
        assert np.abs(np.array(sim_states[-1][: len(ARM)]) - target).max() < 5e-3  # the arm got there
    # back to the arm's own states only
    ros.wait_more_joint_states(5)


def test_the_sim_stops_publishing_mid_goal_and_the_executor_aborts_saying_so(ros, robot):
    start = _q(ros)
    h = ros.send_goal(_goal_to(ros, READY + np.array([0.4, -0.3, 0, 0, 0, 0, 0])))
    assert h.accepted
    _wait_moving(ros, h, start)
    ros.fault.publish(String(data="mute"))
    r = ros.result(h, 60)
    assert r.status == GoalStatus.STATUS_ABORTED
    assert "lost feedback" in r.result.message and f"{FEEDBACK_TIMEOUT:g} s" in r.result.message
    assert not r.result.success


def test_a_blocked_joint_is_a_tracking_violation_the_arm_is_held_and_the_goal_aborts(ros, robot):
    start = _q(ros)
    target = READY + np.array([-0.4, -0.3, 0, 0, 0, 0, 0.3])
    h = ros.send_goal(_goal_to(ros, target))
    assert h.accepted
    _wait_moving(ros, h, start)
    ros.fault.publish(String(data="lock panda_joint1"))
    r = ros.result(h, 60)
    assert r.status == GoalStatus.STATUS_ABORTED
    assert "path tolerance violated" in r.result.message and "panda_joint1" in r.result.message
    _rests_short_of(ros, target)  # held: the other joints stopped too


def test_no_subscriber_on_the_controller_topic_refuses_before_anything_is_sent(ros, robot):
    # a second executor in /solo: nothing serves /solo/joint_trajectory_controller/joint_trajectory
    p = _executor(ros, "-r", "__ns:=/solo")
    # destroyed with the node when the module ends: destroying it while the node spins races with
    # the spinning thread's wait (it dies of an invalid action client, and every later test with it)
    client = ActionClient(ros.node, ExecutePlan, "/solo/tmkit/execute_plan")
    try:
        assert client.wait_for_server(timeout_sec=30), stop_proc(p)
        start = _q(ros)
        # (that executor sees no joint_states in /solo: it thinks the arm is at the scene's start)
        fut = client.send_goal_async(_goal_to(ros, READY + np.array([0.2, -0.2, 0, 0, 0, 0, 0]), here=READY))
        ros.wait_for(fut.done, 20, "goal response")
        r = ros.result(fut.result(), 60)
        assert r.status == GoalStatus.STATUS_ABORTED and not r.result.success
        assert "no subscriber on /solo/joint_trajectory_controller/joint_trajectory" in r.result.message
        assert "nothing was sent" in r.result.message
        ros.wait_more_joint_states(25)
        assert np.abs(_q(ros) - start).max() < 1e-3  # the arm never moved
    finally:
        stop_proc(p)


def test_a_cancel_mid_motion_holds_the_arm_and_the_world_says_where_it_stopped(ros, robot):
    start = _q(ros)
    target = READY + np.array([0.3, -0.3, 0, 0, 0, 0, -0.3])
    h = ros.send_goal(_goal_to(ros, target))
    assert h.accepted
    _wait_moving(ros, h, start)
    n_worlds = len(ros.worlds)
    fut = h.cancel_goal_async()
    ros.wait_for(fut.done, 20, "the cancel response")
    r = ros.result(h, 60)
    assert r.status == GoalStatus.STATUS_CANCELED
    here = _rests_short_of(ros, target)  # held
    ros.wait_for(lambda: len(ros.worlds) > n_worlds, 20, "the world after the cancel")
    world = [w for w in ros.worlds if w.version == r.result.world_version][-1]
    stopped = np.array(world.robot.position[: len(ARM)])
    assert np.abs(stopped - here).max() < 2e-3  # the world is where the arm stopped
    assert (
        np.abs(stopped - start).max() > 0.01
    )  # which is not where it started (the hold is at the last state the executor measured)
