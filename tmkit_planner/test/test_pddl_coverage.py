"""PDDL constructs TMKit's domains use: actions without precondition/effect, goal-only
problems, :derived, exists/forall, domains without :requirements, and clear errors
for what the parser cannot take."""

from __future__ import annotations

import pytest

from tmkit_planner import task

LIGHT_DOMAIN = """; stacking only while a light is on; two actions without a :precondition
(define (domain lit-blocks)
  (:requirements :typing :negative-preconditions)
  (:types block)
  (:predicates (on ?x - block ?y - block) (ontable ?x - block) (clear ?x - block)
               (holding ?x - block) (handempty) (light))
  (:action light-on  :parameters () :effect (light))
  (:action light-off :parameters () :effect (not (light)))
  (:action idle :parameters ())
  (:action pick-up :parameters (?x - block)
    :precondition (and (light) (clear ?x) (ontable ?x) (handempty))
    :effect (and (holding ?x) (not (ontable ?x)) (not (clear ?x)) (not (handempty))))
  (:action stack :parameters (?x - block ?y - block)
    :precondition (and (light) (holding ?x) (clear ?y))
    :effect (and (on ?x ?y) (clear ?x) (handempty) (not (holding ?x)) (not (clear ?y)))))
"""

GOAL_ONLY = """(define (problem lights-out)
  (:domain lit-blocks)
  (:goal (and (on a b) (not (light)))))
"""


def _plan(prob: task.TaskProblem, max_horizon: int = 12) -> list[str]:
    res = task.SmtPlanner(prob, max_horizon=max_horizon).next_plan()
    assert res is not None
    state = prob.init
    for a in res.actions:  # every step applicable, and the goal holds at the end
        state = prob.apply(state, a)
    assert prob.holds(prob.goal, state)
    return [str(a) for a in res.actions]


def test_actions_without_precondition_or_effect_and_a_goal_only_problem():
    dom = task.parse_domain(LIGHT_DOMAIN, "lit.pddl")
    acts = {str(a.name): a for a in dom.actions}
    assert set(acts) == {"light-on", "light-off", "idle", "pick-up", "stack"}
    prob = task.parse_problem_text(dom, GOAL_ONLY, "goal.pddl")  # no :objects, no :init
    assert len(prob.init) == 0 and len(prob.objects) == 0
    # the scene supplies the objects and the facts
    objects = {"a": "block", "b": "block"}
    init = {("ontable", "a"), ("ontable", "b"), ("clear", "a"), ("clear", "b"), ("handempty",)}
    grounded = task.ground(dom, objects, init, prob.goal, filename="goal.pddl")
    assert _plan(grounded) == ["(light-on)", "(pick-up a)", "(stack a b)", "(light-off)"]


def test_goal_only_problem_without_objects_names_the_unknown_object():
    dom = task.parse_domain(LIGHT_DOMAIN, "lit.pddl")
    with pytest.raises(task.TaskError, match=r"goal.pddl: :goal: unknown object 'a' in \(on a b\)"):
        task.parse_problem(dom, GOAL_ONLY, "goal.pddl")


DERIVED_DOMAIN = """(define (domain derived-blocks)
  (:requirements :typing :derived-predicates :existential-preconditions :universal-preconditions
                 :negative-preconditions :disjunctive-preconditions :equality)
  (:types thing - object block - thing)
  (:constants table - thing)
  (:predicates (on ?x - block ?y - thing) (painted ?x - block))
  (:derived (free ?x - thing) (or (= ?x table) (not (exists (?y - block) (on ?y ?x)))))
  (:derived (movable ?x - block) (free ?x))
  (:action move :parameters (?x - block ?to - thing)
    :precondition (and (movable ?x) (free ?to) (not (= ?x ?to)))
    :effect (and (forall (?z - thing) (not (on ?x ?z))) (on ?x ?to)))
  (:action paint-all :parameters ()
    :precondition (forall (?b - block) (on ?b table))
    :effect (forall (?b - block) (painted ?b))))
"""


