"""System tests of the executor node (a separate process) through its action server:
refusal before streaming, bad plan files, one goal at a time, feedback, cancel,
(auto_execute: test_executor_auto.py)."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from sysproc import Ros, start_exec_node, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.msg import ActionEvent
from tmkit_planner import planfile
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tmkit_planner" / "test" / "data"
PROCS = Path(__file__).resolve().parent / "procs"
RATE = 500.0


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_executor")
    yield r
    r.close()


@pytest.fixture
def executor(ros):
    """A fresh executor for each test: the robot at the scene's start, the blocks where the scene puts them."""
    p = start_exec_node("-p", "scene:=panda_blocks", "-p", f"rate:={RATE}", "-p", "idle_rate:=20.0")
    try:
        assert ros.client.wait_for_server(timeout_sec=30), stop_proc(p)
        ros.clear()
        ros.wait_for(lambda: len(ros.rec.joint_states) > 0, 10, "idle joint states")
        yield p
    finally:
        stop_proc(p)
        # the executor ends on SIGTERM at once and its node leaves the DDS graph as it ends
        # (nodeutil.destroy_node): the next test's executor is the only server; a node that
        # left only when its DDS lease (20 s) ran out would fail this wait
        assert p.returncode != -signal.SIGKILL, "the executor did not end on SIGTERM within 10 s"
        ros.wait_for(lambda: not ros.client.server_is_ready(), 10, "the executor to be gone")


def _goal(text: str = "", speed: float = 0.0) -> ExecutePlan.Goal:
    g = ExecutePlan.Goal()
    g.plan_file = text
    g.speed_scale = speed
    return g


def test_plan_with_a_collision_is_refused_before_anything_moves(ros, executor):
    scene = load_scene("panda_blocks")
    ros.clear()
    h = ros.send_goal(_goal((DATA / "panda_carry_into_table.tmp").read_text()))
    assert h.accepted
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_ABORTED
    r = res.result
    assert not r.success and r.ops_executed == 0
    assert "op 2" in r.message and "collision table <-> block_c" in r.message
    assert not r.report.ok and r.report.op_index == 2 and len(r.report.violations) == 1
    assert "collision table <-> block_c (depth " in r.report.violations[0]  # certified: pair, where, depth
    ros.wait_more_joint_states(2)  # the executor idles again: whatever it published for the goal has arrived
    assert ros.rec.actions == [] and ros.rec.reparents == []
    # only idle states (the start configuration) were published
    assert ros.rec.joint_states and all(np.array_equal(p, scene.start_q) for _, _, p in ros.rec.joint_states)
    assert any(not c.ok and c.op_index == 2 for c in ros.rec.checks)


def test_bad_plan_file_is_rejected_with_its_line_and_the_node_keeps_serving(ros, executor):
    ros.clear()
    h = ros.send_goal(_goal("a move\nm panda_joint1\np 0.0\np 0.1 oops\n"))
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.message.startswith("<plan_file>:4:"), res.result.message
    assert "has 2 values" in res.result.message or "malformed" in res.result.message

    # a good goal right after: streamed completely, with feedback; a second goal meanwhile is rejected
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    feedback: list = []
    h = ros.send_goal(_goal((DATA / "panda_unstack_c.tmp").read_text()), feedback=feedback)
    assert h.accepted
    ros.wait_for(lambda: len(feedback) >= 2, 10, "feedback")
    other = ros.send_goal(_goal((DATA / "panda_unstack_c.tmp").read_text()))
    assert not other.accepted, "a second goal while one runs is rejected"
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
    assert res.result.success and res.result.ops_executed == len(plan.ops)
    assert res.result.report.ok and res.result.report.states_checked > 1000
    fb = [f.feedback for f in feedback]
    assert all(f.op_count == len(plan.ops) for f in fb)
    prog = [f.progress for f in fb]
    assert prog == sorted(prog) and 0 <= prog[0] <= prog[-1] <= 1
    assert {f.action for f in fb} == {"unstack block_c block_a"}
    ros.wait_for(lambda: len(ros.rec.actions) >= 2, 5, "action events")
    assert [(a.op_index, a.status) for a in ros.rec.actions] == [(0, ActionEvent.STARTED), (0, ActionEvent.FINISHED)]
    assert [r.new_parent for r in ros.rec.reparents] == ["panda_hand_tcp", "table"]
    # running CheckReports every report_period (1 s of plan time) while streaming, then the final one
    ros.wait_for(
        lambda: any(
            c.ok and c.op_index == -1 and c.states_checked == res.result.report.states_checked for c in ros.rec.checks
        ),
        5,
        "the final report",
    )
    running = [c for c in ros.rec.checks if c.ok and c.op_index >= 0]
    assert len(running) >= res.result.report.states_checked // RATE - 1
    counts = [c.states_checked for c in running]
    assert counts == sorted(counts) and counts[0] == RATE + 1


