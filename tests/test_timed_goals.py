"""System tests of timed goals over DDS: the executor refuses unsafe trajectories before
streaming anything (naming joint, point and limit) and keeps serving, and a dense plan
streams as one smooth motion, the same motion the controller rule gives between its points."""

from __future__ import annotations

import math
import subprocess
import threading

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from sensor_msgs.msg import JointState
from sysproc import QOS, Ros, ns, start_exec_node, stop_proc
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.msg import PlanOp, TaskMotionPlan
from tmkit_planner import planfile
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import load_scene
from tmkit_planner.trajectory.limits import joint_limits
from tmkit_planner.trajectory.timing import time_motion
from tmkit_ros import planmsg

pytestmark = pytest.mark.system

RATE = 250.0
J1 = "panda_joint1"


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_timed_goals")
    r.velocities = []  # (stamp, velocities) of every JointState
    lock = threading.Lock()

    def on_js(m: JointState) -> None:
        with lock:
            r.velocities.append((ns(m.header.stamp), tuple(m.velocity)))

    r.node.create_subscription(JointState, "/joint_states", on_js, QOS)
    yield r
    r.close()


@pytest.fixture(scope="module")
def executor(ros):
    p: subprocess.Popen = start_exec_node("-p", "scene:=panda_blocks", "-p", f"rate:={RATE}", "-p", "idle_rate:=20.0")
    try:
        assert ros.client.wait_for_server(timeout_sec=30), stop_proc(p)
        ros.wait_for(lambda: len(ros.rec.joint_states) > 0, 10, "idle joint states")
        yield p
    finally:
        stop_proc(p)


def _current(ros, scene) -> np.ndarray:
    """The robot's configuration now, in the scene's order (idle states, :meth:`Ros.idle_q`)."""
    return ros.idle_q(scene.joint_names)


def _timed_goal(names, rows) -> ExecutePlan.Goal:
    """A TaskMotionPlan goal of one motion; rows: (t, positions, velocities or [])."""
    tr = JointTrajectory(joint_names=list(names))
    pts = []
    for t, pos, vel in rows:
        p = JointTrajectoryPoint(positions=[float(x) for x in pos], velocities=[float(x) for x in vel])
        sec = int(math.floor(t))
        p.time_from_start.sec, p.time_from_start.nanosec = sec, int(round((t - sec) * 1e9))
        pts.append(p)
    tr.points = pts
    g = ExecutePlan.Goal()
    g.plan = TaskMotionPlan(ops=[PlanOp(type=PlanOp.ACTION, action="MOVE"), PlanOp(type=PlanOp.MOTION_PLAN, motion=tr)])
    return g


def _refused(ros, goal) -> str:
    n0 = len(ros.rec.joint_states)
    h = ros.send_goal(goal)
    assert h.accepted
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_ABORTED
    assert not res.result.success and res.result.ops_executed == 0
    assert ros.rec.actions == [], "nothing was started"
    # only idle states (the held configuration) since the goal
    held = ros.rec.joint_states[n0 - 1][2] if n0 else None
    assert held is None or all(p == held for _, _, p in ros.rec.joint_states[n0:])
    return res.result.message


