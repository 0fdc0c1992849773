"""System test: the executor node (a separate process) reads a plan's leading
one-waypoint motion as its start header, from plan-file text and from a
TaskMotionPlan: where the robot is, it is a motion of length zero (nothing
jumps to it); elsewhere, the goal is refused naming the joints."""

from __future__ import annotations

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from sysproc import Ros, start_exec_node, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_planner import planfile
from tmkit_planner.planfile import Action, MotionPlan, Plan
from tmkit_planner.planfile.start import with_start_header
from tmkit_planner.scene import load_scene
from tmkit_ros.planmsg import plan_to_msg

pytestmark = pytest.mark.system

JUMP_TOLERANCE = 0.01


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_start_header")
    yield r
    r.close()


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def executor(ros):
    p = start_exec_node(
        "-p",
        "scene:=panda_blocks",
        "-p",
        "rate:=500.0",
        "-p",
        "idle_rate:=20.0",
        "-p",
        f"jump_tolerance:={JUMP_TOLERANCE}",
    )
    try:
        assert ros.client.wait_for_server(timeout_sec=30), stop_proc(p)
        ros.wait_for(lambda: len(ros.rec.joint_states) > 0, 10, "idle joint states")
        yield p
    finally:
        stop_proc(p)


def _current(ros, scene) -> np.ndarray:
    """The robot's configuration now, in the scene's order (idle states, :meth:`Ros.idle_q`)."""
    return ros.idle_q(scene.joint_names)


def _wiggle(scene, q: np.ndarray) -> Plan:
    """An action moving the first group joint by 0.05 rad and back, starting at ``q``."""
    g = scene.group_values(q)
    out = g.copy()
    out[0] += 0.05
    return Plan([Action("WIGGLE"), MotionPlan(scene.group, np.stack([g, out, g]))])


def _goal(text: str = "", plan: Plan | None = None) -> ExecutePlan.Goal:
    g = ExecutePlan.Goal()
    g.plan_file = text
    if plan is not None:
        g.plan = plan_to_msg(plan)
    return g


@pytest.mark.parametrize("form", ["plan_file", "TaskMotionPlan"])
def test_a_header_where_the_robot_is_is_its_start_and_nothing_jumps(ros, executor, scene, form):
    q = _current(ros, scene)
    near = q.copy()
    near[scene.joint_names.index(scene.group[1])] += 0.2 * JUMP_TOLERANCE  # within the tolerance
    plan = with_start_header(_wiggle(scene, q), scene.joint_names, near)
    goal = _goal(text=planfile.dumps(plan)) if form == "plan_file" else _goal(plan=plan)
    ros.clear()
    h = ros.send_goal(goal)
    assert h.accepted
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    assert res.result.success and res.result.ops_executed == len(plan.ops) == 3
    ros.wait_for(lambda: any(a.status == a.FINISHED for a in ros.rec.actions), 10, "the action finished")
    assert [(a.op_index, a.action, a.status) for a in ros.rec.actions] == [(1, "WIGGLE", 0), (1, "WIGGLE", 1)]
    # the header's values were never streamed: the robot stayed where it was until the motion
    streamed = [
        np.array([dict(zip(n, p, strict=True))[j] for j in scene.joint_names]) for _, n, p in ros.rec.joint_states
    ]
    assert streamed and not any(np.array_equal(s, near) for s in streamed)
    assert any(np.allclose(s, q, atol=0, rtol=0) for s in streamed)


@pytest.mark.parametrize("form", ["plan_file", "TaskMotionPlan"])
def test_a_header_elsewhere_is_refused_naming_the_joints(ros, executor, scene, form):
    q = _current(ros, scene)
    far = q.copy()
    j = scene.group[0]
    far[scene.joint_names.index(j)] += 0.5
    plan = with_start_header(_wiggle(scene, far), scene.joint_names, far)
    goal = _goal(text=planfile.dumps(plan)) if form == "plan_file" else _goal(plan=plan)
    ros.clear()
    h = ros.send_goal(goal)
    assert h.accepted
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_ABORTED
    r = res.result
    assert not r.success and r.ops_executed == 0
    assert "start header" in r.message and "does not match where the robot is" in r.message, r.message
    assert f"{j} = " in r.message and scene.group[1] + " = " not in r.message, r.message
    assert r.report.op_index == 0 and not r.report.ok
    assert ros.rec.actions == [] and ros.rec.reparents == []
    # the node keeps serving and the robot has not moved
    assert np.array_equal(_current(ros, scene), q)