def test_derived_predicates_exists_forall_in_preconditions_effects_and_goals():
    dom = task.parse_domain(DERIVED_DOMAIN, "derived.pddl")
    objects = {"a": "block", "b": "block", "c": "block"}
    init = {("on", "c", "a"), ("on", "a", "table"), ("on", "b", "table")}
    # the Sussman anomaly with a derived 'free'
    prob = task.make_problem(dom, objects, init, "(and (on a b) (on b c))")
    plan = _plan(prob)
    assert plan == ["(move c table)", "(move b c)", "(move a b)"]
    # forall in a precondition and in an effect; exists in the goal
    prob2 = task.make_problem(dom, objects, init, "(and (painted a) (exists (?x - block) (on ?x a)))")
    plan2 = _plan(prob2)
    assert plan2[:2] == ["(move c table)", "(paint-all)"] and len(plan2) == 3
    # forall in a goal
    prob3 = task.make_problem(dom, objects, init, "(forall (?x - block) (on ?x table))")
    assert _plan(prob3) == ["(move c table)"]


def test_recursive_derived_predicate_is_refused():
    text = DERIVED_DOMAIN.replace(
        "(:derived (movable ?x - block) (free ?x))", "(:derived (movable ?x - block) (movable ?x))"
    )
    dom = task.parse_domain(text, "rec.pddl")
    with pytest.raises(task.TaskError, match="recursive :derived predicate 'movable'"):
        task.make_problem(dom, {"a": "block"}, set(), "(on a table)")


def test_object_valued_functions_are_refused_with_their_place():
    text = """(define (domain linear)
  (:requirements :typing)
  (:types location block - object)
  (:functions (position ?b - block) - location)
  (:action noop :parameters ()))"""
    with pytest.raises(task.TaskError) as ei:
        task.parse_domain(text, "linear.pddl")
    msg = str(ei.value)
    assert msg.startswith("linear.pddl:4:39: object-valued :functions (a function of type 'location')")
    assert "as a predicate" in msg


def test_conditional_effects_are_refused_naming_the_action():
    text = """(define (domain c) (:requirements :conditional-effects) (:predicates (p) (q))
      (:action a :parameters () :effect (when (p) (q))))"""
    with pytest.raises(task.TaskError, match=r"^c.pddl: action 'a': conditional effect"):
        task.parse_domain(text, "c.pddl")


def test_domain_without_requirements_takes_a_goal_formula():
    text = """(define (domain blocks)
  (:predicates (on ?x ?y) (ontable ?x) (clear ?x) (handempty) (holding ?x))
  (:action pick-up :parameters (?x)
    :precondition (and (clear ?x) (ontable ?x) (handempty))
    :effect (and (not (ontable ?x)) (not (clear ?x)) (not (handempty)) (holding ?x)))
  (:action stack :parameters (?x ?y)
    :precondition (and (holding ?x) (clear ?y))
    :effect (and (not (holding ?x)) (not (clear ?y)) (clear ?x) (handempty) (on ?x ?y))))"""
    dom = task.parse_domain(text, "untyped.pddl")
    assert not dom.requirements
    objects = {"a": "object", "b": "object"}
    init = {("ontable", "a"), ("ontable", "b"), ("clear", "a"), ("clear", "b"), ("handempty",)}
    prob = task.make_problem(dom, objects, init, "(on a b)")
    assert _plan(prob) == ["(pick-up a)", "(stack a b)"]
    # a goal error still points at the goal text, not at the problem built around it
    with pytest.raises(task.TaskError, match="cannot parse the goal formula"):
        task.make_problem(dom, objects, init, "(on a b")


def test_quantified_goal_in_a_problem_file():
    dom = task.parse_domain(DERIVED_DOMAIN, "derived.pddl")
    text = """(define (problem all-down) (:domain derived-blocks)
      (:objects a b c - block)
      (:init (on c a) (on a table) (on b table))
      ; every block on the table, and some block painted
      (:goal (and (forall (?x - block) (on ?x table)) (exists (?y - block) (painted ?y)))))"""
    prob = task.parse_problem(dom, text, "all-down.pddl")
    assert _plan(prob) == ["(move c table)", "(paint-all)"]
