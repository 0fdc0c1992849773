"""The plain problem reader and the domain cache: what they give is what the ``pddl`` library
gives, on many generated problems; what they do not take goes to the library."""

from __future__ import annotations

import os
import random
import re
import shutil
import stat
import tempfile
import warnings
from pathlib import Path

import pytest

from tmkit_planner import files, task
from tmkit_planner.bench import task as bench
from tmkit_planner.task import formula, grounding
from tmkit_planner.task.reader import read_problem


def _domains():
    return {f: task.load_domain_file(bench.family_domain(f)) for f in ("on", "tm-blocks", "centers")}


DOMAINS = _domains()


def _variant(text: str, rng: random.Random) -> str:
    """The same problem written another way: comments, line breaks, spacing, requirements."""
    k = rng.randrange(5)
    if k == 0:
        text = text.replace(" (:init", " ; the start\n (:init").replace("(:goal", "(:goal ; what we want\n")
    elif k == 1:
        text = re.sub(r" ", lambda m: rng.choice([" ", "  ", "\n ", "\t"]), text)
    elif k == 2:
        text = text.replace("(:objects", "(:requirements :typing)\n (:objects", 1)
    elif k == 3:
        text = text.replace("(:goal (and ", "(:goal (and (and) ", 1)
    return text


def _goal_variant(family: str, text: str, rng: random.Random) -> str:
    """Goals with or, not, imply, = and single conjunctions."""
    m = re.search(r"\(:goal \(and (.*)\)\)\)\s*$", text, re.S)
    if m is None:
        return text
    atoms = re.findall(r"\([^()]+\)", m.group(1))
    if len(atoms) < 2:
        return text
    a, b = atoms[0], atoms[1]
    objs = re.findall(r"\b([bol]\d+|s\d+)\b", text)
    x = objs[0]
    goal = rng.choice(
        [
            f"(or {a} {b})",
            f"(and {a} (not {b}))",
            f"(imply {a} {b})",
            f"(and {a} (or {b} (= {x} {x})))",
            f"(and {a})",
            f"(and (and {a} {b}) {a})",
            f"(not (not {a}))",
        ]
    )
    return text[: m.start()] + f"(:goal {goal}))\n"


def _library(dom, text: str):
    prob = task.parse_problem_text(dom, text, "p.pddl")
    objects = {str(o.name): task.grounded.single_type(o.type_tags, "x", "p.pddl") for o in prob.objects}
    return objects, {task.atom_of(x) for x in prob.init}, formula.lift(prob.goal)


def _ground_key(p: task.TaskProblem):
    acts = sorted((a.name, a.args, a.pre, tuple(sorted(a.add)), tuple(sorted(a.delete))) for a in p.actions)
    return acts, p.fluents, sorted(p.init), p.goal, sorted(p.static_true), sorted(p.objects.items())


@pytest.mark.parametrize("family", bench.FAMILIES)
def test_the_plain_reader_reads_generated_problems_as_the_library_does(family):
    dom = DOMAINS["on" if family in bench.BLOCKS_GOALS else family]
    lifted = formula.lifted_domain(dom)
    reqs = {r if r.startswith(":") else f":{r}" for r in lifted.requirements}
    rng = random.Random(7)
    seen = 0
    for n in (2, 3, 5, 8, 13):
        for seed in range(4):
            base = bench.family_problem(family, n, seed)
            for text in (base, _variant(base, rng), _goal_variant(family, base, rng)):
                ours = read_problem(text, lifted.name, reqs, typing=":typing" in reqs)
                assert ours is not None, text
                objects, init, goal = ours
                lib_objects, lib_init, lib_goal = _library(dom, text)
                assert objects == lib_objects
                assert set(init) == lib_init
                assert goal == lib_goal, text
                # grounded the same, whichever read it
                plain = task.parse_problem(dom, text, "p.pddl")
                prob = task.parse_problem_text(dom, text, "p.pddl")
                init_atoms = [task.atom_of(x) for x in prob.init]
                library = grounding.ground(dom, lib_objects, init_atoms, prob.goal, "p.pddl")
                assert _ground_key(plain) == _ground_key(library)
                seen += 1
    assert seen == 60


