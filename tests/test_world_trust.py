"""System test: a forger on the domain next to a real executor, planner and monitor.

The forger (tests/procs/world_forger.py) starts first and keeps publishing forged worlds
on /tmkit/world (a NaN pose, a NaN joint, version 2^64-1, a joint shifted by 0.5 rad, a
block teleported into the arm, later the versions N+1 .. N+5 the executor is about to
publish), a colliding state on /joint_states and a reparent.  The planner keeps
planning from the executor's world and answers its version; the monitor follows the
executor's world and stream and reports no violation during a clean execution; each
refusal is logged once.
"""

from __future__ import annotations

import math
import subprocess
import threading

import numpy as np
import pytest
from sysproc import Ros, expect_line, start_exec_node, start_planner, start_proc, start_tmkit, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.srv import PlanTask
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldState
from tmkit_ros.worldmsg import world_to_msg

pytestmark = pytest.mark.system

GOAL = "(on block_c block_b)"


def _plan(ros: Ros, min_version: int) -> PlanTask.Response:
    cli = ros.node.create_client(PlanTask, "/tmkit/plan_task")
    assert cli.wait_for_service(timeout_sec=30), "no /tmkit/plan_task"
    req = PlanTask.Request(goal=GOAL, timeout=90.0, seed=1, min_world_version=min_version)
    fut = cli.call_async(req)
    ros.wait_for(fut.done, 240, "the planner's answer")
    ros.node.destroy_client(cli)
    return fut.result()


def test_a_forger_changes_nothing_for_the_planner_and_the_monitor():
    ros = Ros("tmkit_test_trust")
    forger = start_proc("world_forger", stdin=subprocess.PIPE)
    procs = [forger]
    try:
        expect_line(forger, "forging 2", timeout=60)  # forged worlds are out before the executor starts
        ex = start_exec_node(
            "-p", "scene:=panda_blocks", "-p", "rate:=500", "-p", "idle_rate:=20", "-p", "marker_rate:=0.0"
        )
        procs.append(ex)
        mon = start_tmkit("node", "monitor", "--ros-args", "-p", "summary_period:=0.2", stdout=subprocess.DEVNULL)
        procs.append(mon)
        planner = start_planner("-p", "workers:=1", timeout=120)
        procs.append(planner)
        plines: list[str] = []
        reader = threading.Thread(target=lambda: plines.extend(planner.stdout), daemon=True)
        reader.start()

        # 1. the planner plans from the executor's world (version 1), not from any forged one
        #    (once it follows the executor: the graph names a new publisher a moment after its
        #    first message, later on a loaded machine)
        ros.wait_for(lambda: any("following the worlds of /tmkit_executor" in x for x in plines), 60, "the world")
        first = _plan(ros, 1)
        assert first.success, first.message
        assert first.world_version == 1
        scene = load_scene("panda_blocks")
        start = np.array(first.trajectories[0].points[0].positions)
        names = list(first.trajectories[0].joint_names)
        expected = scene.q_from_dict({})  # the executor's start: the scene file's
        assert np.allclose(start, [expected[scene.joint_names.index(n)] for n in names], atol=1e-9)

        # a request's own start world with a NaN joint: named as not finite, not as a collision
        nan_world = world_to_msg(WorldState.initial(scene))
        nan_world.robot.position[2] = math.nan
        cli = ros.node.create_client(PlanTask, "/tmkit/plan_task")
        assert cli.wait_for_service(timeout_sec=30)
        fut = cli.call_async(PlanTask.Request(goal=GOAL, timeout=30.0, start_world=nan_world))
        ros.wait_for(fut.done, 60, "the planner's answer")
        ros.node.destroy_client(cli)
        bad = fut.result()
        assert not bad.success and "joint panda_joint3 is not finite (nan)" in bad.message, bad.message
        assert "collision" not in bad.message

        # 2. the forger publishes N+1 .. N+5 before the executor's real N+1; then a clean execution
        forger.stdin.write("next 1\n")
        forger.stdin.flush()
        expect_line(forger, "forging 2", timeout=30)
        ros.wait_for(lambda: any(c.states_checked > 0 for c in ros.rec.checks), 60, "the monitor's summaries")
        ros.clear()
        h = ros.send_goal(ExecutePlan.Goal(plan=first.plan), timeout=30)
        assert h.accepted
        res = ros.result(h, timeout=120).result
        assert res.success, res.message
        n_real = int(res.world_version)
        assert n_real > 1
        executed = int(res.report.states_checked)
        # the monitor's running summary has counted the whole execution
        ros.wait_for(
            lambda: any(c.op_index < 0 and c.states_checked >= executed for c in ros.rec.checks),
            60,
            "a monitor summary past the execution",
        )
        bad = [c.violations for c in ros.rec.checks if not c.ok]
        assert not bad, bad

        # 3. the next plan starts from the executor's world after the execution
        second = _plan(ros, n_real)
        assert second.success, second.message
        assert second.world_version == n_real

        # 4. the executor restarts (a new publisher GID, from version 1 again): followed, the forger still not
        stop_proc(ex)
        procs.remove(ex)
        ex = start_exec_node(
            "-p", "scene:=panda_blocks", "-p", "rate:=500", "-p", "idle_rate:=20", "-p", "marker_rate:=0.0"
        )
        procs.insert(1, ex)
        ros.wait_for(lambda: sum("following the worlds of /tmkit_executor" in x for x in plines) == 2, 60, "a restart")
        third = _plan(ros, 1)
        assert third.success, third.message
        assert third.world_version == 1
    finally:
        logs = [stop_proc(p) for p in reversed(procs)]
        ros.close()
    reader.join(timeout=10)
    planner_log = "".join(plines)  # its stderr went to stdout
    mon_log = logs[1]
    for log, who in ((planner_log, "planner"), (mon_log, "monitor")):
        refusals = [line for line in log.splitlines() if "refused a world" in line]
        assert refusals, (who, log[-3000:])
        assert all("tmkit_world_forger" in r for r in refusals), (who, refusals)
        # logged once: one forger (one publisher), one reason
        assert len(refusals) == 1, (who, refusals)
    ignored = [line for line in mon_log.splitlines() if "ignoring" in line]
    assert len(ignored) == 2 and all("tmkit_world_forger" in x for x in ignored), ignored  # joint_states, reparent
    assert "collision panda" not in mon_log and ", 0 violations" in mon_log, mon_log[-2000:]


