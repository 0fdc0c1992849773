"""Fast Downward as the task planner: valid plans, learned constraints compiled in."""

from __future__ import annotations

from importlib import resources

import pytest

from tmkit_planner import fd, task
from tmkit_planner.bench import task as bench_task

DOMAINS = resources.files("tmkit_planner") / "domains"


def _blocks(text: str) -> task.TaskProblem:
    dom = task.parse_domain((DOMAINS / "blocks.pddl").read_text(), "blocks.pddl")
    return task.parse_problem(dom, text)


def _tm_sussman(n_locations: int = 3) -> task.TaskProblem:
    dom = task.parse_domain((DOMAINS / "tm-blocks.pddl").read_text(), "tm-blocks.pddl")
    objs = {"block_a": "block", "block_b": "block", "block_c": "block"}
    objs.update({f"loc{i}": "location" for i in range(n_locations)})
    init = {
        ("on", "block_c", "block_a"),
        ("ontable", "block_a", "loc0"),
        ("ontable", "block_b", "loc1"),
        ("clear", "block_c"),
        ("clear", "block_b"),
        ("handempty",),
    } | {("clear", f"loc{i}") for i in range(2, n_locations)}
    return task.make_problem(dom, objs, init, "(and (on block_a block_b) (on block_b block_c))")


def _action(prob: task.TaskProblem, text: str) -> task.GroundAction:
    return next(a for a in prob.actions if a.text == text)


def _valid(prob: task.TaskProblem, plan: task.TaskPlan) -> bool:
    state = prob.init
    for a, s in zip(plan.actions, plan.states[:-1], strict=True):  # states end with the goal state
        assert s == state
        if not prob.holds(a.pre, state):
            return False
        state = prob.apply(state, a)
    return prob.holds(prob.goal, state)


@pytest.mark.parametrize("n,seed", [(4, 0), (7, 1), (12, 2), (20, 0)])
def test_plans_are_valid_on_random_full_goal_problems(n, seed):
    prob = _blocks(bench_task.random_problem(n, seed, "full"))
    planner = fd.FastDownwardPlanner(prob)
    plan = planner.next_plan()
    assert plan is not None and _valid(prob, plan)
    assert planner.stats.translator_runs == 0  # written as SAS+ directly
    assert planner.stats.horizon == len(plan.actions)


def test_learned_constraint_changes_the_plan():
    prob = _tm_sussman(n_locations=3)
    planner = fd.FastDownwardPlanner(prob)
    first = planner.next_plan()
    assert first is not None and _valid(prob, first)
    i = next(k for k, a in enumerate(first.actions) if a.name.lower() == "put-down")
    planner.forbid(first.states[i], first.actions[i])
    second = planner.next_plan()
    assert second is not None and _valid(prob, second)
    assert planner.stats.constraints_learned == 1
    assert planner.stats.translator_runs == 0  # the full-state context became an axiom of the SAS+ task
    for state, act in zip(second.states[:-1], second.actions, strict=True):  # states end with the goal state
        assert not (state == first.states[i] and act == first.actions[i])


def test_partial_state_constraints_and_proven_infeasibility():
    prob = _tm_sussman(n_locations=3)
    planner = fd.FastDownwardPlanner(prob)
    # forbid putting block_c down on loc2 whenever block_c is held: another route is needed
    put = _action(prob, "PUT-DOWN block_c loc2")
    planner.forbid(task.PartialState(true=frozenset({("holding", "block_c")})), put)
    plan = planner.next_plan()
    assert plan is not None and _valid(prob, plan)
    assert put not in plan.actions
    # forbidding every way to unstack block_c (in any state) leaves no plan at all
    for a in prob.actions:
        if a.name.lower() == "unstack" and a.args[0] == "block_c":
            planner.forbid(task.PartialState(), a)
    assert planner.next_plan() is None


def test_disjunctive_goal_goes_through_the_translator():
    dom = task.parse_domain((DOMAINS / "tm-blocks.pddl").read_text(), "tm-blocks.pddl")
    objs, init = (
        {"block_a": "block", "block_b": "block", "loc0": "location", "loc1": "location"},
        {
            ("ontable", "block_a", "loc0"),
            ("ontable", "block_b", "loc1"),
            ("clear", "block_a"),
            ("clear", "block_b"),
            ("handempty",),
        },
    )
    prob = task.make_problem(dom, objs, init, "(or (on block_a block_b) (on block_b block_a))")
    planner = fd.FastDownwardPlanner(prob)
    assert fd.sas_task(prob) is None
    plan = planner.next_plan()
    assert plan is not None and _valid(prob, plan) and len(plan.actions) == 2
    assert planner.stats.translator_runs == 1
    # a constraint in the translator route too: no stacking block_a on block_b
    planner.forbid(task.PartialState(), _action(prob, "STACK block_a block_b"))
    second = planner.next_plan()
    assert _valid(prob, second) and second.actions[-1].text == "STACK block_b block_a"


def test_optimal_keeps_the_smt_planner():
    prob = _tm_sussman()
    assert isinstance(fd.make_task_planner(prob, optimal=True), task.SmtPlanner)
    tp = fd.make_task_planner(prob)
    assert isinstance(tp, fd.FastDownwardPlanner)
    smt = task.SmtPlanner(prob).next_plan()
    plan = tp.next_plan()
    assert _valid(prob, plan) and len(plan.actions) >= len(smt.actions)


def test_deadline_in_the_past_is_a_timeout():
    import time

    planner = fd.FastDownwardPlanner(_tm_sussman())
    with pytest.raises(TimeoutError, match="timed out"):
        planner.next_plan(deadline=time.monotonic() - 1)


def test_bench_size_lists_and_full_goals():
    assert bench_task.parse_sizes("4-6,10") == (4, 5, 6, 10)
    for bad in ("", "6-4", "x", "0"):
        with pytest.raises(ValueError, match="size list"):
            bench_task.parse_sizes(bad)
    prob = _blocks(bench_task.random_problem(6, 3, "full"))
    # a full goal fixes the place of every block
    goal_atoms = set()
    task._atoms_in(prob.goal, goal_atoms)
    assert sum(a[0] in ("on", "ontable") for a in goal_atoms) == 6


def test_a_timeout_leaves_no_fast_downward_process_behind():
    """Regression: on a timeout only the driver was killed, its search process ran on."""
    import time

    prob = _blocks(bench_task.random_problem(60, 0, "full"))
    planner = fd.FastDownwardPlanner(prob)
    with pytest.raises(TimeoutError, match="timed out"):
        planner.next_plan(deadline=time.monotonic() + 0.5)
    pgid = planner.last_process_group
    assert pgid is not None
    # SIGKILL takes effect asynchronously: wait (bounded) until no process of the group runs;
    # killed ones may linger as zombies until reaped
    t_end = time.monotonic() + 10
    while _running_in_group(pgid) and time.monotonic() < t_end:
        time.sleep(0.01)
    assert _running_in_group(pgid) == []


def _running_in_group(pgid: int) -> list[int]:
    import os

    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        state, pgrp = fields[0], int(fields[2])
        if pgrp == pgid and state != "Z":
            out.append(int(d))
    return out
