"""A grounded task problem encoded for Fast Downward: as a SAS+ task directly, or as grounded PDDL.

:func:`sas_task` writes one binary variable per fluent and splits disjunctive
preconditions into several operators, so Fast Downward's translator does not run;
when a split would be too large, or the goal is disjunctive, :func:`grounded_pddl`
writes PDDL instead (fluents keep their predicates, the objects become constants,
every ground action a parameterless action).  Both compile every learned constraint
"not ``action`` in states matching ``context``" into that action's precondition.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import os
import sys
import threading
import types
from collections.abc import Sequence

from .formula import AND, EQ, IMPLY, NOT, OR, Formula, lifted_domain
from .formula import text as formula_text
from .grounded import Atom, TaskError, TaskProblem, no_gc
from .smt import PartialState

__all__ = ["grounded_pddl", "sas_task"]


# --------------------------------------------------------------------------- grounded PDDL


def _lit(a: Atom) -> str:
    return "(" + " ".join(a) + ")"


def _fmt(f: Formula, fidx: dict[Atom, int], static_true: frozenset[Atom]) -> str | bool:
    """``f`` over the fluents (statics folded in); True/False when it is constant."""
    tag = f[0]
    if type(tag) is str:
        if f in fidx:
            return _lit(f)
        return f in static_true
    if tag == EQ:
        return f[1] == f[2]
    if tag == NOT:
        x = _fmt(f[1], fidx, static_true)
        return (not x) if isinstance(x, bool) else f"(not {x})"
    if tag in (AND, OR):
        is_and = tag == AND
        parts = []
        for op in f[1:]:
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
    if tag == IMPLY:
        a = _fmt((NOT, f[1]), fidx, static_true)
        b = _fmt(f[2], fidx, static_true)
        if a is True or b is True:
            return True
        if a is False:
            return b
        if b is False:
            return a
        return f"(or {a} {b})"
    raise TaskError(f"unsupported construct ({formula_text(f)}) for Fast Downward")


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
    tag = f[0]
    if type(tag) is str:
        if f in fidx:
            return [{fidx[f]: not neg}]
        return [{}] if (f in static_true) != neg else []
    if tag == EQ:
        return [{}] if (f[1] == f[2]) != neg else []
    if tag == NOT:
        return _dnf(f[1], fidx, static_true, not neg, limit)
    if tag == IMPLY:
        return _dnf((OR, (NOT, f[1]), f[2]), fidx, static_true, neg, limit)
    if tag in (AND, OR):
        conj = (tag == AND) != neg
        parts = [_dnf(op, fidx, static_true, neg, limit) for op in f[1:]]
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
    raise TaskError(f"unsupported construct ({formula_text(f)}) for Fast Downward")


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


# --------------------------------------------------------------------------- Fast Downward's own translator

#: The translator keeps its options and counters in module globals: one translation at a time.
_TRANSLATE_LOCK = threading.Lock()


def _downward_dir() -> str:
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise TaskError("Fast Downward is not installed (pip package up-fast-downward)")
    return os.path.join(next(iter(spec.submodule_search_locations)), "downward")


def _quiet_print(*args, file=None, **kwargs) -> None:
    """``print`` for the translator's modules: its progress lines are dropped, writes to a file kept."""
    if file is not None and file is not sys.stdout:
        print(*args, file=file, **kwargs)


@functools.cache
def _translator() -> types.SimpleNamespace:
    """Fast Downward's translator (the Python package inside the up-fast-downward wheel),
    imported in this process and silenced.

    Its modules import each other as ``fast_downward.translate.*``: the namespace
    package ``fast_downward`` is registered for its directory (``sys.path`` is left alone)."""
    bin_dir = os.path.join(_downward_dir(), "builds", "release", "bin")
    pkg_dir = os.path.join(bin_dir, "fast_downward")
    if not os.path.isdir(os.path.join(pkg_dir, "translate")):
        raise TaskError(f"the up-fast-downward package has no translator under {pkg_dir}")
    if "fast_downward" not in sys.modules:
        ns = types.ModuleType("fast_downward")
        ns.__path__ = [pkg_dir]  # type: ignore[attr-defined]
        sys.modules["fast_downward"] = ns
    mods = {}
    for name in ("options", "normalize", "main", "pddl_parser.lisp_parser", "pddl_parser.parsing_functions"):
        mods[name.rsplit(".", 1)[-1]] = importlib.import_module(f"fast_downward.translate.{name}")
    for name, mod in list(sys.modules.items()):
        if name.startswith("fast_downward.translate") and not name.endswith("sas_tasks"):
            mod.print = _quiet_print  # type: ignore[attr-defined]
    mods["sas_tasks"] = importlib.import_module("fast_downward.translate.sas_tasks")
    return types.SimpleNamespace(**mods)