def test_the_monitor_adopts_only_valid_worlds_of_its_executor_in_order():
    import dataclasses
    import math

    import rclpy

    from tmkit_executor.ros.monitor_node import MonitorNode
    from tmkit_planner.scene.world import WorldState
    from tmkit_ros.sourced import Sender
    from tmkit_ros.worldmsg import world_to_msg

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = MonitorNode("tmkit_test_monitor_worlds", context=ctx)
    try:
        w1 = WorldState.initial(node.scene)
        exe = Sender(b"\x01" * 16, "/tmkit_executor", 1)
        forger = Sender(b"\x02" * 16, "/tmkit_world_forger", 1)
        node._on_sourced_world(world_to_msg(w1), exe)
        assert node.stats.worlds == 1
        pos = list(w1.positions)
        pos[2] = math.nan
        nan = dataclasses.replace(w1, version=2, positions=tuple(pos))
        node._on_sourced_world(world_to_msg(nan), exe)  # refused: not finite
        i_c = w1.frames.index("block_c")
        poses = list(w1.poses)
        poses[i_c] = (*poses[i_c][:2], poses[i_c][2] + 0.3, *poses[i_c][3:])
        forged = dataclasses.replace(w1, version=2, poses=tuple(poses))
        node._on_sourced_world(world_to_msg(forged), forger)  # refused: not the executor
        assert node.stats.worlds == 1
        real = dataclasses.replace(w1, version=2)
        node._on_sourced_world(world_to_msg(real), exe)  # the real version 2 is not blocked
        assert node.stats.worlds == 2
        assert node.state.pose("block_c").translation[2] == pytest.approx(
            node.scene.initial_state.pose("block_c").translation[2]
        )
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
