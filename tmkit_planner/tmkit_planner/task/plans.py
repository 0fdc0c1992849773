"""Plans over a grounded problem: checking them (every step applicable, no learned
constraint broken, the goal reached) and making them shorter by greedy action
elimination (Nakhost & Mueller 2010: drop an action and every later one that no longer
applies, keep the cut when the goal is still reached)."""

from __future__ import annotations

from collections.abc import Sequence

from .formula import AND, NOT, Formula
from .grounded import Atom, GroundAction, TaskProblem
from .smt import PartialState

Forbidden = Sequence[tuple[frozenset[Atom] | PartialState, int]]


def _literals(f: Formula) -> tuple[frozenset[Atom], frozenset[Atom]] | None:
    """(atoms that must hold, atoms that must not) of a conjunction of literals; None otherwise."""
    pos: set[Atom] = set()
    neg: set[Atom] = set()
    parts = f[1:] if f[0] == AND else (f,)
    for x in parts:
        if type(x[0]) is str:
            pos.add(x)
        elif x[0] == NOT and type(x[1][0]) is str:
            neg.add(x[1])
        else:
            return None
    return frozenset(pos), frozenset(neg)


class PlanChecker:
    """Fast applicability tests for one problem and a list of learned constraints."""

    def __init__(self, problem: TaskProblem, forbidden: Forbidden = ()):
        self.problem = problem
        self._lits: dict[int, tuple[frozenset[Atom], frozenset[Atom]] | None] = {}
        self._index = {id(a): i for i, a in enumerate(problem.actions)}
        self._forbidden: dict[int, list[frozenset[Atom] | PartialState]] = {}
        fl = frozenset(problem.fluents)
        for state, ai in forbidden:
            if not isinstance(state, PartialState):
                state = frozenset(state) & fl
            self._forbidden.setdefault(ai, []).append(state)

    def applicable(self, action: GroundAction, state: frozenset[Atom]) -> bool:
        """Precondition holds and no learned constraint forbids ``action`` in ``state``."""
        key = id(action)
        if key not in self._lits:
            lits = _literals(action.pre)
            if lits is not None:  # static atoms always hold; the grounding dropped the false ones
                lits = (lits[0] - self.problem.static_true, lits[1])
            self._lits[key] = lits
        lits = self._lits[key]
        if lits is None:
            if not self.problem.holds(action.pre, state):
                return False
        elif not (lits[0] <= state and lits[1].isdisjoint(state)):
            return False
        for ctx in self._forbidden.get(self._index.get(key, -1), ()):
            if isinstance(ctx, PartialState):
                if ctx.true <= state and ctx.false.isdisjoint(state):
                    return False
            elif ctx == state:
                return False
        return True

    def states(self, actions: Sequence[GroundAction]) -> list[frozenset[Atom]] | None:
        """The states along ``actions`` from the initial state, or None when a step does not
        apply (or is forbidden) or the goal does not hold at the end."""
        s = self.problem.init
        out = [s]
        for a in actions:
            if not self.applicable(a, s):
                return None
            s = (s - a.delete) | a.add
            out.append(s)
        return out if self.problem.holds(self.problem.goal, s) else None

    def shorten(self, actions: Sequence[GroundAction]) -> list[GroundAction]:
        """Greedy action elimination: the plan with every removable action removed (a
        valid plan stays valid; learned constraints stay respected)."""
        plan = list(actions)
        states = self.states(plan)
        if states is None:
            return plan
        goal, holds = self.problem.goal, self.problem.holds
        i = 0
        while i < len(plan):
            s = states[i]
            kept: list[GroundAction] = []
            for a in plan[i + 1 :]:
                if self.applicable(a, s):
                    s = (s - a.delete) | a.add
                    kept.append(a)
            if holds(goal, s):
                plan = plan[:i] + kept
                states = states[: i + 1]
                for a in kept:
                    states.append((states[-1] - a.delete) | a.add)
            else:
                i += 1
        return plan
