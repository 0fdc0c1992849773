"""System test: a plan is held to the world it was made for (real planner and executor over DDS).

The planner is asked for a plan on a world in which block_a and block_c stand 15 cm from
where the executor has them (a request's own ``start_world``).  The plan it answers says
so (TaskMotionPlan's world fields, the plan file's ``tmkit-world`` header); the executor
refuses it, as a message and as a plan file, before anything moves, naming the frames.
The plan for the executor's own world runs.
"""

from __future__ import annotations

import dataclasses
import threading

import pytest
from sysproc import Ros, start_exec_node, start_planner, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.srv import PlanTask
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldState
from tmkit_ros.worldmsg import world_to_msg

pytestmark = pytest.mark.system

GOAL = "(on block_c block_b)"


def _plan(ros: Ros, **kw) -> PlanTask.Response:
    cli = ros.node.create_client(PlanTask, "/tmkit/plan_task")
    assert cli.wait_for_service(timeout_sec=30), "no /tmkit/plan_task"
    fut = cli.call_async(PlanTask.Request(goal=GOAL, timeout=90.0, seed=1, deterministic=True, **kw))
    ros.wait_for(fut.done, 240, "the planner's answer")
    ros.node.destroy_client(cli)
    return fut.result()


def _shifted(world: WorldState, dy: float, *frames: str) -> WorldState:
    poses = list(world.poses)
    for f in frames:
        i = world.frames.index(f)
        poses[i] = (poses[i][0], poses[i][1] + dy, *poses[i][2:])
    return dataclasses.replace(world, poses=tuple(poses))


def test_a_plan_made_for_a_world_15_cm_off_is_refused_and_the_plan_for_this_world_runs():
    scene = load_scene("panda_blocks")
    ros = Ros("tmkit_test_plan_world")
    ex = start_exec_node(
        "-p", "scene:=panda_blocks", "-p", "rate:=500", "-p", "idle_rate:=20", "-p", "marker_rate:=0.0"
    )
    procs = [ex]
    try:
        planner = start_planner("-p", "workers:=1", timeout=120)
        procs.append(planner)
        plines: list[str] = []
        threading.Thread(target=lambda: plines.extend(planner.stdout), daemon=True).start()
        ros.wait_for(lambda: any("following the worlds of /tmkit_executor" in x for x in plines), 60, "the world")
        ros.wait_for(lambda: ros.rec.joint_states, 60, "the executor's idle states")

        # the executor holds the scene file's start (version 1); the request's world has the blocks moved
        # (block_a and block_c 15 cm toward block_b, still on the table and in reach)
        elsewhere = _shifted(WorldState.initial(scene), -0.15, "block_a")
        other = _plan(ros, start_world=world_to_msg(elsewhere))
        assert other.success, other.message
        assert "block_a" in other.plan.world_frames and "block_c" in other.plan.world_frames
        assert "# tmkit-frame block_a table" in other.plan_file

        for goal in (ExecutePlan.Goal(plan=other.plan), ExecutePlan.Goal(plan_file=other.plan_file)):
            ros.clear()
            h = ros.send_goal(goal, timeout=30)
            assert h.accepted
            res = ros.result(h, timeout=120).result
            assert not res.success
            assert res.message.startswith("the plan was made for another world"), res.message
            assert "frame block_a on table" in res.message and "150.0 mm away" in res.message
            assert res.ops_executed == 0 and not ros.rec.reparents and not ros.rec.actions
            assert res.world_version == 1  # nothing moved, nothing changed

        # the plan for the executor's own world (the planner follows it) runs
        mine = _plan(ros)
        assert mine.success, mine.message
        assert mine.plan.world_version == 1
        h = ros.send_goal(ExecutePlan.Goal(plan=mine.plan), timeout=30)
        res = ros.result(h, timeout=180).result
        assert res.success, res.message
        assert [(m.frame, m.new_parent) for m in ros.rec.reparents][-1] == ("block_c", "block_b")
    finally:
        for p in reversed(procs):
            stop_proc(p)
        ros.close()
