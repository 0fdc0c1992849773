"""The work of one plan check is bounded (ROS-free): ops per plan, CPU time, a cancel.

Real scene, Pinocchio and coal; the limits are the service's :class:`RequestLimits`
(smaller ones where a test needs a check to run out)."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from tmkit_planner import defaults
from tmkit_planner.checker import Checker, check_plan
from tmkit_planner.checker.budget import (
    CheckBudget,
    CheckBudgetExceeded,
    CheckCanceled,
    op_lines_over,
    ops_refusal,
)
from tmkit_planner.planfile import parse_string
from tmkit_planner.scene import load_scene
from tmkit_planner.service import PlanningService
from tmkit_planner.service.guard import RequestGuard, RequestLimits, RequestRefused

DATA = Path(__file__).resolve().parent / "data"
FOUR = "a pick-up block_c block_a\nr block_c panda_hand\na put-down block_c block_a\nr block_c block_a\n"


def _plan_text(ops: int) -> str:
    """``ops`` action and reparent ops (no motion), grasping and placing block_c again and again."""
    return FOUR * (ops // 4)


def _grasps(ops: int) -> str:
    """A valid plan of about ``ops`` ops: panda_unstack_c.tmp up to its grasp of block_c, then the
    block released onto block_a and grasped again, over and over (each a new scene state,
    judged and checked: about a quarter of a millisecond of CPU each)."""
    lines = (DATA / "panda_unstack_c.tmp").read_text().splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if line.startswith("r "))
    return "".join(lines[: k + 1]) + "r block_c block_a\nr block_c panda_hand_tcp\n" * max(0, (ops - 3) // 2)


@pytest.fixture(scope="module")
def service():
    svc = PlanningService()
    svc.scene("")
    return svc


def test_a_plan_of_100k_ops_is_refused_at_once_naming_the_limit(service):
    text = _plan_text(100_000)  # 1.5 MB: within MAX_PLAN_CHARS
    assert len(text) < defaults.MAX_PLAN_CHARS
    ans = service.check(text)
    assert not ans.ok and ans.report is None
    assert f"more than {defaults.MAX_PLAN_OPS} op statements" in ans.message
    assert "MAX_PLAN_OPS" in ans.message


def test_the_op_limit_counts_ops_after_parsing_too():
    """Two reparents on one line are two ops (TMKit's grammar): the parsed plan is counted."""
    text = "r block_c panda_hand r block_c block_a\n" * 3
    plan = parse_string(text)
    assert len(plan.ops) == 6
    assert op_lines_over(text, limit=5) is None  # 3 lines
    g = RequestGuard(limits=RequestLimits(max_plan_ops=5))
    with pytest.raises(RequestRefused, match="has 6 ops, more than the maximum of 5"):
        g.plan_ops(plan)
    assert ops_refusal(6, limit=6) is None


@pytest.mark.parametrize("ops", [defaults.MAX_PLAN_OPS, defaults.MAX_PLAN_OPS + 4])
def test_the_op_limit_is_exact_on_op_lines(ops):
    why = op_lines_over(_plan_text(ops))
    assert (why is None) == (ops <= defaults.MAX_PLAN_OPS)


def test_a_check_that_runs_out_of_cpu_time_answers_naming_the_limit():
    svc = PlanningService(guard=RequestGuard(limits=RequestLimits(max_check_cpu=0.05)))
    text = _grasps(4001)  # 4001 ops, 3999 reparents: far more than 0.05 s of checking
    ans = svc.check(text)
    assert not ans.ok
    assert "took more than 0.05 s of CPU time" in ans.message and "CHECK_CPU_LIMIT" in ans.message
    assert "stopped at op" in ans.message and "of 4001" in ans.message


def test_a_canceled_check_stops_at_its_next_op(service):
    asked = threading.Event()

    def cancel() -> bool:
        asked.set()
        return True

    ans = service.check(_plan_text(4000), cancel=cancel)
    assert asked.is_set() and not ans.ok
    assert ans.message == "the check was canceled (at op 0 of 4000)"


def test_a_plan_within_the_limits_is_checked_to_its_end(service):
    ans = service.check(_grasps(401))
    assert ans.ok, ans.message
    assert ans.report is not None and ans.report.ops == 401


def test_the_budget_raises_on_cancel_at_once_and_on_cpu_time_when_spent():
    flag = threading.Event()
    b = CheckBudget(0.02, flag.is_set, n_ops=10)
    b(0)
    flag.set()
    with pytest.raises(CheckCanceled) as e:
        b(1)
    assert e.value.op_index == 1
    b = CheckBudget(0.02, what="the work")
    with pytest.raises(CheckBudgetExceeded, match=r"the work took more than 0.02 s of CPU time"):
        for i in range(10**9):  # burns CPU until the budget is spent
            b(i)
    with pytest.raises(ValueError):
        CheckBudget(0.0)


def test_a_walk_with_a_stop_ends_where_the_stop_raises():
    scene = load_scene("panda_blocks")
    plan = parse_string(_grasps(41))
    assert check_plan(scene, plan).ok
    seen: list[int] = []

    def stop(i: int) -> None:
        seen.append(i)
        if i == 13:
            raise CheckCanceled("enough", i)

    with pytest.raises(CheckCanceled):
        check_plan(scene, plan, stop=stop)
    assert seen == list(range(14))


def test_a_state_checked_once_builds_no_prefilter():
    """A reparent's state is checked at one configuration: the bounding-volume filter, which
    pays off over many states, is built only when a query needs it (and then answers the same)."""
    scene = load_scene("panda_blocks")
    ck = Checker(scene)
    st = ck.reparent(scene.initial_state, scene.start_q, "block_c", "panda_hand")
    ck.set_state(st)
    assert ck.check(scene.start_q).ok
    assert ck._filter_built is None  # the cost this test is about
    assert ck.is_valid(scene.start_q)
    assert ck._filter_built is not None
    ref = Checker(scene, prefilter=False)
    ref.set_state(st)
    assert ref.is_valid(scene.start_q)
