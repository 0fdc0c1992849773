"""Fast Downward as the task planner: valid plans, learned constraints compiled in."""

from __future__ import annotations

from importlib import resources

import pytest

from tmkit_planner import task
from tmkit_planner.bench import task as bench_task
from tmkit_planner.task import fd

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


def _respects(plan: task.TaskPlan, forbidden) -> bool:
    """No step of ``plan`` is an action in a state a learned constraint forbids it in."""
    for state, act in zip(plan.states[:-1], plan.actions, strict=True):
        for ctx, a in forbidden:
            if a != act:
                continue
            if isinstance(ctx, task.PartialState):
                if ctx.true <= state and not (ctx.false & state):
                    return False
            elif ctx == state:
                return False
    return True


@pytest.mark.parametrize("n,seed,goal", [(4, 0, "full"), (7, 1, "full"), (12, 2, "on"), (20, 0, "partial")])
def test_plans_are_valid_on_random_problems(n, seed, goal):
    prob = _blocks(bench_task.random_problem(n, seed, goal))
    planner = fd.FastDownwardPlanner(prob)
    plan = planner.next_plan()
    assert plan is not None and _valid(prob, plan)
    assert planner.route == "translator" and planner.stats.translator_runs == 1
    assert planner.stats.horizon == len(plan.actions)
    assert planner.stats.invariants < len(prob.fluents)  # finite-domain variables from invariant synthesis


@pytest.mark.parametrize("route", fd.FastDownwardPlanner.ROUTES)
def test_learned_constraint_changes_the_plan(route):
    prob = _tm_sussman(n_locations=3)
    planner = fd.FastDownwardPlanner(prob, route=route)
    first = planner.next_plan()
    assert first is not None and _valid(prob, first)
    i = next(k for k, a in enumerate(first.actions) if a.name.lower() == "put-down")
    planner.forbid(first.states[i], first.actions[i])
    second = planner.next_plan()
    assert second is not None and _valid(prob, second)
    assert planner.stats.constraints_learned == 1 and planner.route == route
    assert _respects(second, [(first.states[i], first.actions[i])])


@pytest.mark.parametrize("route", fd.FastDownwardPlanner.ROUTES)
def test_partial_state_constraints_and_proven_infeasibility(route):
    prob = _tm_sussman(n_locations=3)
    planner = fd.FastDownwardPlanner(prob, route=route)
    # forbid putting block_c down on loc2 whenever block_c is held: another route is needed
    put = _action(prob, "PUT-DOWN block_c loc2")
    ctx = task.PartialState(true=frozenset({("holding", "block_c")}))
    planner.forbid(ctx, put)
    plan = planner.next_plan()
    assert plan is not None and _valid(prob, plan)
    assert put not in plan.actions and _respects(plan, [(ctx, put)])
    # a context with a false fluent: no picking up block_b while loc2 is not clear
    pick = _action(prob, "PICK-UP block_b loc1")
    ctx2 = task.PartialState(false=frozenset({("clear", "loc2")}))
    planner.forbid(ctx2, pick)
    plan = planner.next_plan()
    assert plan is not None and _valid(prob, plan) and _respects(plan, [(ctx, put), (ctx2, pick)])
    # forbidding every way to unstack block_c (in any state) leaves no plan at all
    for a in prob.actions:
        if a.name.lower() == "unstack" and a.args[0] == "block_c":
            planner.forbid(task.PartialState(), a)
    assert planner.next_plan() is None


