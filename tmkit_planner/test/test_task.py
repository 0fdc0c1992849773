"""Task layer: PDDL parsing and grounding, incremental SMT planning with learned constraints."""

from importlib import resources

import pytest

from tmkit_planner import task

DOMAINS = resources.files("tmkit_planner") / "domains"


def tm_blocks():
    return task.parse_domain((DOMAINS / "tm-blocks.pddl").read_text(), "tm-blocks.pddl")


def sussman(n_locations=4):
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
    return objs, init


SUSSMAN_GOAL = "(and (on block_a block_b) (on block_b block_c))"


def test_sussman_gives_the_six_action_plan():
    objs, init = sussman()
    prob = task.make_problem(tm_blocks(), objs, init, SUSSMAN_GOAL)
    plan = task.SmtPlanner(prob).next_plan()
    names = [a.text.split()[0] for a in plan.actions]
    assert names == ["UNSTACK", "PUT-DOWN", "PICK-UP", "STACK", "PICK-UP", "STACK"]
    assert plan.actions[0].text == "UNSTACK block_c block_a"
    assert plan.actions[3].text == "STACK block_b block_c"
    assert plan.actions[5].text == "STACK block_a block_b"
    assert prob.holds(prob.goal, plan.states[-1])


def test_learned_constraint_changes_the_plan_in_the_same_solver():
    objs, init = sussman(n_locations=3)  # free locations: loc2 only
    prob = task.make_problem(tm_blocks(), objs, init, SUSSMAN_GOAL)
    planner = task.SmtPlanner(prob)
    first = planner.next_plan()
    assert first.actions[1].text == "PUT-DOWN block_c loc2"
    solver = planner.solver
    # "block_c cannot be put down at loc2 in that situation"
    planner.forbid(first.states[1], first.actions[1])
    second = planner.next_plan()
    assert planner.solver is solver and planner.stats.constraints_learned == 1
    assert second is not None and second.actions != first.actions
    for state, act in zip(second.states[:-1], second.actions, strict=True):  # states end with the goal state
        assert not (state == first.states[1] and act == first.actions[1])
    assert prob.holds(prob.goal, second.states[-1])


def test_infeasible_problem_is_proven_at_the_maximum_horizon():
    objs, init = sussman(n_locations=2)
    prob = task.make_problem(tm_blocks(), objs, init, "(and (on block_a block_b) (on block_b block_a))")
    planner = task.SmtPlanner(prob, max_horizon=8)
    assert planner.next_plan() is None
    assert planner.stats.horizon == 8


def test_goal_connectives_or_not_imply():
    objs, init = sussman()
    dom = tm_blocks()
    prob = task.make_problem(dom, objs, init, "(or (holding block_b) (holding block_c))")
    plan = task.SmtPlanner(prob).next_plan()
    assert len(plan.actions) == 1
    prob = task.make_problem(dom, objs, init, "(and (not (on block_c block_a)) (handempty))")
    plan = task.SmtPlanner(prob).next_plan()
    assert len(plan.actions) == 2 and plan.actions[0].text == "UNSTACK block_c block_a"
    assert prob.holds(prob.goal, plan.states[-1])
    prob = task.make_problem(dom, objs, init, "(imply (clear block_a) (on block_a block_b))")
    assert len(task.SmtPlanner(prob).next_plan().actions) == 0  # already true: block_a is not clear


def test_pddl_problem_with_typing_constants_and_negative_preconditions():
    dom = task.parse_domain(
        """(define (domain door)
          (:requirements :strips :typing :negative-preconditions)
          (:types room - place agent)
          (:constants hall - room)
          (:predicates (at ?a - agent ?p - place) (locked ?r - room))
          (:action go :parameters (?a - agent ?from - place ?to - room)
             :precondition (and (at ?a ?from) (not (locked ?to)))
             :effect (and (at ?a ?to) (not (at ?a ?from))))
          (:action unlock :parameters (?r - room)
             :precondition (locked ?r) :effect (not (locked ?r))))"""
    )
    prob = task.parse_problem(
        dom,
        """(define (problem p) (:domain door)
          (:objects bob - agent kitchen - room)
          (:init (at bob hall) (locked kitchen))
          (:goal (at bob kitchen)))""",
    )
    plan = task.SmtPlanner(prob).next_plan()
    assert [str(a) for a in plan.actions] == ["(unlock kitchen)", "(go bob hall kitchen)"]