@pytest.mark.parametrize(
    "text",
    [
        "(define (problem p) (:domain blocks) (:objects a - block) (:init (clear a))"
        " (:goal (exists (?x - block) (clear ?x))))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init (clear a)) (:goal (clear ?x)))",
        "(define (problem p) (:domain other) (:objects a - block) (:init) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:init) (:objects a - block) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:objects a a - block) (:init) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:objects and - block) (:init) (:goal (clear and)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init (not (clear a))) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init (= (f a) 1)) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal (clear a)) (:metric minimize (t)))",
        "(define (problem p) (:domain blocks) (:requirements :fluents) (:objects a) (:init) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal (clear a))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal (clear a))))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal (clear a)) )extra",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal (clear 1a)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:GOAL (clear a)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal (clear \u00e4)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal (clear a\x01)))",
        "(define (problem p) (:domain blocks) (:objects a -) (:init) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:objects a - (either block)) (:init) (:goal (clear a)))",
        "(define (problem p) (:domain blocks) (:objects a - block) (:init) (:goal))",
        "",
    ],
)
def test_what_the_plain_reader_does_not_take_goes_to_the_library(text):
    dom = DOMAINS["on"]
    assert read_problem(text, "blocks", {":strips", ":typing"}) is None
    try:
        lib = task.parse_problem(dom, text, "p.pddl")
    except task.TaskError as e:  # located, as the library's path reports it
        assert str(e).startswith("p.pddl:"), str(e)
    else:
        assert lib.goal is not None


@pytest.fixture
def cache(monkeypatch):
    """A cache directory whose whole chain only this user can write to (pytest's tmp_path lies
    under the world-writable /tmp, which the cache refuses)."""
    base = os.path.join(os.path.expanduser("~"), ".cache")
    os.makedirs(base, mode=0o700, exist_ok=True)
    try:
        files.open_trusted_dir(base)
    except files.UntrustedPath as e:
        pytest.skip(f"no private directory to test in: {e}")
    d = tempfile.mkdtemp(prefix="tmkit-test-", dir=base)
    monkeypatch.setenv("TMKIT_CACHE_DIR", d)
    assert files.cache_dir() == d
    yield Path(d)
    shutil.rmtree(d, ignore_errors=True)


def _same(a: formula.LiftedDomain, b: formula.LiftedDomain) -> None:
    assert (a.name, a.requirements, a.types, a.constants, a.predicates, a.derived, a.actions) == (
        b.name,
        b.requirements,
        b.types,
        b.constants,
        b.predicates,
        b.derived,
        b.actions,
    )


@pytest.mark.parametrize("family", ["on", "tm-blocks", "centers"])
def test_a_domain_is_parsed_once_then_read_from_the_cache(family, cache):
    path = bench.family_domain(family)
    first = task.load_task_domain(path)
    assert first.library is not None  # parsed by the library
    (stored,) = list(cache.iterdir())
    assert stored.name.startswith("pddl-domain-") and stat.S_IMODE(stored.stat().st_mode) == 0o600
    again = task.load_task_domain(path)
    assert again.library is None  # read from the cache: no library parse
    _same(first, again)
    _same(again, formula.lifted_domain(task.load_domain_file(path)))
    from pddl.formatter import domain_to_string

    assert again.fd_text == domain_to_string(task.load_domain_file(path))
    # a problem grounds the same over either, and the library's domain is there when needed
    text = bench.family_problem(family, 5, 1)
    assert _ground_key(task.parse_problem(again, text, "p.pddl")) == _ground_key(
        task.parse_problem(task.load_domain_file(path), text, "p.pddl")
    )
    quantified = "(define (problem q) (:domain blocks) (:objects a b - block) (:init (clear a) (clear b) (ontable a)"
    quantified += " (ontable b) (handempty)) (:goal (exists (?x - block) (holding ?x))))"
    if family == "on":
        assert task.parse_problem(again, quantified, "q.pddl").goal[0] == formula.OR
        assert again.library is not None


def test_a_changed_domain_or_an_untrusted_cache_file_means_a_parse(cache, tmp_path):
    path = tmp_path / "d.pddl"
    with open(bench.family_domain("on"), encoding="utf-8") as f:
        text = f.read()
    path.write_text(text)
    task.load_task_domain(str(path))
    assert task.load_task_domain(str(path)).library is None
    path.write_text(text.replace("(handempty)", "(handempty) (spare)", 1))
    changed = task.load_task_domain(str(path))
    assert changed.library is not None and "spare" in changed.predicates
    assert len(list(cache.iterdir())) == 2
    for f in cache.iterdir():
        os.chmod(f, 0o666)  # others may write it: never read
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert task.load_task_domain(str(path)).library is not None
    assert any(issubclass(x.category, files.CacheWarning) for x in w)
    # a file of another layout, or with another key, is parsed anew
    for f in cache.iterdir():
        os.chmod(f, 0o600)
        f.write_text('{"key": "x", "domain": {}}')
    assert task.load_task_domain(str(path)).library is not None


def test_a_broken_domain_is_reported_by_the_library_and_never_cached(cache, tmp_path):
    path = tmp_path / "bad.pddl"
    path.write_text("(define (domain x) (:predicates (p)) (:action a :parameters () :effect (p))")
    for _ in range(2):
        with pytest.raises(task.TaskError, match=r"bad.pddl:1:76: cannot parse the PDDL domain"):
            task.load_task_domain(str(path))
    assert list(cache.iterdir()) == [] or all(not f.name.startswith("pddl-domain-") for f in cache.iterdir())