def test_many_random_constraints_are_respected():
    """Constraints learned one after another (full states and partial ones) on a larger
    problem: every plan is valid and breaks none of them."""
    import random

    prob = _blocks(bench_task.random_problem(8, 4, "full"))
    planner = fd.FastDownwardPlanner(prob)
    rng = random.Random(7)
    forbidden = []
    plan = planner.next_plan()
    for _ in range(6):
        assert plan is not None and _valid(prob, plan) and _respects(plan, forbidden)
        i = rng.randrange(len(plan.actions))
        if rng.random() < 0.5:
            ctx = plan.states[i]
        else:
            ctx = task.PartialState(true=frozenset(rng.sample(sorted(plan.states[i]), 2)))
        forbidden.append((ctx, plan.actions[i]))
        planner.forbid(ctx, plan.actions[i])
        plan = planner.next_plan()
    assert plan is None or (_valid(prob, plan) and _respects(plan, forbidden))


SWITCH_DOMAIN = """(define (domain switch-blocks)
  (:requirements :strips :typing)
  (:types block)
  (:predicates (on ?x - block ?y - block) (ontable ?x - block) (clear ?x - block)
               (handempty) (holding ?x - block) (switched))
  (:action switch-off :parameters () :precondition (switched) :effect (not (switched)))
  (:action pick-up :parameters (?x - block)
    :precondition (and (clear ?x) (ontable ?x) (handempty))
    :effect (and (holding ?x) (not (ontable ?x)) (not (clear ?x)) (not (handempty))))
  (:action stack :parameters (?x - block ?y - block)
    :precondition (and (holding ?x) (clear ?y))
    :effect (and (on ?x ?y) (clear ?x) (handempty) (not (holding ?x)) (not (clear ?y)))))
"""


def test_constraint_on_a_fluent_the_translator_drops():
    """(switched) does not matter for the goal, so the translator drops its variable; a
    constraint whose context names it makes the planner translate again, keeping it."""
    dom = task.parse_domain(SWITCH_DOMAIN, "switch.pddl")
    prob = task.parse_problem(
        dom,
        "(define (problem p) (:domain switch-blocks) (:objects a b - block)"
        " (:init (ontable a) (ontable b) (clear a) (clear b) (handempty) (switched))"
        " (:goal (on a b)))",
    )
    planner = fd.FastDownwardPlanner(prob)
    first = planner.next_plan()
    assert [str(a) for a in first.actions] == ["(pick-up a)", "(stack a b)"]
    stack = _action(prob, "STACK a b")
    ctx = task.PartialState(true=frozenset({("switched",)}))
    planner.forbid(ctx, stack)
    second = planner.next_plan()
    assert _valid(prob, second) and _respects(second, [(ctx, stack)])
    assert "(switch-off)" in [str(a) for a in second.actions]
    assert planner.stats.translator_runs == 2


def test_disjunctive_goal():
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
    assert fd.sas_task(prob) is None
    for route in (None, "sas"):
        planner = fd.FastDownwardPlanner(prob, route=route)
        plan = planner.next_plan()
        assert plan is not None and _valid(prob, plan) and len(plan.actions) == 2
        assert planner.route == ("translator" if route is None else "pddl")  # no binary SAS+ for an 'or' goal
        # a constraint: no stacking block_a on block_b
        planner.forbid(task.PartialState(), _action(prob, "STACK block_a block_b"))
        second = planner.next_plan()
        assert _valid(prob, second) and second.actions[-1].text == "STACK block_b block_a"


def test_selection_is_deterministic():
    text = bench_task.random_problem(9, 2, "full")
    kinds = set()
    for _ in range(2):
        prob = _blocks(text)
        for optimal in (None, False, True):
            tp = fd.make_task_planner(prob, optimal=optimal)
            kinds.add((optimal, type(tp).__name__, getattr(tp, "route", "smt")))
    assert kinds == {
        (None, "FastDownwardPlanner", "translator"),
        (False, "FastDownwardPlanner", "translator"),
        (True, "SmtPlanner", "smt"),
    }
    # the same plan each time
    plans = {tuple(map(str, fd.make_task_planner(_blocks(text)).next_plan().actions)) for _ in range(2)}
    assert len(plans) == 1