def test_classic_blocks_domain_ships_and_plans():
    dom = task.parse_domain((DOMAINS / "blocks.pddl").read_text())
    prob = task.parse_problem(
        dom,
        """(define (problem s) (:domain blocks) (:objects a b c - block)
          (:init (on c a) (ontable a) (ontable b) (clear c) (clear b) (handempty))
          (:goal (and (on a b) (on b c))))""",
    )
    assert len(task.SmtPlanner(prob).next_plan().actions) == 6


@pytest.mark.parametrize(
    "goal,fragment",
    [
        ("(on block_a zz)", "unknown object 'zz'"),
        ("(onn block_a block_b)", "unknown predicate 'onn'"),
        ("(on block_a)", "takes 2 arguments, got 1"),
        ("(on block_a", "cannot parse the goal formula"),
        ("on a b", "must be a PDDL formula in parentheses"),
        ("", "the goal is empty"),
    ],
)
def test_bad_goals_name_the_construct(goal, fragment):
    objs, init = sussman()
    with pytest.raises(task.TaskError, match=r"^<goal>:( |\d+:\d+: ).*" if goal else "the goal is empty") as info:
        task.make_problem(tm_blocks(), objs, init, goal)
    assert fragment in str(info.value)


def test_malformed_domain_names_the_file():
    with pytest.raises(task.TaskError, match=r"^bad.pddl:1:76: cannot parse the PDDL domain: unexpected end of file"):
        task.parse_domain("(define (domain x) (:predicates (p)) (:action a :parameters () :effect (p))", "bad.pddl")
    # constructs outside the supported subset are a TaskError naming the file, never a crash
    with pytest.raises(task.TaskError, match=r"^bad.pddl:(\d+:\d+:)? "):
        task.parse_domain(
            """(define (domain x) (:requirements :strips :conditional-effects) (:predicates (p) (q))
               (:action a :parameters () :effect (when (p) (q))))""",
            "bad.pddl",
        )


def test_problem_for_another_domain_and_unknown_init():
    dom = tm_blocks()
    with pytest.raises(task.TaskError, match=r"p\.pddl: problem is for domain 'other'"):
        task.parse_problem(dom, "(define (problem p) (:domain other) (:objects) (:init) (:goal (handempty)))", "p.pddl")
    with pytest.raises(task.TaskError, match="unknown object 'ghost'"):
        task.parse_problem(
            dom,
            "(define (problem p) (:domain tm-blocks) (:objects a - block) (:init (holding ghost)) (:goal (handempty)))",
            "p.pddl",
        )


def test_timeout_is_reported():
    import time

    objs, init = sussman()
    prob = task.make_problem(tm_blocks(), objs, init, SUSSMAN_GOAL)
    with pytest.raises(TimeoutError, match="timed out"):
        task.SmtPlanner(prob).next_plan(deadline=time.monotonic() - 1)


def _classic(n_blocks_text):
    dom = task.parse_domain((DOMAINS / "blocks.pddl").read_text())
    return task.parse_problem(dom, n_blocks_text)


@pytest.mark.slow
def test_h2_mutexes_are_the_blocks_world_invariants_and_keep_plans_shortest():
    from tmkit_planner.bench import task as bench_task

    prob = _classic(bench_task.random_problem(6, 0))
    mx = {frozenset(p) for p in task.mutex_pairs(prob)}
    assert frozenset({("holding", "b0"), ("handempty",)}) in mx
    assert frozenset({("on", "b0", "b1"), ("ontable", "b0")}) in mx
    assert frozenset({("on", "b0", "b1"), ("on", "b0", "b2")}) in mx
    assert frozenset({("on", "b0", "b1"), ("clear", "b1")}) in mx
    assert frozenset({("clear", "b0"), ("clear", "b1")}) not in mx  # both can be clear
    # no reachable state violates them: check along random walks from the start
    import random

    rng = random.Random(0)
    for _ in range(20):
        state = prob.init
        for _ in range(30):
            assert not any(frozenset((p, q)) <= state for p, q in map(tuple, mx))
            app = [a for a in prob.actions if prob.holds(a.pre, state)]
            state = prob.apply(state, rng.choice(app))
    # same (shortest) plan length with and without the invariants
    for k in range(3):
        p = _classic(bench_task.random_problem(6, k))
        with_inv = task.SmtPlanner(p, invariants_from=0).next_plan()
        without = task.SmtPlanner(p, invariants_from=None).next_plan()
        assert len(with_inv.actions) == len(without.actions)