def _ground_text(f: Formula) -> str:
    """A ground formula (the problem's goal) as PDDL text."""
    tag = f[0]
    if type(tag) is str or tag in (EQ, NOT, AND, OR, IMPLY):
        return formula_text(f)
    raise TaskError(f"unsupported construct ({formula_text(f)}) for Fast Downward")


_DOMAIN_TEXTS: dict[int, tuple[object, str]] = {}


def pddl_texts(problem: TaskProblem) -> tuple[str, str]:
    """The lifted domain and the problem (objects, every initial fact, the goal) as PDDL text
    for Fast Downward's translator.  TaskError when the problem does not know its domain."""
    dom = problem.domain
    if dom is None:
        raise TaskError(f"{problem.filename}: the grounded problem does not carry its domain")
    lifted = lifted_domain(dom)
    dtext = lifted.fd_text
    if dtext is None:
        cached = _DOMAIN_TEXTS.get(id(dom))
        if cached is None or cached[0] is not dom:
            from pddl.formatter import domain_to_string

            cached = _DOMAIN_TEXTS[id(dom)] = (dom, domain_to_string(dom))
        dtext = lifted.fd_text = cached[1]
    consts = set(lifted.constants)
    objs = [(o, t) for o, t in problem.objects.items() if o not in consts]
    decl = " ".join(o if t == "object" else f"{o} - {t}" for o, t in objs)
    init = " ".join(_lit(a) for a in sorted(problem.init | problem.static_true))
    goal = _ground_text(problem.goal)
    text = f"(define (problem tmkit) (:domain {lifted.name})\n (:objects {decl})\n (:init {init})\n (:goal {goal}))\n"
    return dtext, text


def op_key(text: str) -> str:
    """An operator's name the way it is looked up: ``"(stack b1 b2)"``, ``"(switch-off )"``
    and ``"STACK b1 b2"`` -> ``"stack b1 b2"``."""
    return " ".join(text.strip().strip("()").split()).lower()


def _value_atom(name: str) -> tuple[bool, Atom] | None:
    """``"Atom on(b1, b2)"`` -> (True, ("on", "b1", "b2")); NegatedAtom -> False; else None."""
    for prefix, truth in (("Atom ", True), ("NegatedAtom ", False)):
        if name.startswith(prefix):
            body = name[len(prefix) :]
            i = body.find("(")
            if i < 0 or not body.endswith(")"):
                return None
            args = [x.strip() for x in body[i + 1 : -1].split(",") if x.strip()]
            return truth, (body[:i], *args)
    return None