def test_optimal_keeps_the_smt_planner():
    prob = _tm_sussman()
    assert isinstance(fd.make_task_planner(prob, optimal=True), task.SmtPlanner)
    tp = fd.make_task_planner(prob)
    assert isinstance(tp, fd.FastDownwardPlanner)
    smt = task.SmtPlanner(prob).next_plan()
    plan = tp.next_plan()
    assert _valid(prob, plan) and len(plan.actions) >= len(smt.actions)


@pytest.mark.slow
def test_improve_and_shortest():
    """7 blocks, seed 0: lama-first's plan is 22 actions, the shortest 20."""
    import time

    prob = _blocks(bench_task.random_problem(7, 0, "full"))
    planner = fd.FastDownwardPlanner(prob)
    first = planner.next_plan()
    assert _valid(prob, first)
    better = planner.improve(time.monotonic() + 20)
    if better is not None:  # the anytime search found a shorter plan within the time
        assert _valid(prob, better) and len(better.actions) < len(first.actions) and planner.best is better
    best = planner.shortest(time.monotonic() + 120)
    assert planner.proven_shortest
    final = best or planner.best
    assert _valid(prob, final) and len(final.actions) == 20
    assert planner.improve(time.monotonic() + 5) is None  # nothing shorter than a shortest plan
    assert planner.shortest(time.monotonic() + 5) is None


def test_improve_respects_learned_constraints():
    import time

    prob = _tm_sussman(n_locations=3)
    planner = fd.FastDownwardPlanner(prob)
    first = planner.next_plan()
    ctx, act = first.states[1], first.actions[1]
    planner.forbid(ctx, act)
    plan = planner.next_plan()
    assert _valid(prob, plan) and _respects(plan, [(ctx, act)])
    planner.shortest(time.monotonic() + 60)
    assert planner.proven_shortest
    assert _valid(prob, planner.best) and _respects(planner.best, [(ctx, act)])
    smt = task.SmtPlanner(prob)
    smt.forbid(ctx, act)
    assert len(planner.best.actions) == len(smt.next_plan().actions)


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
    task.atoms_in(prob.goal, goal_atoms)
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


