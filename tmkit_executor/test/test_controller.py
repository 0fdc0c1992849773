"""Controller mode (tmkit_executor.controller) against the real MuJoCo robot, in lockstep:
the executor commands the simulated controller, follows the measured states, checks tolerances
and holds the arm on a fault.  No DDS here (tests/test_controller_faults.py runs the nodes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_execution import Collect

from tmkit_executor.controller import ControllerRunner, ControllerSettings, parse_tolerances
from tmkit_executor.execution import ExecutionRequest, ExecutionSettings, Executor
from tmkit_executor.sim import LockstepLink, SimRobot, build_model
from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldState

DATA = Path(__file__).resolve().parents[2] / "tmkit_planner" / "test" / "data"
PLAN = (DATA / "panda_unstack_c.tmp").read_text()


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def sm(scene):
    return build_model(scene)


def _setup(scene, sm, **kw):
    robot = SimRobot(sm)
    link = LockstepLink(robot, rate=250.0)
    nq = len(scene.joint_names)
    cs = ControllerSettings(
        path_tolerance=np.full(nq, kw.pop("path_tolerance", 0.05)),
        goal_tolerance=np.full(nq, 0.002),
        **kw,
    )
    runner = ControllerRunner(scene, link, lambda: cs)
    out = Collect()
    out.now_ns = link.now_ns  # the executor's clock is the robot's
    collect_reparent = out.reparent

    def reparent(ev, stamp_ns):  # the sim node follows tmkit/reparent the same way
        collect_reparent(ev, stamp_ns)
        robot.reparent(ev.frame, ev.new_parent)

    out.reparent = reparent
    ex = Executor(scene, out, lambda: ExecutionSettings(report_period=0.0), runner=runner)
    return ex, out, link, robot, runner


def _run(ex, text=PLAN):
    job = ex.start_job(ExecutionRequest(text=text, source="test"))
    res = job.wait(300)
    assert res is not None
    return res


def test_a_plan_runs_on_the_robot_events_when_reached_and_the_world_is_measured(scene, sm):
    ex, out, link, robot, runner = _setup(scene, sm)
    res = _run(ex)
    assert res.success, res.message
    assert out.states == []  # the robot publishes its states, not the executor
    assert [(f, p) for f, p, _ in out.reparents] == [("block_c", "panda_hand_tcp"), ("block_c", "table")]
    assert robot.held == {}
    assert len(link.sent) == 3  # one trajectory per motion
    assert runner.stats.samples > 100
    assert runner.stats.max_error.max() < 0.05  # within the path tolerance all along
    final = out.worlds[-1]
    assert np.allclose(final.positions, robot.positions())  # the world is where the robot is
    # block_c stands on the table where the plan put it
    planned = Checker(scene).frame_pose("block_c", np.array(final.positions), WorldState.scene_state(final, scene))
    got = np.array(robot.object_pose("block_c"))
    assert np.linalg.norm(got[:3] - planned.translation) < 0.005


def test_no_controller_listening_refuses_before_anything_is_sent(scene, sm):
    ex, _, link, _, _ = _setup(scene, sm)
    link.connected = False
    res = _run(ex)
    assert res.status == "rejected"
    assert "controller not reachable" in res.message and "nothing was sent" in res.message
    assert link.sent == []


def test_a_stale_state_at_the_start_waits_for_the_next_one_and_none_refuses(scene, sm):
    """The state the goal finds may be old (this process was busy checking the plan):
    the next one within feedback_timeout is taken; a robot that sends none is refused."""
    ex, _, link, robot, _ = _setup(scene, sm, feedback_timeout=0.3)
    robot.step(1000)  # 1 s of physics without a state taken: the latest is 1 s old
    res = _run(ex)
    assert res.success, res.message
    ex, _, link, robot, _ = _setup(scene, sm, feedback_timeout=0.3)
    robot.step(1000)
    link.muted = True
    res = _run(ex)
    assert res.status == "rejected"
    assert "within feedback_timeout (0.3 s)" in res.message and "nothing was sent" in res.message
    assert link.sent == []


def test_a_robot_away_from_the_plans_start_is_refused(scene, sm):
    ex, _, link, robot, _ = _setup(scene, sm)
    q = robot.positions()[list(scene.group_indices)]
    q[0] += 0.1
    link.send(scene.group, [0.0], q[None, :], None, None, link.now_ns())
    robot.step(1000)
    link.wait_state(link.latest().seq, 1.0)  # a fresh state
    link.sent.clear()
    res = _run(ex)
    assert res.status == "rejected"
    assert "not at the start of op" in res.message and "panda_joint1" in res.message
    assert link.sent == []


def test_a_blocked_joint_violates_the_path_tolerance_and_the_arm_is_held(scene, sm):
    ex, out, link, robot, _ = _setup(scene, sm)
    link.on_state = lambda m: robot.locked or (m.seq > 5 and robot.lock("panda_joint2"))
    res = _run(ex)
    assert res.status == "aborted"
    assert "path tolerance violated" in res.message and "panda_joint2" in res.message
    hold = link.sent[-1]
    assert len(hold.times) == 1 and np.allclose(hold.velocities, 0)  # the hold trajectory
    assert out.reparents == []  # the grasp was never reached
    held_at = robot.positions()
    robot.step(500)
    assert np.abs(robot.positions() - held_at).max() < 1e-3  # the arm stays held
    assert np.allclose(out.worlds[-1].positions, held_at, atol=1e-3)


def test_lost_feedback_aborts_within_the_timeout_and_holds(scene, sm):
    ex, _, link, _, _ = _setup(scene, sm, feedback_timeout=0.2)
    link.on_state = lambda m: m.seq > 50 and setattr(link, "muted", True)
    res = _run(ex)
    assert res.status == "aborted"
    assert "lost feedback" in res.message and "0.2 s" in res.message
    assert len(link.sent[-1].times) == 1


def test_a_cancel_mid_motion_holds_and_the_world_says_where_it_stopped(scene, sm):
    ex, out, link, robot, _ = _setup(scene, sm)
    link.on_state = lambda m: m.seq == 120 and ex.cancel()
    res = _run(ex)
    assert res.status == "canceled"
    start = scene.start_q
    stopped = np.array(out.worlds[-1].positions)
    assert np.abs(stopped - start).max() > 0.01  # it had moved
    assert np.allclose(stopped, robot.positions(), atol=1e-3)  # and the world is where it stopped
    robot.step(500)
    assert np.abs(robot.positions() - stopped).max() < 2e-3  # held there


def test_a_goal_tolerance_that_is_never_reached_aborts_after_the_goal_time(scene, sm):
    ex, _, link, robot, _ = _setup(scene, sm, goal_time_tolerance=0.2)
    # path fine, but a stuck wrist near the end of the first motion never reaches the goal
    link.on_state = lambda m: robot.locked or (m.seq > 300 and robot.lock("panda_joint7"))
    ex2_settings = ControllerSettings(np.full(9, 10.0), np.full(9, 0.002), goal_time_tolerance=0.2)
    ex.runner.settings = lambda: ex2_settings
    res = _run(ex)
    assert res.status == "aborted"
    assert "goal tolerance not reached" in res.message


def test_per_joint_tolerances_parse_and_bad_ones_name_the_problem():
    names = ("a", "b", "c")
    assert parse_tolerances("", names, 0.05, "p").tolist() == [0.05, 0.05, 0.05]
    assert parse_tolerances("b=0.1, c=0.2", names, 0.05, "p").tolist() == [0.05, 0.1, 0.2]
    with pytest.raises(ValueError, match="unknown joint 'z'"):
        parse_tolerances("z=1", names, 0.05, "joint_path_tolerances")
    with pytest.raises(ValueError, match="'x' is not a number"):
        parse_tolerances("a=x", names, 0.05, "p")
    with pytest.raises(ValueError, match="positive"):
        parse_tolerances("a=-1", names, 0.05, "p")
    with pytest.raises(ValueError, match="not joint=value"):
        parse_tolerances("a", names, 0.05, "p")
