"""System tests: a request of bounded size costs bounded work, and the nodes keep answering
meanwhile (real planner and executor processes, real clients over DDS).

* CheckPlan with 100k ops (1.5 MB, within the text bound) is refused by the op limit; a long
  check (thousands of reparents) runs on a check thread while other requests are answered.
* An executor goal whose pre-check takes seconds is canceled during the pre-check, the cancel
  is answered, and a second goal sent meanwhile gets its answer (rejected: one goal at a time).
"""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from action_msgs.msg import GoalStatus
from sysproc import Ros, start_exec_node, start_planner, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.srv import CheckPlan, PlanTask
from tmkit_planner import defaults

pytestmark = pytest.mark.system

DATA = Path(__file__).resolve().parents[1] / "tmkit_planner" / "test" / "data"
FOUR = "a pick-up block_c block_a\nr block_c panda_hand\na put-down block_c block_a\nr block_c block_a\n"


def _plan_text(ops: int) -> str:
    """``ops`` action and reparent ops (no motion), refused before they are checked."""
    return FOUR * (ops // 4)


def _grasps(ops: int) -> str:
    """A valid plan of about ``ops`` ops: panda_unstack_c.tmp up to its grasp of block_c, then the
    block released onto block_a and grasped again, over and over (each a new scene state,
    judged and checked: about a quarter of a millisecond of CPU each)."""
    lines = (DATA / "panda_unstack_c.tmp").read_text().splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if line.startswith("r "))
    return "".join(lines[: k + 1]) + "r block_c block_a\nr block_c panda_hand_tcp\n" * max(0, (ops - 3) // 2)


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_bounded")
    r.check = r.node.create_client(CheckPlan, "/tmkit/check_plan")
    r.plan = r.node.create_client(PlanTask, "/tmkit/plan_task")
    yield r
    r.close()


def _drain(p) -> list[str]:
    """Keep reading ``p``'s output, so that it never blocks on a full pipe; the lines so far."""
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(p.stdout), daemon=True).start()
    return lines


def test_check_plan_is_bounded_and_other_requests_are_answered_meanwhile(ros):
    p = start_planner("-p", "scene:=panda_blocks")
    out = _drain(p)
    try:
        assert ros.check.wait_for_service(timeout_sec=30) and ros.plan.wait_for_service(timeout_sec=30)
        # the first answers of each kind start the planner's workers and threads (seconds on a
        # loaded machine): have them before the long check, so that the race below is seconds
        # of checking against milliseconds of answering
        warm = [
            ros.check.call_async(CheckPlan.Request(plan_file=_grasps(9))),
            ros.plan.call_async(PlanTask.Request(goal="(on block_a block_q)")),
        ]
        ros.wait_for(lambda: all(f.done() for f in warm), 60, "the first answers")
        long = ros.check.call_async(CheckPlan.Request(plan_file=_grasps(9601)))  # seconds of checking
        # right behind it (no wait in between, which a loaded machine would stretch): the 100k-op
        # check, a small check and a planning request that is refused at once
        huge = ros.check.call_async(CheckPlan.Request(plan_file=_plan_text(100_000)))
        small = ros.check.call_async(CheckPlan.Request(plan_file=_grasps(9)))
        bad = ros.plan.call_async(PlanTask.Request(goal="(on block_a block_q)"))
        try:
            ros.wait_for(lambda: huge.done() and small.done() and bad.done(), 60, "the answers to the others")
        except AssertionError as e:
            raise AssertionError(f"{e}; planner output:\n{''.join(out)}") from None
        assert not long.done(), "the long check ended before the others were answered: it is too short a test"
        r = huge.result()
        assert not r.ok and f"more than {defaults.MAX_PLAN_OPS} op statements" in r.message, r.message
        assert small.result().ok, small.result().message
        assert not bad.result().success and "unknown object 'block_q'" in bad.result().message
        ros.wait_for(long.done, 120, "the answer to the long check")
        assert long.result().ok, long.result().message
        assert p.poll() is None
    finally:
        stop_proc(p)


def _goal(text: str) -> ExecutePlan.Goal:
    g = ExecutePlan.Goal()
    g.plan_file = text
    return g


def test_an_executor_goal_is_canceled_during_its_pre_check_and_other_goals_are_answered(ros):
    p = start_exec_node("-p", "scene:=panda_blocks", "-p", "idle_rate:=20.0")
    try:
        assert ros.client.wait_for_server(timeout_sec=30)
        h = ros.send_goal(_goal(_grasps(9601)))  # seconds of schedule and pre-check
        assert h.accepted
        other = ros.send_goal(_goal(_grasps(9)))  # answered meanwhile: one goal at a time
        assert not other.accepted
        cancel = h.cancel_goal_async()
        ros.wait_for(cancel.done, 20, "the cancel response")
        assert [bytes(g.goal_id.uuid) for g in cancel.result().goals_canceling] == [bytes(h.goal_id.uuid)]
        res = ros.result(h, timeout=20)
        assert res.status == GoalStatus.STATUS_CANCELED, res.result.message
        assert res.result.message.startswith("canceled during the pre-check, before anything moved")
        assert res.result.ops_executed == 0
        # the executor is free again
        after = ros.send_goal(_goal(_grasps(9)))
        assert after.accepted and ros.result(after).status == GoalStatus.STATUS_SUCCEEDED
        # a goal over the op limit is refused naming it
        r = ros.result(ros.send_goal(_goal(_plan_text(40_000))))
        assert r.status == GoalStatus.STATUS_ABORTED and "MAX_PLAN_OPS" in r.result.message
    finally:
        stop_proc(p)
