"""The executor's work before it streams is bounded (ROS-free): ops per goal, the CPU time of
the schedule and pre-check, and a cancel that ends the pre-check at its next op.

Real scene, Pinocchio and coal; the output is collected in lists (no DDS)."""

from __future__ import annotations

from pathlib import Path

from simclock import SimClock
from test_execution import Collect

from tmkit_executor.execution import ExecutionRequest, ExecutionSettings, Executor, plan_text_refusal
from tmkit_planner import defaults, planfile
from tmkit_planner.scene import load_scene
from tmkit_planner.service.guard import RequestGuard, RequestRefused

DATA = Path(__file__).resolve().parents[2] / "tmkit_planner" / "test" / "data"
FOUR = "a pick-up block_c block_a\nr block_c panda_hand\na put-down block_c block_a\nr block_c block_a\n"


def _grasps(ops: int) -> str:
    """A valid plan of about ``ops`` ops: panda_unstack_c.tmp up to its grasp of block_c, then the
    block released onto block_a and grasped again, over and over (each a new scene state,
    judged and checked: about a quarter of a millisecond of CPU each)."""
    lines = (DATA / "panda_unstack_c.tmp").read_text().splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if line.startswith("r "))
    return "".join(lines[: k + 1]) + "r block_c block_a\nr block_c panda_hand_tcp\n" * max(0, (ops - 3) // 2)


def _executor(**settings):
    out = Collect()
    s = ExecutionSettings(**settings)
    clock = SimClock()
    return Executor(load_scene("panda_blocks"), out, lambda: s, clock=clock.now_ns, sleep=clock.sleep), out


def test_a_goal_over_the_op_limit_is_refused_naming_it():
    text = FOUR * 10_000  # 40k ops
    why = plan_text_refusal(text)
    assert why is not None and f"more than {defaults.MAX_PLAN_OPS} op statements" in why
    try:  # the same words as the planner's guard
        RequestGuard().plan_text_ops(text)
    except RequestRefused as e:
        assert str(e) == why
    ex, _ = _executor()
    plan = planfile.parse_string(text)
    res = ex.start_job(ExecutionRequest(plan=plan)).wait(60)  # a plan, not text: counted after conversion
    assert res is not None and res.status == "rejected"
    assert f"plan: has 40000 ops, more than the maximum of {defaults.MAX_PLAN_OPS}" in res.message


def test_a_cancel_during_the_pre_check_ends_it_and_frees_the_executor():
    ex, out = _executor()
    job = ex.start_job(ExecutionRequest(text=_grasps(9601)))  # seconds of schedule and pre-check
    # the schedule is built (job.schedule), the pre-check of its states runs: cancel now
    while job.schedule is None and not job.done.is_set():
        job.done.wait(0.005)
    job.cancel.set()
    res = job.wait(60)
    assert res is not None and res.status == "canceled", res.message
    assert res.message.startswith("canceled during the pre-check, before anything moved (at op ")
    assert res.ops_executed == 0 and out.states == [] and out.reparents == []
    assert ex.try_reserve()  # free for the next goal


def test_a_pre_check_that_runs_out_of_cpu_time_is_refused_naming_the_limit():
    ex, out = _executor(check_cpu_limit=0.05)
    res = ex.start_job(ExecutionRequest(text=_grasps(4001))).wait(60)
    assert res is not None and res.status == "rejected"
    assert "the pre-check of the plan took more than 0.05 s of CPU time" in res.message
    assert "CHECK_CPU_LIMIT" in res.message and "of 4001" in res.message
    assert out.states == []


def test_a_goal_within_the_limits_runs_to_its_end():
    ex, out = _executor()
    res = ex.start_job(ExecutionRequest(text=_grasps(101))).wait(60)
    assert res is not None and res.status == "succeeded", res.message
    assert len(out.reparents) == 99