def test_unsafe_timed_goals_are_refused_naming_joint_point_and_limit(ros, executor, scene):
    ros.clear()
    q = _current(ros, scene)
    names = scene.group
    g = scene.group_values(q)
    moved = g.copy()
    moved[0] += 1.5
    # 1.5 rad in 4 ms: 375 rad/s against the URDF's 2.175 rad/s
    msg = _refused(ros, _timed_goal(names, [(0.0, g, []), (0.004, moved, [])]))
    assert "op 1: point 1: panda_joint1 moves 1.5 in 0.004 s" in msg and "velocity limit 2.175/s" in msg, msg
    # NaN velocities never reach /joint_states
    nan_v = np.zeros(len(names))
    nan_v[0] = math.nan
    msg = _refused(ros, _timed_goal(names, [(0.0, g, np.zeros(len(names))), (2.0, moved, nan_v)]))
    assert "point 1: velocity of panda_joint1 is not finite" in msg, msg
    # time_from_start far beyond the maximum: refused at once, nothing allocated for it
    msg = _refused(ros, _timed_goal(names, [(0.0, g, []), (1e9, moved, [])]))
    assert "point 1: time_from_start 1e+09 s is above the maximum 3600 s" in msg, msg
    # times that do not increase
    msg = _refused(ros, _timed_goal(names, [(0.0, g, []), (1.0, moved, []), (1.0, g, [])]))
    assert "point 2: time_from_start 1 s is not after point 1's 1 s" in msg, msg
    # a cubic whose velocities overshoot between points that are slow enough themselves
    # (1 rad in 0.5 s implies 2 rad/s; starting and ending at -1 rad/s the cubic peaks at 3.5 rad/s)
    back_v = np.zeros(len(names))
    back_v[0] = -1.0
    ahead = g.copy()
    ahead[0] += 1.0
    msg = _refused(ros, _timed_goal(names, [(0.0, g, back_v), (0.5, ahead, back_v)]))
    assert "between points 0 and 1: panda_joint1 reaches" in msg and "cubic" in msg, msg
    # a speed scale too small to be meaningful is refused by name, not an internal error
    tiny = _timed_goal(names, [(0.0, g, []), (2.0, moved, [])])
    tiny.speed_scale = 1e-300
    msg = _refused(ros, tiny)
    assert msg.startswith("speed_scale: must be 0 (the default) or in [0.001, 1]"), msg


def test_a_dense_plan_file_streams_smoothly_over_dds(ros, executor, scene):
    ros.clear()
    q = _current(ros, scene)
    j = scene.joint_index(J1)
    w = np.repeat(scene.group_values(q)[None, :], 201, axis=0)
    w[:, 0] = q[j] + np.linspace(0.0, 1.0, 201)
    motion = planfile.MotionPlan(scene.group, w)
    text = planfile.dumps(planfile.Plan([planfile.Action("SWEEP"), motion]))
    h = ros.send_goal(_goal_text(text))
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    streamed = [(t, p) for t, _, p in ros.rec.joint_states]
    vel = np.array([v[j] for _, v in ros.velocities if v])
    vmax = joint_limits(scene, [J1]).velocity[0]
    assert vel.max() > 0.5 * vmax, "one fast sweep, not 200 stops"
    assert np.all(np.abs(vel) <= vmax * (1 + 1e-6))
    pos = np.array([p[j] for _, p in streamed])
    assert np.isclose(pos.max(), q[j] + 1.0) and np.all(np.diff(pos[pos > q[j]]) >= -1e-12)


def test_a_timed_dense_plan_replays_exactly_by_the_controller_rule(ros, executor, scene):
    ros.clear()
    q = _current(ros, scene)
    j = scene.joint_index(J1)
    w = np.repeat(scene.group_values(q)[None, :], 101, axis=0)
    th = np.linspace(0.0, np.pi, 101)
    w[:, 0] = q[j] - 0.4 * (1 - np.cos(th))
    w[:, 1] = w[0, 1] + 0.2 * np.sin(th)
    timed = time_motion(planfile.MotionPlan(scene.group, w), joint_limits(scene, scene.group))
    plan = planfile.Plan([planfile.Action("ARC"), timed])
    g = ExecutePlan.Goal()
    g.plan = planmsg.plan_to_msg(plan)
    assert planmsg.msg_to_plan(g.plan) == plan  # what goes over DDS is the timed plan itself
    h = ros.send_goal(g)
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    it = Interpolation(timed.times, timed.waypoints, timed.velocities, timed.accelerations)
    idx = scene.variable_indices(scene.group)
    n_ticks = int(math.ceil(timed.duration * RATE - 1e-9)) + 1
    ros.wait_for(lambda: len(ros.rec.joint_states) >= n_ticks, 10, "the streamed states")
    # the streamed states are the interpolation at tick times (stamps are base + k / rate)
    moving = [(t, np.array(p)) for t, _, p in ros.rec.joint_states]
    start = next(i for i, (_, p) in enumerate(moving) if not np.array_equal(p, q))
    t0 = moving[start - 1][0]  # tick 0 is the first waypoint (= the held state)
    for t, p in moving[start : start + n_ticks - 1 : 5]:
        want, _, _ = it.sample(min((t - t0) * 1e-9, timed.duration))
        assert np.allclose(p[idx], want, atol=1e-9)


def _goal_text(text: str) -> ExecutePlan.Goal:
    g = ExecutePlan.Goal()
    g.plan_file = text
    return g
