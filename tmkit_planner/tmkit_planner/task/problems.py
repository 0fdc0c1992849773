"""Problems: PDDL problem text and files, goals over a scene's objects, problems checked against a scene."""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

from .formula import LiftedDomain, lifted_domain
from .grounded import Atom, TaskError, TaskProblem, atom_of, atom_text, object_list, single_type
from .grounding import ground
from .parsing import library_domain, parse_problem_text, read_pddl_file, requirements_text
from .reader import read_problem

if TYPE_CHECKING:
    from pddl.core import Domain, Problem


def parse_problem(domain: Domain | LiftedDomain, text: str, filename: str = "<problem>") -> TaskProblem:
    """Parse and ground a PDDL problem for ``domain`` (the ``pddl`` library's domain, or a
    :class:`.formula.LiftedDomain` from :func:`.parsing.load_task_domain`).

    A plain problem (:mod:`.reader`) is read without the library; every other one, and every
    one with an error, by the library (its errors located in the file)."""
    lifted = lifted_domain(domain)
    reqs = {r if r.startswith(":") else f":{r}" for r in lifted.requirements}
    plain = read_problem(text, lifted.name, reqs, typing=":typing" in reqs)
    if plain is not None:
        objects, init, goal = plain
        return ground(domain, objects, init, goal, filename=filename)
    lib = library_domain(domain)
    prob = parse_problem_text(lib, text, filename)
    if prob.domain_name and str(prob.domain_name) != str(lib.name):
        raise TaskError(f"{filename}: problem is for domain '{prob.domain_name}', not '{lib.name}'")
    objects = {str(o.name): single_type(o.type_tags, f"object {o.name}", filename) for o in prob.objects}
    from pddl.logic.predicates import Predicate

    init: list[Atom] = []
    for x in prob.init:
        if not isinstance(x, Predicate):
            raise TaskError(f"{filename}: :init element {x} is not supported (only atoms)")
        init.append(atom_of(x))
    if prob.goal is None:
        raise TaskError(f"{filename}: problem has no :goal")
    return ground(domain, objects, init, prob.goal, filename=filename)


def load_problem_file(domain: Domain | LiftedDomain, path: str) -> TaskProblem:
    """Parse and ground a PDDL problem file (read within its bounds, :func:`read_pddl_file`)."""
    return parse_problem(domain, read_pddl_file(path, "PDDL problem"), filename=path)


_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")


def make_problem(
    domain: Domain,
    objects: Mapping[str, str],
    init: Iterable[Atom],
    goal_text: str,
    filename: str = "<goal>",
) -> TaskProblem:
    """Ground a problem whose objects and initial state come from a scene and whose goal is a formula."""
    for name in objects:
        if not _NAME_RE.match(name):
            raise TaskError(f"{filename}: object name '{name}' is not a PDDL name")
    goal_text = goal_text.strip()
    if not goal_text:
        raise TaskError(f"{filename}: the goal is empty")
    if not goal_text.startswith("("):
        raise TaskError(f"{filename}: the goal must be a PDDL formula in parentheses, got {goal_text!r}")
    if all(t == "object" for t in objects.values()):
        decl = " ".join(objects)  # an untyped domain takes no '- object'
    else:
        decl = " ".join(f"{o} - {t}" for o, t in objects.items())
    reqs = requirements_text(domain)
    # a domain without :requirements gets none here either (an empty list does not parse);
    # the goal stays on line 5 for the error positions below
    text = (
        f"(define (problem goal) (:domain {domain.name})\n"
        + (f" (:requirements {reqs})\n" if reqs else "\n")
        + f" (:objects {decl})\n (:init)\n (:goal {goal_text}))"
    )
    try:
        prob = parse_problem_text(domain, text, filename, objects)
    except TaskError as e:
        # point at the goal text (it starts on line 5, column 9), not at the problem wrapped around it
        def at_goal(m: re.Match) -> str:
            line, col = int(m.group(1)), int(m.group(2))
            if line < 5:
                return f"{filename}:1:1:"
            last = goal_text.split("\n")[-1]
            end = len(last) + 1 + (8 if "\n" not in goal_text else 0)  # just after the goal: what the wrapper adds
            if line >= 5 + goal_text.count("\n") and col > end:  # is not the user's to fix
                line, col = 5 + goal_text.count("\n"), end
            return f"{filename}:{line - 4}:{max(1, col - 8) if line == 5 else col}:"

        msg = re.sub(r"^" + re.escape(filename) + r":(\d+):(\d+):", at_goal, str(e)).replace(
            "cannot parse the PDDL problem", "cannot parse the goal formula"
        )
        raise TaskError(msg) from None
    return ground(domain, objects, init, prob.goal, filename=filename)


def check_problem_against_scene(
    problem: Problem,
    objects: Mapping[str, str],
    init: Iterable[Atom],
    filename: str = "<problem>",
    hint: str = "",
) -> None:
    """A PDDL problem given together with a scene: its :objects and :init must fit.

    With a scene the objects and the initial state come from the scene (its
    frames and the start configuration).  A problem may leave out :objects and
    :init (its goal is used); when it gives them, every object must be one of
    the scene's, and the :init must be the scene's initial state exactly --
    anything else is refused here, never dropped silently.
    """
    declared = {str(o.name): single_type(o.type_tags, f"object {o.name}", filename) for o in problem.objects}
    unknown = sorted(o for o in declared if o not in objects)
    if unknown:
        raise TaskError(
            f"{filename}: :objects names {', '.join(repr(u) for u in unknown)}, not in the scene "
            f"(scene objects: {object_list(objects)}). With a scene, the objects come from it: "
            f"leave out :objects or use the scene's names{hint}"
        )
    from pddl.logic.predicates import Predicate

    given: set[Atom] = set()
    for x in problem.init:
        if not isinstance(x, Predicate):
            raise TaskError(f"{filename}: :init element {x} is not supported (only atoms)")
        given.add(atom_of(x))
    if not given:
        return
    scene_init = set(init)
    key = lambda a: (a[0] == "clear", a)  # noqa: E731 - the telling atoms first
    only_problem = sorted(given - scene_init, key=key)
    only_scene = sorted(scene_init - given, key=key)
    if only_problem or only_scene:

        def show(atoms: list[Atom]) -> str:
            s = " ".join(atom_text(a) for a in atoms[:6])
            return s + (f" ... ({len(atoms)} in all)" if len(atoms) > 6 else "")

        parts = []
        if only_problem:
            parts.append(f"true in :init but not in the scene: {show(only_problem)}")
        if only_scene:
            parts.append(f"true in the scene but not in :init: {show(only_scene)}")
        raise TaskError(
            f"{filename}: the problem's :init is not the scene's initial state ({'; '.join(parts)}). "
            "With a scene, the initial state comes from the scene: leave out :init (the goal is used), "
            f"or change the scene so that it holds{hint}"
        )
