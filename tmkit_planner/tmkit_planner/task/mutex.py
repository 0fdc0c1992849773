"""Invariants: h^2 mutex pairs of a grounded problem."""

from __future__ import annotations

from .grounded import Atom, TaskProblem, positive_atoms


def mutex_pairs(problem: TaskProblem) -> list[tuple[Atom, Atom]]:
    """Pairs of fluents never true together in a reachable state (h^2 reachability).

    Sound: negative and disjunctive preconditions are ignored (a relaxation), so a
    pair reported here is unreachable in the real problem too.  Added to the SMT
    encoding as clauses, these invariants (e.g. "a block is on one thing at a time")
    shorten the proofs that a horizon is too short by an order of magnitude.
    """
    init = set(problem.init)
    r1: set[Atom] = set(init)
    r2: set[frozenset] = {frozenset((p, q)) for p in init for q in init}
    acts = [(frozenset(positive_atoms(a.pre) or set()) - problem.static_true, a.add, a.delete) for a in problem.actions]
    changed = True
    while changed:
        changed = False
        for pre, add, delete in acts:
            if not pre <= r1 or any(frozenset((p, q)) not in r2 for p in pre for q in pre):
                continue
            for a1 in add:
                if a1 not in r1:
                    r1.add(a1)
                    changed = True
                for a2 in add:
                    k = frozenset((a1, a2))
                    if k not in r2:
                        r2.add(k)
                        changed = True
            for q in list(r1):
                if q in delete or q in add or any(frozenset((q, p)) not in r2 for p in pre):
                    continue
                for a1 in add:
                    k = frozenset((a1, q))
                    if k not in r2:
                        r2.add(k)
                        changed = True
    fl = [f for f in problem.fluents if f in r1]
    return [(p, q) for i, p in enumerate(fl) for q in fl[i + 1 :] if frozenset((p, q)) not in r2]