def _fd_translate_as_a_process(domain_path: str, problem_text: str, tmp_path) -> str:
    """Fast Downward's translator run the way its driver runs it: a process on the files."""
    import os
    import subprocess
    import sys

    from tmkit_planner.task import fdtask

    problem_path = tmp_path / "problem.pddl"
    problem_path.write_text(problem_text)
    out = tmp_path / "output.sas"
    bin_dir = os.path.join(fdtask._downward_dir(), "builds", "release", "bin")
    r = subprocess.run(
        [sys.executable, "-m", "fast_downward.translate", domain_path, str(problem_path), "--sas-file", str(out)],
        cwd=bin_dir,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return out.read_text()


@pytest.mark.system  # runs Fast Downward's translator as a process
@pytest.mark.parametrize(
    "family,n,seed", [("full", 9, 0), ("partial", 14, 1), ("tower", 6, 2), ("tm-blocks", 7, 0), ("centers", 5, 1)]
)
def test_translation_is_fast_downwards_own(family, n, seed, tmp_path):
    """The task translated in this process from the grounded problem is byte for byte the
    one Fast Downward's translator writes from the original files."""
    from tmkit_planner.task import fdtask

    domain_path = bench_task.family_domain(family)
    text = bench_task.family_problem(family, n, seed)
    dom = task.load_domain_file(domain_path)
    prob = task.parse_problem(dom, text)
    ours = fdtask.FdTranslation(prob)
    assert fdtask.sas_text(ours.sas) == _fd_translate_as_a_process(domain_path, text, tmp_path)
    # the writer is the translator's own format, byte for byte
    import io

    buf = io.StringIO()
    ours.sas.output(buf)
    assert fdtask.sas_text(ours.sas) == buf.getvalue()


@pytest.mark.system  # runs Fast Downward's driver as a process
@pytest.mark.parametrize("family,n,seed", [("full", 16, 0), ("tower", 12, 0), ("tm-blocks", 10, 1)])
def test_plans_are_never_longer_than_fast_downwards(family, n, seed, tmp_path):
    """Fast Downward's driver on the original files finds the plan our search finds before
    action elimination; ours is that plan or a shorter one."""
    import os
    import subprocess
    import sys

    domain_path = bench_task.family_domain(family)
    text = bench_task.family_problem(family, n, seed)
    (tmp_path / "p.pddl").write_text(text)
    subprocess.run(
        [sys.executable, fd.driver_path(), "--plan-file", "plan", "--alias", "lama-first", domain_path, "p.pddl"],
        cwd=tmp_path,
        capture_output=True,
        timeout=300,
        check=True,
    )
    theirs = [ln.strip() for ln in (tmp_path / "plan").read_text().splitlines() if ln.startswith("(")]
    prob = task.parse_problem(task.load_domain_file(domain_path), text)
    planner = fd.FastDownwardPlanner(prob)
    plan = planner.next_plan()
    assert _valid(prob, plan)
    assert len(plan.actions) + planner.stats.eliminated == len(theirs)
    assert len(plan.actions) <= len(theirs)
    assert os.path.exists(tmp_path / "plan")


def test_lama_first_is_fast_downwards_alias():
    """fd.LAMA_FIRST is the search string of the driver's lama-first alias."""
    import ast
    import os

    from tmkit_planner.task import fdtask

    with open(os.path.join(fdtask._downward_dir(), "driver", "aliases.py")) as f:
        src = f.read()
    tree = ast.parse(src)
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Assign)
            and isinstance(node.targets[0], ast.Subscript)
            and ast.literal_eval(node.targets[0].slice) == "lama-first"
        ):
            search = ast.literal_eval(node.value)
            break
    else:
        raise AssertionError("no lama-first alias in Fast Downward's driver")
    assert search[0] == "--search"
    assert "".join(search[1].split()) == "".join(fd.LAMA_FIRST.split())


def test_bench_families_are_seeded_and_solvable():
    for family in bench_task.FAMILIES:
        a = bench_task.family_problem(family, 6, 3)
        assert a == bench_task.family_problem(family, 6, 3)  # a fixed seed: the same problem
        assert a != bench_task.family_problem(family, 6, 4)
        prob = task.parse_problem(task.load_domain_file(bench_task.family_domain(family)), a)
        plan = fd.make_task_planner(prob).next_plan()
        assert plan is not None and _valid(prob, plan)
    for bad in ("", "x", "full,x"):
        if bad:
            with pytest.raises(ValueError, match="families"):
                bench_task.parse_families(bad)
    assert bench_task.parse_families("all") == bench_task.FAMILIES
    assert bench_task.parse_families("tower,full") == ("tower", "full")


def test_default_planner_replans_shortest_after_a_learned_constraint():
    """make_task_planner's default: the first plan from Fast Downward, the plans after a
    learned constraint shortest (the SMT planner, on a problem this small); --fast
    (optimal=False) keeps Fast Downward's."""
    prob = _tm_sussman(n_locations=3)
    default = fd.make_task_planner(prob)
    fast = fd.make_task_planner(prob, optimal=False)
    assert default.replan_shortest and not fast.replan_shortest
    first = default.next_plan()
    assert first.actions == fast.next_plan().actions  # the same first plan
    ctx, act = first.states[5], first.actions[5]
    smt = task.SmtPlanner(prob)
    smt.forbid(ctx, act)
    shortest = len(smt.next_plan().actions)
    for planner in (default, fast):
        planner.forbid(ctx, act)
        plan = planner.next_plan()
        assert _valid(prob, plan) and _respects(plan, [(ctx, act)])
    assert len(default.best.actions) == shortest and default.proven_shortest
    assert len(fast.best.actions) >= shortest
