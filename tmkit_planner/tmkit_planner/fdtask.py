"""A grounded task problem encoded for Fast Downward: as a SAS+ task directly, or as grounded PDDL.

:func:`sas_task` writes one binary variable per fluent and splits disjunctive
preconditions into several operators, so Fast Downward's translator does not run;
when a split would be too large, or the goal is disjunctive, :func:`grounded_pddl`
writes PDDL instead (fluents keep their predicates, the objects become constants,
every ground action a parameterless action).  Both compile every learned constraint
"not ``action`` in states matching ``context``" into that action's precondition.
"""

from __future__ import annotations

from collections.abc import Sequence

from pddl.logic.base import And, Formula, Imply, Not, Or
from pddl.logic.predicates import EqualTo, Predicate

from .task.model import Atom, TaskError, TaskProblem, _atom
from .task.smt import PartialState

__all__ = ["grounded_pddl", "sas_task"]


# --------------------------------------------------------------------------- grounded PDDL


def _lit(a: Atom) -> str:
    return "(" + " ".join(a) + ")"


def _fmt(f: Formula, fidx: dict[Atom, int], static_true: frozenset[Atom]) -> str | bool:
    """``f`` over the fluents (statics folded in); True/False when it is constant."""
    if isinstance(f, Predicate):
        a = _atom(f)
        if a in fidx:
            return _lit(a)
        return a in static_true
    if isinstance(f, EqualTo):
        return f.left.name == f.right.name
    if isinstance(f, Not):
        x = _fmt(f.argument, fidx, static_true)
        return (not x) if isinstance(x, bool) else f"(not {x})"
    if isinstance(f, (And, Or)):
        is_and = isinstance(f, And)
        parts = []
        for op in f.operands:
            x = _fmt(op, fidx, static_true)
            if isinstance(x, bool):
                if x != is_and:  # a false conjunct / a true disjunct decides
                    return x
                continue
            parts.append(x)
        if not parts:
            return is_and
        if len(parts) == 1:
            return parts[0]
        return f"({'and' if is_and else 'or'} {' '.join(parts)})"
    if isinstance(f, Imply):
        a = _fmt(Not(f.operands[0]), fidx, static_true)
        b = _fmt(f.operands[1], fidx, static_true)
        if a is True or b is True:
            return True
        if a is False:
            return b
        if b is False:
            return a
        return f"(or {a} {b})"
    raise TaskError(f"unsupported construct {type(f).__name__} ({f}) for Fast Downward")


def _context(state: frozenset[Atom] | PartialState, problem: TaskProblem, fidx: dict[Atom, int]) -> str | bool:
    """The conjunction a learned constraint's state stands for (True: every state)."""
    if isinstance(state, PartialState):
        true, false = state.true, state.false
    else:
        true = frozenset(state)
        false = frozenset(f for f in problem.fluents if f not in state)
    if any(a not in fidx and a not in problem.static_true for a in true) or any(
        a in problem.static_true for a in false
    ):
        return False  # asks for a fact that never holds (or one that always holds to be false): no state matches
    lits = [_lit(a) for a in sorted(true) if a in fidx]
    lits += [f"(not {_lit(a)})" for a in sorted(false) if a in fidx]
    if not lits:
        return True
    return lits[0] if len(lits) == 1 else f"(and {' '.join(lits)})"