def test_a_deadline_does_not_carry_over_to_the_next_call():
    """Regression: the Z3 time limit of a call with a deadline stayed set on the
    solver, so a later call without a deadline could stop as 'unknown'."""
    import time

    objs, init = sussman(n_locations=3)
    prob = task.make_problem(tm_blocks(), objs, init, SUSSMAN_GOAL)
    planner = task.SmtPlanner(prob)
    applied = []
    z3_set = planner.solver.set

    def recording_set(*args, **kw):  # the real solver, its parameter calls observed
        applied.append(args)
        return z3_set(*args, **kw)

    planner.solver.set = recording_set
    first = planner.next_plan(deadline=time.monotonic() + 60)
    assert first is not None
    assert applied and all(a[0] == "timeout" and 0 < a[1] <= 60_000 for a in applied)
    applied.clear()
    planner.forbid(first.states[1], first.actions[1])
    second = planner.next_plan()
    assert second is not None and second.actions != first.actions
    assert applied and all(a == ("timeout", task.SmtPlanner.NO_TIMEOUT_MS) for a in applied)
    assert planner.solver_timeout_ms == task.SmtPlanner.NO_TIMEOUT_MS


def test_encode_time_counts_the_invariants_once(monkeypatch):
    """Regression: the h^2 set-up was added to encode_time twice, so encode time
    could exceed the wall time of the whole call."""
    import time

    from tmkit_planner.bench import task as bench_task
    from tmkit_planner.task import smt

    real = task.mutex_pairs
    big = _classic(bench_task.random_problem(9, 1))

    def heavier(problem):  # real work that makes the invariant set-up dominate the call
        real(big)
        return real(problem)

    monkeypatch.setattr(smt, "mutex_pairs", heavier)  # where the SMT planner looks it up
    p = _classic(bench_task.random_problem(5, 0))
    t0 = time.perf_counter()
    planner = task.SmtPlanner(p, invariants_from=0)
    plan = planner.next_plan()
    wall = time.perf_counter() - t0
    st = planner.stats
    assert plan is not None and st.invariants > 0
    assert 0 < st.invariant_time <= st.encode_time
    # the set-up dominates the call, so counting it twice would pass the wall time
    assert st.invariant_time > 0.5 * wall
    assert st.encode_time + st.solve_time <= wall


def _blocks_problem(text):
    dom = task.parse_domain((DOMAINS / "blocks.pddl").read_text(), "blocks.pddl")
    return task.parse_problem(dom, text)


def _act(prob, text):
    return next(a for a in prob.actions if str(a) == text)


def test_action_elimination_drops_detours_and_keeps_constraints():
    from tmkit_planner.task.plans import PlanChecker

    prob = _blocks_problem(
        "(define (problem p) (:domain blocks) (:objects a b c d - block)"
        " (:init (ontable a) (ontable b) (ontable c) (ontable d) (clear a) (clear b) (clear c) (clear d)"
        " (handempty)) (:goal (on a b)))"
    )
    detour = [_act(prob, t) for t in ("(pick-up c)", "(stack c d)", "(pick-up a)", "(stack a b)")]
    assert PlanChecker(prob).states(detour) is not None
    assert [str(a) for a in PlanChecker(prob).shorten(detour)] == ["(pick-up a)", "(stack a b)"]
    # picking up a is forbidden in the start state: the detour (which changes the state) stays
    checker = PlanChecker(prob, [(prob.init, prob.actions.index(_act(prob, "(pick-up a)")))])
    assert checker.states(detour) is not None
    assert checker.shorten(detour) == detour
    # a partial context: no stacking a on b while c is on the table
    ctx = task.PartialState(true=frozenset({("ontable", "c")}))
    checker = PlanChecker(prob, [(ctx, prob.actions.index(_act(prob, "(stack a b)")))])
    assert checker.shorten(detour) == detour
    assert checker.states([_act(prob, "(pick-up a)"), _act(prob, "(stack a b)")]) is None
    # an invalid plan is not a plan
    assert PlanChecker(prob).states(detour[1:]) is None


