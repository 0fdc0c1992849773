"""System test: the sim is the clock, and a sim slower than real time is not a fault.

The sim runs at a tenth of real time (``real_time_factor:=0.1``): a state every 4 ms of
simulated time comes every 40 ms of wall time.  The executor in controller mode allows
30 ms without a state (``feedback_timeout:=0.03``).  Following the sim's ``/clock``
(``use_sim_time:=true``) that is seven simulated ticks (room for a state delivered a little
after the clock that passed it), and a motion runs to its end; on the wall clock the same
robot looks lost, and the goal aborts with "lost feedback"."""

from __future__ import annotations

import subprocess
import threading
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from rosgraph_msgs.msg import Clock
from sysproc import Ros, expect_line, start_exec_node, start_tmkit, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_planner.scene import load_scene
from tmkit_ros.interfaces import WORLD_QOS
from tmkit_ros.worldmsg import WorldStateMsg

pytestmark = pytest.mark.system

RTF = 0.1


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_sim_time")
    r.clock: list[tuple[int, float]] = []
    lock = threading.Lock()

    def on_clock(m: Clock) -> None:
        with lock:
            r.clock.append((m.clock.sec * 10**9 + m.clock.nanosec, time.monotonic()))

    r.node.create_subscription(Clock, "/clock", on_clock, 10)
    r.worlds = []
    r.node.create_subscription(WorldStateMsg, "/tmkit/world", r.worlds.append, WORLD_QOS)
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
        f"real_time_factor:={RTF}",
        stderr=subprocess.STDOUT,
    )
    try:
        expect_line(p, "sim ready:", timeout=60, contains=True)
        yield p
    finally:
        stop_proc(p)


def _executor(ros, sim_time: bool):
    """An executor in controller mode, once it follows the robot."""
    n = len(ros.worlds)
    p = start_exec_node(
        "-p",
        "scene:=panda_blocks",
        "-p",
        "mode:=controller",
        "-p",
        "controller_interface:=action",
        "-p",
        f"use_sim_time:={'true' if sim_time else 'false'}",
        "-p",
        "feedback_timeout:=0.03",
        "-p",
        "jump_tolerance:=0.001",
        "-p",
        "robot_source:=tmkit_sim",
        "-p",
        "idle_rate:=20.0",
    )
    # once it follows the robot, it publishes the robot's measured configuration as a new world
    # (version 2: the servos hold the arm a little off the scene's start); a reader matched
    # late gets only the newest world, so look for that version, not for a count
    try:
        ros.wait_for(lambda: any(w.version >= 2 for w in ros.worlds[n:]), 60, "the executor to follow the robot")
    except AssertionError:
        stop_proc(p)
        raise
    return p


def _wiggle(ros) -> ExecutePlan.Goal:
    scene = load_scene("panda_blocks")
    ros.wait_for(lambda: len(ros.rec.joint_states) >= 2, 60, "the sim's states")
    _, names, pos = ros.rec.joint_states[-1]
    here = np.array([pos[names.index(j)] for j in scene.group])
    there = here.copy()
    there[0] += 0.15
    text = (
        "m "
        + " ".join(scene.group)
        + "\n"
        + "\n".join("p " + " ".join(repr(float(x)) for x in q) for q in (here, there, here))
    )
    return ExecutePlan.Goal(plan_file=text)


def test_the_sim_publishes_its_time_on_clock_and_stamps_its_states_with_it(ros, sim):
    ros.wait_for(lambda: len(ros.clock) >= 50, 60, "/clock")
    (t0, w0), (t1, w1) = ros.clock[0], ros.clock[-1]
    assert t1 > t0
    # never ahead of its real-time factor (it may be slower on a loaded machine)
    assert (t1 - t0) * 1e-9 <= RTF * (w1 - w0) + 0.05
    clock = {t for t, _ in ros.clock}
    assert any(s in clock for s, _, _ in ros.rec.joint_states[-20:])  # a state stamped with a /clock value


def test_a_slow_sim_is_followed_on_its_clock_and_lost_on_the_wall_clock(ros, sim):
    ex = _executor(ros, sim_time=True)
    try:
        assert ros.client.wait_for_server(timeout_sec=30)
        res = ros.result(ros.send_goal(_wiggle(ros), timeout=30), timeout=240)
        assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    finally:
        stop_proc(ex)
    # the same robot and timeout on the wall clock: 40 ms between states is more than 30 ms
    ex = _executor(ros, sim_time=False)
    try:
        ros.wait_for(lambda: ros.client.server_is_ready(), 30, "the executor")
        res = ros.result(ros.send_goal(_wiggle(ros), timeout=30), timeout=240)
        assert res.status == GoalStatus.STATUS_ABORTED
        # refused before anything was sent ("no joint_states from the robot within feedback_timeout")
        # or stopped on the way ("lost feedback"): a lost robot either way
        assert "feedback_timeout" in res.result.message, res.result.message
    finally:
        stop_proc(ex)