def grounded_pddl(
    problem: TaskProblem,
    forbidden: Sequence[tuple[frozenset[Atom] | PartialState, int]] = (),
) -> tuple[str, str, list[int]]:
    """``(domain text, problem text, action index of each emitted action)``.

    ``forbidden``: learned constraints as ``(context, index into problem.actions)``.
    Emitted action ``a<k>`` is ``problem.actions[index[k]]``; actions whose
    precondition is constantly false, or that a constraint forbids everywhere,
    are left out.
    """
    fidx = {f: i for i, f in enumerate(problem.fluents)}
    extra: dict[int, list[str]] = {}
    never: set[int] = set()
    for state, ai in forbidden:
        c = _context(state, problem, fidx)
        if c is True:
            never.add(ai)
        elif c is not False:
            extra.setdefault(ai, []).append(f"(not {c})")
    acts, index = [], []
    for ai, a in enumerate(problem.actions):
        if ai in never:
            continue
        pre = _fmt(a.pre, fidx, problem.static_true)
        if pre is False:
            continue
        parts = ([] if pre is True else [pre]) + extra.get(ai, [])
        eff = [_lit(f) for f in sorted(a.add) if f in fidx]
        eff += [f"(not {_lit(f)})" for f in sorted(a.delete - a.add) if f in fidx]
        k = len(index)
        index.append(ai)
        pre_text = "(and)" if not parts else (parts[0] if len(parts) == 1 else f"(and {' '.join(parts)})")
        acts.append(f" (:action a{k}\n  :parameters ()\n  :precondition {pre_text}\n  :effect (and {' '.join(eff)}))")
    # predicates keep their names and objects (untyped constants): Fast Downward's
    # invariant synthesis then finds the mutex groups it finds in the lifted task
    arity: dict[str, int] = {}
    for f in problem.fluents:
        arity.setdefault(f[0], len(f) - 1)
    preds = " ".join("(" + " ".join([p, *(f"?x{i}" for i in range(n))]) + ")" for p, n in sorted(arity.items()))
    consts = " ".join(sorted({o for f in problem.fluents for o in f[1:]}))
    domain = (
        "(define (domain grounded)\n (:requirements :strips :negative-preconditions :disjunctive-preconditions)\n"
        + (f" (:constants {consts})\n" if consts else "")
        + f" (:predicates {preds})\n"
        + "\n".join(acts)
        + ")\n"
    )
    goal = _fmt(problem.goal, fidx, problem.static_true)
    goal_text = None if goal is False else "(and)" if goal is True else goal
    init = " ".join(_lit(f) for f in problem.fluents if f in problem.init)
    prob = (
        "(define (problem grounded-problem) (:domain grounded)\n"
        f" (:init {init})\n (:goal {goal_text if goal_text is not None else '(or)'}))\n"
    )
    return domain, prob, index


# --------------------------------------------------------------------------- SAS+ directly

#: Most operators one ground action may become (disjunctions are split).
MAX_SPLIT = 64
#: Learned contexts of up to this many literals are split into operators; longer
#: ones (a full state) become a derived variable set by one axiom.
SPLIT_LITERALS = 3

_Term = dict  # fluent index -> required value (True: holds)


def _and_dnf(a: list[_Term], b: list[_Term], limit: int) -> list[_Term] | None:
    out: list[_Term] = []
    for x in a:
        for y in b:
            if any(y.get(k, v) != v for k, v in x.items()):
                continue  # contradictory
            out.append({**x, **y})
            if len(out) > limit:
                return None
    return out


def _dnf(f: Formula, fidx: dict[Atom, int], static_true: frozenset[Atom], neg: bool, limit: int) -> list[_Term] | None:
    """Disjunctive normal form of ``f`` (negated when ``neg``) over fluent
    indices; ``[{}]`` is true, ``[]`` false; None when it would exceed ``limit`` terms."""
    if isinstance(f, Predicate):
        a = _atom(f)
        if a in fidx:
            return [{fidx[a]: not neg}]
        return [{}] if (a in static_true) != neg else []
    if isinstance(f, EqualTo):
        return [{}] if (f.left.name == f.right.name) != neg else []
    if isinstance(f, Not):
        return _dnf(f.argument, fidx, static_true, not neg, limit)
    if isinstance(f, Imply):
        return _dnf(Or(Not(f.operands[0]), f.operands[1]), fidx, static_true, neg, limit)
    if isinstance(f, (And, Or)):
        conj = isinstance(f, And) != neg
        parts = [_dnf(op, fidx, static_true, neg, limit) for op in f.operands]
        if any(p is None for p in parts):
            return None
        if conj:
            acc: list[_Term] | None = [{}]
            for p in parts:
                acc = _and_dnf(acc, p, limit)  # type: ignore[arg-type]
                if acc is None:
                    return None
            return acc
        out = [t for p in parts for t in p]  # type: ignore[union-attr]
        return out if len(out) <= limit else None
    raise TaskError(f"unsupported construct {type(f).__name__} ({f}) for Fast Downward")


