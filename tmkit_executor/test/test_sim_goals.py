"""The simulated controllers' goals (tmkit_executor.sim.goals) on the real MuJoCo robot, and
controller mode with a gripper of its own (robot.gripper_controller) in lockstep: no DDS
(tests/test_sim_node.py and tests/test_controller_action.py run the nodes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from test_execution import Collect

from tmkit_executor.controller import ControllerRunner, ControllerSettings, own_gripper
from tmkit_executor.execution import ExecutionRequest, ExecutionSettings, Executor
from tmkit_executor.sim import LockstepLink, SimRobot, Trajectory, build_model
from tmkit_executor.sim.goals import (
    GOAL_TOLERANCE_VIOLATED,
    INVALID_GOAL,
    INVALID_JOINTS,
    OLD_HEADER_TIMESTAMP,
    PATH_TOLERANCE_VIOLATED,
    SUCCESSFUL,
    ControllerTolerances,
    GoalError,
    GripGoal,
    resolve_tolerances,
    start_goal,
)
from tmkit_planner.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]
PLAN = (ROOT / "tmkit_planner" / "test" / "data" / "panda_unstack_c.tmp").read_text()
ARM = [f"panda_joint{i}" for i in range(1, 8)]
NO_DEFAULTS = ControllerTolerances({}, {})


@pytest.fixture(scope="module")
def hand_scene(tmp_path_factory):
    d = yaml.safe_load((ROOT / "tmkit_planner" / "tmkit_planner" / "scenes" / "panda_blocks.yaml").read_text())
    d["robot"]["gripper_controller"] = {"action": "hand/gripper_cmd", "max_effort": 40.0}
    path = tmp_path_factory.mktemp("scene") / "panda_blocks_hand.yaml"
    path.write_text(yaml.safe_dump(d))
    return load_scene(str(path))


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


def _run(robot: SimRobot, goal, seconds: float):
    """Step the robot at 250 Hz, judging ``goal`` after each period, until it ends or ``seconds`` pass."""
    for _ in range(int(seconds * 250)):
        robot.step(4)
        q, v = robot.positions(), robot.velocities()
        qd, vd = robot.desired()
        out = goal.update(robot.time, q, v, qd, vd)
        if out is not None:
            return out
    return None


def _move(q0, q1, seconds):
    return Trajectory(tuple(ARM), np.array([0.0, seconds]), np.stack([q0, q1]), np.zeros((2, 7)))


def test_tolerances_take_the_goals_entries_over_the_defaults_zero_keeps_minus_one_erases():
    d = ControllerTolerances({"a": 0.1, "b": 0.1}, {"a": 0.01, "b": 0.01}, stopped_velocity=0.01, goal_time=2.0)
    t = resolve_tolerances(["a", "b"], d, path=[("a", 0.0, 0.0, 0.0), ("b", -1.0, 0.5, 0.0)], goal=[("a", 0.2, 0, 0)])
    assert t.path_position.tolist() == [0.1, 0.0]
    assert t.path_velocity.tolist() == [0.0, 0.5]
    assert t.goal_position.tolist() == [0.2, 0.01]
    assert t.goal_velocity.tolist() == [0.01, 0.01]
    assert t.goal_time == 2.0
    assert resolve_tolerances(["a"], d, goal_time=0.5).goal_time == 0.5
    with pytest.raises(GoalError, match="names joint 'c'") as e:
        resolve_tolerances(["a"], d, goal=[("c", 0.1, 0, 0)])
    assert e.value.code == INVALID_GOAL


def test_a_goal_succeeds_within_its_goal_tolerance(scene):
    robot = SimRobot(build_model(scene))
    q0 = robot.positions()[:7]
    g = start_goal(robot, _move(q0, q0 + 0.1, 0.5), NO_DEFAULTS, goal=[(j, 0.002, 0, 0) for j in ARM], goal_time=1.0)
    out = _run(robot, g, 3.0)
    assert out is not None and out.code == SUCCESSFUL and out.status == "succeeded"
    assert np.abs(robot.positions()[:7] - (q0 + 0.1)).max() <= 0.002


def test_a_blocked_joint_violates_its_path_tolerance_and_a_goal_never_reached_its_goal_tolerance(scene):
    robot = SimRobot(build_model(scene))
    q0 = robot.positions()[:7]
    robot.lock("panda_joint3")
    g = start_goal(robot, _move(q0, q0 + 0.2, 0.5), NO_DEFAULTS, path=[("panda_joint3", 0.01, 0, 0)])
    out = _run(robot, g, 2.0)
    assert out.code == PATH_TOLERANCE_VIOLATED and "panda_joint3 position error" in out.message
    # without a path tolerance, the same blocked joint misses the goal tolerance after the goal time
    g = start_goal(robot, _move(robot.positions()[:7], q0 + 0.2, 0.5), NO_DEFAULTS, goal=[("panda_joint3", 0.01, 0, 0)])
    assert _run(robot, g, 2.0) is None  # goal_time 0: no limit, it waits
    g = start_goal(
        robot,
        _move(robot.positions()[:7], q0 + 0.2, 0.5),
        NO_DEFAULTS,
        goal=[("panda_joint3", 0.01, 0, 0)],
        goal_time=0.3,
    )
    out = _run(robot, g, 2.0)
    assert out.code == GOAL_TOLERANCE_VIOLATED and "panda_joint3" in out.message and "0.3 s" in out.message


def test_goals_the_controller_cannot_run_are_refused_with_their_code_and_nothing_moves(scene, hand_scene):
    robot = SimRobot(build_model(scene))
    q0 = robot.positions()[:7]
    cases = [
        (Trajectory(("panda_joint1", "elbow"), np.array([1.0]), np.zeros((1, 2))), INVALID_JOINTS),
        (Trajectory(tuple(ARM), np.zeros(0), np.zeros((0, 7))), INVALID_GOAL),
        (Trajectory(tuple(ARM), np.array([1.0, 0.5]), np.stack([q0, q0])), INVALID_GOAL),
        (Trajectory(tuple(ARM), np.array([0.5]), q0[None], start_time=robot.time - 5.0), OLD_HEADER_TIMESTAMP),
    ]
    for traj, code in cases:
        with pytest.raises(GoalError) as e:
            start_goal(robot, traj, NO_DEFAULTS)
        assert e.value.code == code, e.value
    # a gripper with its own controller: its joint is not the trajectory controller's
    hand = SimRobot(build_model(hand_scene))
    with pytest.raises(GoalError, match="gripper's own controller") as e:
        start_goal(hand, Trajectory(("panda_finger_joint1",), np.array([0.5]), np.array([[0.02]])), NO_DEFAULTS)
    assert e.value.code == INVALID_JOINTS
    robot.step(100)
    assert np.abs(robot.positions()[:7] - q0).max() < 1e-4


def test_the_own_gripper_reaches_an_open_goal_and_stalls_on_a_block(hand_scene):
    g = own_gripper(hand_scene)
    assert (g.joint, g.action, g.max_effort, g.indices) == ("panda_finger_joint1", "hand/gripper_cmd", 40.0, (7, 8))
    robot = SimRobot(build_model(hand_scene))
    link = LockstepLink(robot)
    link.grip(0.02, g.max_effort)
    while link.grip_result() is None:
        link.wait_state(link.latest().seq, 1.0)
    r = link.grip_result()
    assert r.status == "succeeded" and r.reached_goal and not r.stalled and r.position == pytest.approx(0.02, abs=1e-3)
    # a finger that cannot move stalls after STALL_TIMEOUT, short of the goal
    robot.lock("panda_finger_joint1")
    link.grip(0.035, g.max_effort)
    t0 = robot.time
    while link.grip_result() is None:
        link.wait_state(link.latest().seq, 1.0)
    r = link.grip_result()
    assert r.stalled and not r.reached_goal and r.position == pytest.approx(0.02, abs=1e-3)
    assert robot.time - t0 >= 1.0


def test_a_grip_goal_is_done_when_reached_after_its_motion_or_stalled():
    gg = GripGoal(0.02, 0.0)
    gg.update(0.1, 0.0201, 0.0, 5.0, moving=True)
    assert not gg.done  # within the tolerance, but its motion is not over
    st = gg.update(0.2, 0.0201, 0.0, 5.0, moving=False)
    assert st.reached_goal and gg.done
    gg = GripGoal(0.02, 0.0)
    gg.update(0.5, 0.03, 0.0, 40.0, moving=False)
    assert not gg.done
    st = gg.update(1.6, 0.03, 0.0, 40.0, moving=False)
    assert st.stalled and gg.done


def test_a_plan_with_finger_motions_drives_the_grippers_own_controller(hand_scene):
    robot = SimRobot(build_model(hand_scene))
    link = LockstepLink(robot, rate=250.0)
    nq = len(hand_scene.joint_names)
    cs = ControllerSettings(path_tolerance=np.full(nq, 0.05), goal_tolerance=np.full(nq, 0.002))
    runner = ControllerRunner(hand_scene, link, lambda: cs)
    out = Collect()
    out.now_ns = link.now_ns
    collect = out.reparent

    def reparent(ev, stamp_ns):
        collect(ev, stamp_ns)
        robot.reparent(ev.frame, ev.new_parent)

    out.reparent = reparent
    ex = Executor(hand_scene, out, lambda: ExecutionSettings(report_period=0.0), runner=runner)
    close, open_ = "m panda_finger_joint1\np 0.04\np 0.0253\n", "m panda_finger_joint1\np 0.0253\np 0.04\n"
    plan = PLAN.replace("r block_c panda_hand_tcp", close + "r block_c panda_hand_tcp")
    plan = plan.replace("r block_c table", open_ + "r block_c table")
    res = ex.start_job(ExecutionRequest(text=plan, source="test")).wait(300)
    assert res is not None and res.success, res.message
    assert link.grips == [(0.0253, 40.0), (0.04, 40.0)]  # the fingers went to the gripper's controller
    assert len(link.sent) == 3 and all("panda_finger_joint1" not in t.joint_names for t in link.sent)
    assert robot.positions()[7] == pytest.approx(0.04, abs=2e-3)


def test_a_robot_without_a_finger_joint_cannot_have_a_gripper_controller(tmp_path):
    d = yaml.safe_load((ROOT / "tmkit_planner" / "tmkit_planner" / "scenes" / "ur5_blocks.yaml").read_text())
    d["robot"]["gripper_controller"] = {}
    path = tmp_path / "ur5.yaml"
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(ValueError, match=r"robot\.gripper_controller: the robot has no finger joint"):
        own_gripper(load_scene(str(path)))