def _run_to_the_end(ros, path: Path) -> None:
    res = ros.result(ros.send_goal(_goal(path.read_text())))
    assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message


def test_cancel_stops_the_stream_and_holds_the_last_state(ros, executor):
    scene = load_scene("panda_blocks")
    # the start: where panda_unstack_c.tmp leaves the robot (block_c put down on the table)
    _run_to_the_end(ros, DATA / "panda_unstack_c.tmp")
    end = planfile.parse_file(DATA / "panda_unstack_c.tmp").ops[-1].waypoints[-1]  # where the robot is now
    ready = scene.group_values(scene.start_q)
    names = " ".join(scene.group)
    text = f"a GO-HOME\nm {names}\np {' '.join(map(repr, end.tolist()))}\np {' '.join(map(repr, ready.tolist()))}\n"
    ros.clear()
    h = ros.send_goal(_goal(text, speed=0.05))
    assert h.accepted
    ros.wait_for(lambda: len(ros.rec.actions) >= 1, 10, "the stream to start")
    first = len(ros.rec.joint_states)
    ros.wait_for(  # the arm is on its way (0.5 s of states at RATE)
        lambda: len(ros.rec.joint_states) > first + RATE / 2, 20, "the arm to move"
    )
    t_cancel = time.monotonic()
    cf = h.cancel_goal_async()
    ros.wait_for(cf.done, 5, "cancel response")
    res = ros.result(h)
    assert res.status == GoalStatus.STATUS_CANCELED
    assert not res.result.success and "cancelled" in res.result.message
    assert time.monotonic() - t_cancel < 2.0
    ros.wait_for(lambda: any(a.status == ActionEvent.FAILED for a in ros.rec.actions), 5, "FAILED event")

    # from now on the executor publishes idle states (20 Hz): the last streamed state, held.
    # One topic from one publisher keeps its order, so the record ends with a run of equal
    # states (the held one) right after the moving ones; the event on another topic may be
    # taken before the last streamed states, so arrival around it does not split them
    def held_run() -> int:
        js = ros.rec.joint_states
        k = len(js)
        while k > 0 and np.array_equal(js[k - 1][2], js[-1][2]):
            k -= 1
        return len(js) - k

    ros.wait_for(lambda: held_run() >= 9, 20, "the held state, repeated")
    js = [p for _, _, p in ros.rec.joint_states]
    n = held_run()
    streamed, later = js[: len(js) - n + 1], js[len(js) - n + 1 :]  # the run's first is the last streamed
    assert len(later) >= 8 and all(np.array_equal(p, streamed[-1]) for p in later)
    step = np.abs(np.array(streamed[-1]) - np.array(streamed[-2])).max()
    assert step < 0.01, f"the stream stopped where it was, no jump ({step} rad)"
    moving = np.array(streamed)
    assert not np.array_equal(moving[-1], np.r_[end, scene.start_q[7:]]), "it moved before the cancel"
    assert not np.allclose(moving[-1][:7], ready), "it stopped before reaching the goal"