def sas_task(
    problem: TaskProblem,
    forbidden: Sequence[tuple[frozenset[Atom] | PartialState, int]] = (),
    limit: int = MAX_SPLIT,
) -> tuple[str, list[int]] | None:
    """The problem as a Fast Downward SAS+ task (one binary variable per fluent),
    learned constraints compiled into the operators' preconditions, and the
    action index of each operator; None when a precondition or the goal needs
    more than ``limit`` operators or a disjunctive goal (then
    :func:`grounded_pddl` and Fast Downward's translator are used instead)."""
    fidx = {f: i for i, f in enumerate(problem.fluents)}
    st = problem.static_true
    goal = _dnf(problem.goal, fidx, st, False, limit)
    if goal is None or len(goal) > 1:
        return None
    ctx: dict[int, list[list[tuple[int, bool]]]] = {}
    # contexts of more than SPLIT_LITERALS literals (a full state, typically), and
    # those that would split an action into more than ``limit`` operators, become
    # derived variables: an axiom sets "context j holds", the action requires it not to
    axioms: list[list[tuple[int, bool]]] = []
    blocked: dict[int, list[int]] = {}
    for state, ai in forbidden:
        if isinstance(state, PartialState):
            true, false = state.true, state.false
        else:
            true = frozenset(state)
            false = frozenset(f for f in problem.fluents if f not in state)
        if any(a not in fidx and a not in st for a in true) or any(a in st for a in false):
            continue  # matches no state
        lits = sorted([(fidx[a], True) for a in true if a in fidx] + [(fidx[a], False) for a in false if a in fidx])
        ctx.setdefault(ai, []).append(lits)  # type: ignore[arg-type]
    ops, index = [], []
    for ai, a in enumerate(problem.actions):
        terms = _dnf(a.pre, fidx, st, False, limit)
        if terms is None:
            return None
        for lits in ctx.get(ai, []):
            if len(lits) <= SPLIT_LITERALS:
                # not (l1 and ... and lk) = (not l1) or ... or (not lk); false when k = 0
                split = _and_dnf(terms, [{v: not val} for v, val in lits], limit)
                if split is not None:
                    terms = split
                    continue
            blocked.setdefault(ai, []).append(len(axioms))
            axioms.append(lits)
        if not terms:
            continue
        post = {fidx[f]: 0 for f in a.add if f in fidx}
        for f in a.delete:
            if f in fidx and fidx[f] not in post:
                post[fidx[f]] = 1
        name = " ".join([a.name, *a.args]) if a.args else a.name
        n_fl = len(problem.fluents)
        for t in terms:
            prevail = [(v, 0 if val else 1) for v, val in sorted(t.items()) if v not in post]
            prevail += [(n_fl + j, 1) for j in blocked.get(ai, [])]  # the derived "context j" is false
            effs = [(v, (0 if t[v] else 1) if v in t else -1, post[v]) for v in sorted(post)]
            lines = [f"begin_operator\n{name} {len(index)}\n{len(prevail)}"]
            lines += [f"{v} {x}" for v, x in prevail]
            lines.append(str(len(effs)))
            lines += [f"0 {v} {pre} {nv}" for v, pre, nv in effs]
            lines.append("1\nend_operator")
            ops.append("\n".join(lines))
            index.append(ai)
    n = len(problem.fluents)
    out = ["begin_version\n3\nend_version\nbegin_metric\n0\nend_metric", str(n + len(axioms))]
    for i, f in enumerate(problem.fluents):
        text = f"{f[0]}({', '.join(f[1:])})"
        out.append(f"begin_variable\nvar{i}\n-1\n2\nAtom {text}\nNegatedAtom {text}\nend_variable")
    for j in range(len(axioms)):  # derived, axiom layer 0, default value 1 (false)
        out.append(
            f"begin_variable\nctx{j}\n0\n2\nAtom learned-context-{j}()\nNegatedAtom learned-context-{j}()\nend_variable"
        )
    out.append("0")  # mutex groups (none given; the search does not need them)
    init_vals = ["0" if f in problem.init else "1" for f in problem.fluents] + ["1"] * len(axioms)
    out.append("begin_state\n" + "\n".join(init_vals) + "\nend_state")
    g = sorted(goal[0].items()) if goal else []
    if not goal:  # unsatisfiable goal: a goal on a variable no operator changes, opposite to the start
        return None
    out.append(f"begin_goal\n{len(g)}\n" + "".join(f"{v} {0 if val else 1}\n" for v, val in g) + "end_goal")
    out.append(str(len(ops)))
    out.extend(ops)
    out.append(str(len(axioms)))
    for j, lits in enumerate(axioms):
        body = "\n".join(f"{v} {0 if val else 1}" for v, val in lits)
        out.append(f"begin_rule\n{len(lits)}\n{body}\n{n + j} 1 0\nend_rule")
    return "\n".join(out) + "\n", index