def test_grounding_templates_match_the_general_path():
    """The precompiled per-schema path of the grounding gives the formulas and effects
    the general path (build the ground formula, then simplify) gives."""
    import itertools

    from tmkit_planner.task import grounding

    cases = [(tm_blocks(), *sussman())]
    blocks = task.parse_domain((DOMAINS / "blocks.pddl").read_text(), "blocks.pddl")
    cases.append((blocks, {f"b{i}": "block" for i in range(5)}, {("ontable", "b0"), ("clear", "b0"), ("handempty",)}))
    for dom, objs, _init in cases:
        static = frozenset()
        fluent_preds = set()
        for act in dom.actions:
            fluent_preds |= grounding._effect_predicates(act.effect, set())
        gr = grounding._Grounder(lambda t, o=objs: sorted(x for x, ty in o.items() if t in (ty, "object")), {}, "x")
        seen = 0
        for act in dom.actions:
            names = {str(p.name) for p in act.parameters}
            tpl = grounding._literal_template(act.precondition, names, {})
            eff = grounding._effect_template(act.effect, names, {})
            assert tpl is not None and eff is not None
            params = [str(p.name) for p in act.parameters]
            for combo in itertools.product(sorted(objs), repeat=len(params)):
                b = dict(zip(params, combo, strict=True))
                fast = gr.conjunction(tpl, b, static, fluent_preds)
                slow = grounding._simplify(gr.formula(act.precondition, b, "x"), static, fluent_preds)
                assert fast == slow
                add = {(p, *[b[x] if v else x for v, x in args]) for p, args in eff[0]}
                assert add == gr.effect(act.effect, b, "x")[0]
                seen += 1
        assert seen > 20


def test_compiled_preconditions_match_the_general_path():
    """Preconditions with or/not/imply (the centers example's place) are compiled per
    schema; under every binding they give what the general path gives."""
    import itertools

    from tmkit_planner.bench import task as bench_task
    from tmkit_planner.task import grounding

    dom = task.load_domain_file(bench_task.family_domain("centers"))
    objs = {x: "thing" for x in ("t1", "t2", "a", "b")}
    static = frozenset({("surface", "t1"), ("surface", "t2"), ("moveable", "a"), ("moveable", "b")})
    fluent_preds = set()
    for act in dom.actions:
        fluent_preds |= grounding._effect_predicates(act.effect, set())
    gr = grounding._Grounder(lambda t: sorted(objs), {}, "x")
    compiled_seen = 0
    for act in dom.actions:
        names = {str(p.name) for p in act.parameters}
        compiled = grounding._compile_formula(act.precondition, names, {})
        assert compiled is not None
        if grounding._literal_template(act.precondition, names, {}) is None:
            compiled_seen += 1
        params = [str(p.name) for p in act.parameters]
        for combo in itertools.product(sorted(objs), repeat=len(params)):
            b = dict(zip(params, combo, strict=True))
            slow = grounding._simplify(gr.formula(act.precondition, b, "x"), static, fluent_preds)
            assert compiled(gr, b, static, fluent_preds) == slow
    assert compiled_seen == 1  # place: (or (and ...) (and (not ...) ...))
    # an implication, compiled the same way
    f = task.parse_problem_text(
        dom,
        "(define (problem p) (:domain centers) (:objects a b - thing) (:init)"
        " (:goal (imply (surface a) (and (clear b) (not (holding a))))))",
        "x",
    ).goal
    c = grounding._compile_formula(f, set(), {})
    assert c is not None
    for st in (frozenset(), frozenset({("surface", "a")})):
        assert c(gr, {}, st, fluent_preds) == grounding._simplify(gr.formula(f, {}, "x"), st, fluent_preds)
