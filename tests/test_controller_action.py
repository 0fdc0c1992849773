"""Controller mode through the actions real drivers offer, over DDS: the executor node
(``mode:=controller``, ``controller_interface:=action``) drives the sim node's
``FollowJointTrajectory`` action and, as the scene says its gripper has a controller of its
own (``robot.gripper_controller``), the gripper's ``GripperCommand`` action.

The sim's controller checks panda_joint1's path within 0.02 rad (``joint_path_tolerances``);
the executor allows panda_joint1 0.5 rad, the other joints 0.05: a blocked panda_joint1 is
the controller's abort, a blocked panda_joint4 the executor's own tolerance violation."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml
from action_msgs.msg import GoalStatus
from std_msgs.msg import String
from sysproc import Ros, expect_line, start_exec_node, start_tmkit, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_planner.scene import load_scene
from tmkit_ros.interfaces import WORLD_QOS
from tmkit_ros.worldmsg import WorldStateMsg

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[1]
PLAN = (ROOT / "tmkit_planner" / "test" / "data" / "panda_unstack_c.tmp").read_text()
GRIPPER_ACTION = "hand/gripper_cmd"
FEEDBACK_TIMEOUT = 0.3


def _with_fingers(plan: str, closed: float = 0.0253) -> str:
    """The plan with the fingers closing on block_c before its grasp and opening before its release."""
    plan = plan.replace(
        "r block_c panda_hand_tcp", f"m panda_finger_joint1\np 0.04\np {closed}\nr block_c panda_hand_tcp"
    )
    return plan.replace("r block_c table", f"m panda_finger_joint1\np {closed}\np 0.04\nr block_c table")


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory) -> Path:
    d = yaml.safe_load((ROOT / "tmkit_planner" / "tmkit_planner" / "scenes" / "panda_blocks.yaml").read_text())
    d["name"] = "panda_blocks_hand"
    d["robot"]["gripper_controller"] = {"action": GRIPPER_ACTION, "max_effort": 40.0}
    path = tmp_path_factory.mktemp("scene") / "panda_blocks_hand.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


@pytest.fixture(scope="module")
def scene(scene_file):
    return load_scene(str(scene_file))


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_controller_action")
    r.worlds = []
    r.node.create_subscription(WorldStateMsg, "/tmkit/world", r.worlds.append, WORLD_QOS)
    r.fault = r.node.create_publisher(String, "/sim/fault", 10)
    yield r
    r.close()


@pytest.fixture(scope="module")
def sim(ros, scene_file):
    p = start_tmkit(
        "node",
        "sim",
        "--ros-args",
        "-p",
        f"scene:={scene_file}",
        "-p",
        "joint_path_tolerances:=panda_joint1=0.02",
        stderr=subprocess.STDOUT,
    )
    try:
        line = expect_line(p, "sim ready:", timeout=60, contains=True)
        assert "/joint_trajectory_controller/follow_joint_trajectory" in line and f"/{GRIPPER_ACTION}" in line
        yield p
    finally:
        stop_proc(p)


@pytest.fixture(scope="module")
def executor(ros, sim, scene_file):
    p = start_exec_node(
        "-p",
        f"scene:={scene_file}",
        "-p",
        "mode:=controller",
        "-p",
        "controller_interface:=action",
        "-p",
        "joint_path_tolerances:=panda_joint1=0.5",
        "-p",
        f"feedback_timeout:={FEEDBACK_TIMEOUT}",
        "-p",
        "idle_rate:=20.0",
        "-p",
        "jump_tolerance:=0.001",
        "-p",
        "robot_source:=tmkit_sim",
    )
    assert ros.client.wait_for_server(timeout_sec=30), stop_proc(p)
    yield p
    stop_proc(p)


@pytest.fixture
def robot(ros, sim, executor):
    ros.wait_more_joint_states(5)
    yield
    for f in ("unmute", "unlock"):
        ros.fault.publish(String(data=f))
    ros.wait_more_joint_states(5)


def _q(ros, scene, joints=None) -> np.ndarray:
    _, names, pos = ros.rec.joint_states[-1]
    return np.array([pos[names.index(j)] for j in (joints or scene.group)])


def _goal(text: str) -> ExecutePlan.Goal:
    g = ExecutePlan.Goal()
    g.plan_file = text
    return g


def _move(arm, here: np.ndarray, target: np.ndarray) -> str:
    return "m " + " ".join(arm) + "\n" + "\n".join("p " + " ".join(repr(float(x)) for x in q) for q in (here, target))


def _run_to(ros, scene, target: np.ndarray) -> None:
    here = _q(ros, scene)
    if np.abs(here - target).max() > 1e-3:
        r = ros.result(ros.send_goal(_goal(_move(scene.group, here, target))), 60)
        assert r.status == GoalStatus.STATUS_SUCCEEDED, r.result.message


def _wait_moving(ros, scene, h, start: np.ndarray) -> None:
    res = h.get_result_async()
    ros.wait_for(lambda: res.done() or np.abs(_q(ros, scene) - start).max() > 0.03, 60, "the arm to move")
    assert not res.done(), f"the goal ended before the arm moved: {res.result().result.message}"


def _at_rest_short_of(ros, scene, target: np.ndarray) -> np.ndarray:
    def at_rest() -> bool:
        js = ros.rec.joint_states
        if len(js) < 25:
            return False
        a, b = (np.array(js[i][2][: len(scene.group)]) for i in (-25, -1))
        return np.abs(a - b).max() < 1e-4

    ros.wait_for(at_rest, 20, "the arm to rest")
    here = _q(ros, scene)
    assert np.abs(here - target).max() > 0.05
    return here


def test_a_whole_plan_runs_through_the_trajectory_and_gripper_actions(ros, scene, robot):
    ready = scene.start_q[: len(scene.group)]
    _run_to(ros, scene, ready)
    ros.clear()
    r = ros.result(ros.send_goal(_goal(_with_fingers(PLAN))), 120)
    assert r.status == GoalStatus.STATUS_SUCCEEDED, r.result.message
    assert r.result.success
    fingers = [pos[names.index("panda_finger_joint1")] for _, names, pos in ros.rec.joint_states]
    assert min(fingers) == pytest.approx(0.0253, abs=2e-3)  # the gripper closed on block_c ...
    assert fingers[-1] == pytest.approx(0.04, abs=2e-3)  # ... and opened again
    assert [(m.frame, m.new_parent) for m in ros.rec.reparents] == [
        ("block_c", "panda_hand_tcp"),
        ("block_c", "table"),
    ]


def test_a_cancel_mid_motion_holds_the_arm(ros, scene, robot):
    start = _q(ros, scene)
    target = start + np.array([0.3, -0.3, 0, 0, 0, 0, -0.3])
    h = ros.send_goal(_goal(_move(scene.group, start, target)))
    assert h.accepted
    _wait_moving(ros, scene, h, start)
    fut = h.cancel_goal_async()
    ros.wait_for(fut.done, 20, "the cancel response")
    r = ros.result(h, 60)
    assert r.status == GoalStatus.STATUS_CANCELED
    _at_rest_short_of(ros, scene, target)  # held, not left to finish


def test_the_controllers_abort_ends_the_goal_with_its_result_code(ros, scene, robot):
    start = _q(ros, scene)
    target = start + np.array([-0.4, -0.3, 0, 0, 0, 0, 0.3])
    h = ros.send_goal(_goal(_move(scene.group, start, target)))
    assert h.accepted
    _wait_moving(ros, scene, h, start)
    ros.fault.publish(String(data="lock panda_joint1"))
    r = ros.result(h, 60)
    assert r.status == GoalStatus.STATUS_ABORTED and not r.result.success
    msg = r.result.message
    assert "/joint_trajectory_controller/follow_joint_trajectory) aborted the motion" in msg, msg
    assert "PATH_TOLERANCE_VIOLATED" in msg and "panda_joint1" in msg, msg
    _at_rest_short_of(ros, scene, target)


def test_a_tolerance_violation_seen_by_the_executor_holds_the_arm(ros, scene, robot):
    start = _q(ros, scene)
    target = start + np.array([0.3, -0.2, 0, -0.4, 0, 0, 0])
    h = ros.send_goal(_goal(_move(scene.group, start, target)))
    assert h.accepted
    _wait_moving(ros, scene, h, start)
    ros.fault.publish(String(data="lock panda_joint4"))
    r = ros.result(h, 60)
    assert r.status == GoalStatus.STATUS_ABORTED
    msg = r.result.message
    assert "path tolerance violated" in msg and "panda_joint4" in msg and "controller" not in msg, msg
    _at_rest_short_of(ros, scene, target)


def test_a_gripper_that_cannot_close_stalls_and_the_goal_tolerance_says_so(ros, scene, robot):
    ros.fault.publish(String(data="lock panda_finger_joint1"))
    f0 = float(_q(ros, scene, ["panda_finger_joint1"])[0])
    ros.wait_more_joint_states(5)
    r = ros.result(ros.send_goal(_goal(f"m panda_finger_joint1\np {f0!r}\np 0.03\n")), 60)
    assert r.status == GoalStatus.STATUS_ABORTED
    msg = r.result.message
    assert "goal tolerance not reached" in msg and GRIPPER_ACTION in msg and "stalled true" in msg, msg
    assert abs(float(_q(ros, scene, ["panda_finger_joint1"])[0]) - f0) < 1e-3  # the finger did not move