class FdTranslation:
    """A grounded problem as Fast Downward's translator sees it (finite-domain variables
    from its invariant synthesis, its operators), kept in memory so that learned
    constraints can be compiled into the task without translating again.

    ``keep_unimportant``: keep the variables the translator would drop as irrelevant
    to the goal (needed when a learned constraint's context mentions one of them).
    """

    def __init__(self, problem: TaskProblem, keep_unimportant: bool = False):
        self.problem = problem
        self.keep_unimportant = keep_unimportant
        tr = _translator()
        dtext, ptext = pddl_texts(problem)
        args = ["domain.pddl", "problem.pddl"] + (["--keep-unimportant-variables"] if keep_unimportant else [])
        with _TRANSLATE_LOCK, no_gc():
            tr.options.options = tr.options.parse_args(args)
            try:
                lp = tr.lisp_parser
                task = tr.parsing_functions.parse_task(
                    lp.parse_nested_list(dtext.splitlines()), lp.parse_nested_list(ptext.splitlines())
                )
                tr.normalize.normalize(task)
                self.sas = tr.main.pddl_to_sas(task)
            except (Exception, SystemExit, AssertionError) as e:
                raise TaskError(f"{problem.filename}: Fast Downward's translator failed: {e!r}") from None
        self._tr = tr
        # our atoms by Fast Downward's spelling (it lower-cases names)
        ours: dict[Atom, Atom] = {}
        for f in problem.fluents:
            key = tuple(x.lower() for x in f)
            if key in ours:
                raise TaskError(f"{problem.filename}: fluents {ours[key]} and {f} differ only in case")
            ours[key] = f
        self.fact: dict[Atom, tuple[int, int]] = {}  # fluent true  <=> var == val
        self.neg_fact: dict[Atom, tuple[int, int]] = {}  # fluent false <=> var == val (binary variables)
        var_names = self.sas.variables.value_names
        for var, names in enumerate(var_names):
            if self.sas.variables.axiom_layers[var] != -1:
                continue
            for val, name in enumerate(names):
                parsed = _value_atom(name)
                if parsed is None or parsed[1] not in ours:
                    continue
                truth, a = parsed[0], ours[parsed[1]]
                (self.fact if truth else self.neg_fact)[a] = (var, val)
        # operators by action: Fast Downward names them "(stack b1 b2)", lower case
        by_text: dict[str, int] = {}
        for i, a in enumerate(problem.actions):
            key = op_key(" ".join([a.name, *a.args]))
            if key in by_text:
                other = problem.actions[by_text[key]]
                raise TaskError(f"{problem.filename}: actions {other} and {a} differ only in case")
            by_text[key] = i
        self.action_of_text = by_text
        self.ops_of: dict[int, list[int]] = {}
        for k, op in enumerate(self.sas.operators):
            ai = by_text.get(op_key(op.name))
            if ai is None:
                raise TaskError(f"{problem.filename}: Fast Downward's operator {op.name} is no grounded action")
            self.ops_of.setdefault(ai, []).append(k)
        changed = {f for a in problem.actions for f in a.add | a.delete}
        #: fluents some action changes that the translation has no variable for (dropped as
        #: irrelevant to the goal, or proven constant): a context on them needs keep_unimportant
        self.unrepresented = frozenset(f for f in changed if f not in self.fact and f not in self.neg_fact)

    # -- learned constraints
    def context_condition(self, state: frozenset[Atom] | PartialState) -> list[tuple[int, int, bool]] | None:
        """A learned constraint's context as (var, val, equal) literals over the translation's
        variables; None when no reachable state matches it."""
        p = self.problem
        if isinstance(state, PartialState):
            true, false = state.true, state.false
        else:
            true = frozenset(state)
            false = frozenset(f for f in p.fluents if f not in state)
        out: list[tuple[int, int, bool]] = []
        for a in true:
            if a in self.fact:
                out.append((*self.fact[a], True))
            elif a in self.neg_fact:
                out.append((*self.neg_fact[a], False))
            elif a not in p.init and a not in p.static_true:
                return None  # never true
        for a in false:
            if a in self.neg_fact:
                out.append((*self.neg_fact[a], True))
            elif a in self.fact:
                out.append((*self.fact[a], False))
            elif a in p.init or a in p.static_true:
                return None  # always true
        eq: dict[int, int] = {}
        neq: dict[int, set[int]] = {}
        for var, val, is_eq in out:
            if is_eq:
                if eq.setdefault(var, val) != val:
                    return None  # two values of one variable
            else:
                neq.setdefault(var, set()).add(val)
        for var, vals in neq.items():
            if var in eq:
                if eq[var] in vals:
                    return None
                continue  # implied by the value the variable has
            rest = [v for v in range(self.sas.variables.ranges[var]) if v not in vals]
            if not rest:
                return None
            if len(rest) == 1:
                eq[var] = rest[0]
        cond = [(var, val, True) for var, val in eq.items()]
        cond += [(var, val, False) for var, vals in neq.items() if var not in eq for val in vals]
        return sorted(cond)

    def needs_unimportant(self, state: frozenset[Atom] | PartialState) -> bool:
        """Whether a context names a fluent this translation dropped as irrelevant to the goal."""
        if not self.unrepresented or self.keep_unimportant:
            return False
        if isinstance(state, PartialState):
            return bool((state.true | state.false) & self.unrepresented)
        return True  # a full state names every fluent

    def task_text(self, forbidden: Sequence[tuple[frozenset[Atom] | PartialState, int]] = ()) -> str:
        """The SAS+ task text with every learned constraint "not action in context" compiled in:
        a context becomes a derived variable (set by one axiom), which the action's operators
        require to be false; an empty context removes the action."""
        st = self.sas
        if not forbidden:
            if not hasattr(self, "_base_text"):
                self._base_text = sas_text(st)
            return self._base_text
        sas_tasks = self._tr.sas_tasks
        ranges = list(st.variables.ranges)
        layers = list(st.variables.axiom_layers)
        names = [list(v) for v in st.variables.value_names]
        init = list(st.init.values)
        axioms = list(st.axioms)
        removed: set[int] = set()
        extra: dict[int, list[tuple[int, int]]] = {}
        neg_vars: dict[tuple[int, int], int] = {}
        base_layer = max([x for x in layers if x >= 0], default=-1) + 1

        def new_var(name: str, layer: int) -> int:
            ranges.append(2)
            layers.append(layer)
            names.append([f"Atom {name}()", f"NegatedAtom {name}()"])
            init.append(1)  # derived variables start at their default: false
            return len(ranges) - 1

        seen: dict[tuple, int] = {}
        for state, ai in forbidden:
            ops = self.ops_of.get(ai)
            if not ops:
                continue  # the translator found the action unreachable
            cond = self.context_condition(state)
            if cond is None:
                continue
            if not cond:
                removed.update(ops)
                continue
            key = tuple(cond)
            ctx = seen.get(key)
            if ctx is None:
                body = []
                uses_neg = False
                for var, val, eq in cond:
                    if eq:
                        body.append((var, val))
                        continue
                    nv = neg_vars.get((var, val))
                    if nv is None:  # "var != val": true when var has any other value
                        nv = neg_vars[(var, val)] = new_var(f"tmkit-not-{var}-{val}", base_layer)
                        for other in range(ranges[var]):
                            if other != val:
                                axioms.append(sas_tasks.SASAxiom([(var, other)], (nv, 0)))
                    body.append((nv, 0))
                    uses_neg = True
                ctx = seen[key] = new_var(f"tmkit-learned-{len(seen)}", base_layer + 1 if uses_neg else base_layer)
                axioms.append(sas_tasks.SASAxiom(body, (ctx, 0)))
            for k in ops:
                extra.setdefault(k, []).append((ctx, 1))
        operators = []
        for k, op in enumerate(st.operators):
            if k in removed:
                continue
            if k in extra:
                op = sas_tasks.SASOperator(op.name, list(op.prevail) + sorted(set(extra[k])), op.pre_post, op.cost)
            operators.append(op)
        task = sas_tasks.SASTask(
            sas_tasks.SASVariables(ranges, layers, names),
            st.mutexes,
            sas_tasks.SASInit(init),
            st.goal,
            operators,
            axioms,
            st.metric,
        )
        return sas_text(task)


