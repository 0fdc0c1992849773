"""The task layer: PDDL domains and problems, grounding, and incremental SMT planning.

Modules: :mod:`.formula` (formulas as plain tuples, the lifted domain as plain data),
:mod:`.grounded` (atoms, ground actions, grounded problems), :mod:`.parsing` (PDDL text
and domain files, the domain cache), :mod:`.reader` (plain problems without the library),
:mod:`.grounding`, :mod:`.problems` (problem files, goals over a scene), :mod:`.mutex`
(h^2 invariants) and :mod:`.smt` (the planner).

PDDL domains are parsed with the ``pddl`` library (once: :func:`load_task_domain` keeps the
result in tmkit's cache), problems by :mod:`.reader` when they are plain and by the library
otherwise; this package grounds the actions over the problem's objects (typed, with static
and relaxed-reachability pruning, on plain tuples) and plans with Fast Downward, or with
Z3 the way TMKit does: the grounded problem is encoded for a
horizon (one action per step, explanatory frame axioms), solved, and the horizon
deepened while the goal is unsatisfiable.  One solver is kept for the whole
search: step constraints are added permanently, the goal at horizon h is an
assumption literal, and constraints learned from the motion layer
(:meth:`SmtPlanner.forbid`) go into the same solver, for every step, present and
future.

Supported PDDL: ``:strips``, ``:typing`` (type hierarchies), ``:negative-preconditions``,
``:disjunctive-preconditions``, ``:equality``, constants; preconditions and goals
with ``and``/``or``/``not``/``imply``/``=``/``exists``/``forall`` (expanded over the
typed objects); ``:derived`` predicates (non-recursive, replaced by their
definitions); effects that are conjunctions of literals and ``forall``; actions
without ``:precondition`` or ``:effect``; problems without ``:init``/``:objects``.
Anything else (conditional effects, object-valued functions, ...) is a
:class:`TaskError` naming the construct.
"""

from .formula import LiftedDomain
from .grounded import Atom, GroundAction, TaskError, TaskProblem, atom_of, atoms_in
from .grounding import ground
from .mutex import mutex_pairs
from .parsing import (
    bundled_domains,
    check_pddl_text,
    library_domain,
    load_domain_file,
    load_task_domain,
    parse_domain,
    parse_problem_text,
    read_domain_file,
    read_pddl_file,
    resolve_domain,
)
from .problems import check_problem_against_scene, load_problem_file, make_problem, parse_problem
from .smt import PartialState, SmtPlanner, SmtStats, TaskPlan

__all__ = [
    "Atom",
    "GroundAction",
    "LiftedDomain",
    "PartialState",
    "SmtPlanner",
    "SmtStats",
    "TaskError",
    "TaskPlan",
    "TaskProblem",
    "atom_of",
    "atoms_in",
    "bundled_domains",
    "check_pddl_text",
    "check_problem_against_scene",
    "ground",
    "library_domain",
    "load_domain_file",
    "load_problem_file",
    "load_task_domain",
    "make_problem",
    "mutex_pairs",
    "parse_domain",
    "parse_problem",
    "parse_problem_text",
    "read_domain_file",
    "read_pddl_file",
    "resolve_domain",
]
