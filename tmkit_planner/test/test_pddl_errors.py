"""Every PDDL parse error names its place: file:line:col."""

from __future__ import annotations

import re

import pytest

from tmkit_planner import task

LOCATED = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):(?P<col>\d+): ")


def where(e: Exception) -> tuple[int, int]:
    m = LOCATED.match(str(e))
    assert m, f"not located: {e}"
    return int(m["line"]), int(m["col"])


# TMKit's older blocks domains carry keys of their own in an action (here one of them, in
# the layout those files use); the pddl grammar has no place for them.
OLD_STYLE = """; four-operator blocks world, with a key the PDDL grammar lacks
(define (domain old-blocks)
  (:predicates (on ?x ?y) (ontable ?x) (clear ?x) (handempty) (holding ?x))
  (:action lose
           :parameters (?x)
           :precondition (holding ?x)
           :uncontrollable t
           :effect (and (not (holding ?x)) (clear ?x) (handempty) (ontable ?x))))
"""


@pytest.mark.parametrize(
    "text,line,col,fragment",
    [
        ("", 1, 1, "the PDDL domain is empty"),
        ("  \n\n", 1, 1, "the PDDL domain is empty"),
        ("; just a comment\n", 1, 1, "only comments"),
        ("(define (domain x)\x00\x01)", 1, 19, "control character U+0000"),
        (OLD_STYLE, 7, 12, "unexpected ':uncontrollable'"),
        ("(define (domain x) (:predicates (p))", 1, 37, "unexpected end of file"),
        ("(define (domain x)\n  (:predicates (p)))\n)", 3, 1, "unexpected ')'"),
        ("hello", 1, 1, "unexpected 'hello'"),
        ("(define (domain x) (:requirements :teleport) (:predicates (p)))", 1, 35, "unexpected ':teleport'"),
        ("(define (domain x) (:requirements :typing) (:types a)\n (:predicates (p ?x - zz)))", 2, 23, "zz"),
    ],
)
def test_domain_errors_are_located(text, line, col, fragment):
    with pytest.raises(task.TaskError) as info:
        task.parse_domain(text, "d.pddl")
    assert str(info.value).startswith("d.pddl:")
    assert where(info.value) == (line, col), str(info.value)
    assert fragment in str(info.value)


def test_a_filled_action_part_does_not_shift_columns():
    # an action without :precondition gets an empty one inserted before the library sees it
    text = "(define (domain x) (:predicates (p))\n (:action a :parameters () :effect (p) :bogus 1))"
    with pytest.raises(task.TaskError) as info:
        task.parse_domain(text, "d.pddl")
    assert where(info.value) == (2, 40) and "':bogus'" in str(info.value)


@pytest.mark.parametrize(
    "content,line,col,fragment",
    [
        (b"", 1, 1, "empty"),
        (b"\x7fELF\x02\x01\x01\x00\x00", 1, 1, "control character U+007F"),
        (b"(define (domain x))\n\xc3\x28", 2, 1, "not UTF-8 text"),
    ],
)
def test_empty_and_binary_domain_files_are_located(tmp_path, content, line, col, fragment):
    p = tmp_path / "bad.pddl"
    p.write_bytes(content)
    with pytest.raises(task.TaskError) as info:
        task.load_domain_file(str(p))
    assert str(info.value).startswith(f"{p}:{line}:{col}: ") and fragment in str(info.value)


def test_problem_errors_are_located(tmp_path):
    dom = task.parse_domain(
        "(define (domain x) (:predicates (p ?a))"
        " (:action a :parameters (?a) :precondition (p ?a) :effect (not (p ?a))))"
    )
    p = tmp_path / "prob.pddl"
    p.write_text(
        "(define (problem q) (:domain x)\n (:objects o)\n (:init (p o))\n (:goal (and (p o)))", encoding="utf-8"
    )
    with pytest.raises(task.TaskError) as info:
        task.load_problem_file(dom, str(p))
    assert where(info.value) == (4, 21) and "unexpected end of file" in str(info.value)
    p.write_bytes(b"")
    with pytest.raises(task.TaskError, match=r":1:1: the PDDL problem is empty"):
        task.load_problem_file(dom, str(p))