def sas_text(task) -> str:
    """A translated task (Fast Downward's ``SASTask``) in its file format, byte for byte what
    ``SASTask.output`` writes, built without one ``print`` call per line."""
    out = ["begin_version", "3", "end_version", "begin_metric", str(int(task.metric)), "end_metric"]
    v = task.variables
    out.append(str(len(v.ranges)))
    for var, (rang, layer, values) in enumerate(zip(v.ranges, v.axiom_layers, v.value_names, strict=True)):
        out += ["begin_variable", f"var{var}", str(layer), str(rang), *values, "end_variable"]
    out.append(str(len(task.mutexes)))
    for m in task.mutexes:
        out += ["begin_mutex_group", str(len(m.facts)), *(f"{a} {b}" for a, b in m.facts), "end_mutex_group"]
    out += ["begin_state", *map(str, task.init.values), "end_state"]
    out += ["begin_goal", str(len(task.goal.pairs)), *(f"{a} {b}" for a, b in task.goal.pairs), "end_goal"]
    out.append(str(len(task.operators)))
    for op in task.operators:
        out += ["begin_operator", op.name[1:-1], str(len(op.prevail)), *(f"{a} {b}" for a, b in op.prevail)]
        out.append(str(len(op.pre_post)))
        for var, pre, post, cond in op.pre_post:
            out.append(" ".join([str(len(cond)), *(f"{a} {b}" for a, b in cond), f"{var} {pre} {post}"]))
        out += [str(op.cost), "end_operator"]
    out.append(str(len(task.axioms)))
    for ax in task.axioms:
        var, val = ax.effect
        out += ["begin_rule", str(len(ax.condition)), *(f"{a} {b}" for a, b in ax.condition)]
        out += [f"{var} {1 - val} {val}", "end_rule"]
    return "\n".join(out) + "\n"
