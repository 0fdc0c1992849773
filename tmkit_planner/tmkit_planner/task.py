"""The task layer: PDDL domains and problems, grounding, and incremental SMT planning.

PDDL text is parsed with the ``pddl`` library; this module grounds the actions
over the problem's objects (typed, with static and relaxed-reachability pruning)
and plans with Z3 the way TMKit does: the grounded problem is encoded for a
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

from __future__ import annotations

import itertools
import re
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import z3
from pddl.core import Domain, Problem
from pddl.logic.base import And, ExistsCondition, ForallCondition, Formula, Imply, Not, Or
from pddl.logic.effects import Forall as ForallEffect
from pddl.logic.effects import When
from pddl.logic.predicates import EqualTo, Predicate
from pddl.logic.terms import Constant, Variable
from pddl.parser.domain import DomainParser
from pddl.parser.problem import ProblemParser
from pddl.requirements import Requirements

__all__ = [
    "Atom",
    "GroundAction",
    "PartialState",
    "SmtPlanner",
    "TaskError",
    "TaskPlan",
    "TaskProblem",
    "load_domain_file",
    "load_problem_file",
    "make_problem",
    "mutex_pairs",
    "parse_domain",
    "parse_problem",
]

Atom = tuple[str, ...]  # ("on", "block_a", "block_b")


class TaskError(ValueError):
    """Bad PDDL or an unsupported construct; the message names the file and the construct."""


def _atom_text(a: Atom) -> str:
    return "(" + " ".join(a) + ")"


# --------------------------------------------------------------------------- parsing


def _pddl_error(filename: str, what: str, e: Exception) -> TaskError:
    msg = str(e).strip()
    # lark errors span lines; keep them, but lead with the file
    return TaskError(f"{filename}: cannot parse the PDDL {what}: {msg}")


def _sexp_spans(text: str) -> list[tuple[int, int, int]]:
    """(start, end, depth) of every parenthesised list, comments (``;``) skipped."""
    spans: list[tuple[int, int, int]] = []
    stack: list[int] = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == ";":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if c == "(":
            stack.append(i)
        elif c == ")" and stack:
            start = stack.pop()
            spans.append((start, i + 1, len(stack)))
        i += 1
    return spans


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def _fill_action_parts(text: str) -> str:
    """Give actions without ``:precondition`` or ``:effect`` empty ones (legal PDDL the
    ``pddl`` library does not take)."""
    inserts: list[tuple[int, str]] = []
    for start, end, depth in _sexp_spans(text):
        if depth != 1 or not re.match(r"\(\s*:action\b", text[start:end], re.IGNORECASE):
            continue
        body = re.sub(r";[^\n]*", lambda m: " " * len(m.group()), text[start:end]).lower()
        eff = re.search(r":effect\b", body)
        pre = ":precondition" in body
        if not pre and eff is None:
            inserts.append((end - 1, " :precondition (and) :effect (and)"))
        elif not pre:  # the grammar wants :precondition before :effect
            inserts.append((start + eff.start(), " :precondition (and) "))
        elif eff is None:
            inserts.append((end - 1, " :effect (and)"))
    for pos, add in sorted(inserts, reverse=True):
        text = text[:pos] + add + text[pos:]
    return text


def _declare_derived(text: str) -> str:
    """Declare ``:derived`` predicates in ``:predicates`` when the domain does not
    (PDDL allows it, TMKit's domains do it; the ``pddl`` library insists)."""
    clean = re.sub(r";[^\n]*", lambda m: " " * len(m.group()), text)
    spans = _sexp_spans(clean)
    top = [(a, b) for a, b, d in spans if d == 1]
    preds = next(((a, b) for a, b in top if re.match(r"\(\s*:predicates\b", clean[a:b], re.IGNORECASE)), None)
    declared = set()
    if preds is not None:
        declared = {m.group(1).lower() for m in re.finditer(r"\(\s*([^\s()]+)", clean[preds[0] + 1 : preds[1]])}
    missing: list[str] = []
    first_derived = None
    for a, b in top:
        if not re.match(r"\(\s*:derived\b", clean[a:b], re.IGNORECASE):
            continue
        first_derived = a if first_derived is None else first_derived
        inner = next(((x, y) for x, y, d in spans if d == 2 and a < x < b), None)
        if inner is None:
            continue
        head = clean[inner[0] : inner[1]]
        m = re.match(r"\(\s*([^\s()]+)", head)
        if m and m.group(1).lower() not in declared:
            declared.add(m.group(1).lower())
            missing.append(head)
    if not missing:
        return text
    if preds is not None:
        return text[: preds[1] - 1] + " " + " ".join(missing) + text[preds[1] - 1 :]
    assert first_derived is not None
    return text[:first_derived] + "(:predicates " + " ".join(missing) + ") " + text[first_derived:]


def _unsupported_domain_constructs(text: str, filename: str) -> None:
    """Constructs the ``pddl`` library cannot parse, named with their place."""
    clean = re.sub(r";[^\n]*", lambda m: " " * len(m.group()), text)
    for start, end, depth in _sexp_spans(clean):
        if depth != 1:
            continue
        m = re.match(r"\(\s*:functions\b", clean[start:end], re.IGNORECASE)
        if not m:
            continue
        for t in re.finditer(r"\)\s*-\s*([A-Za-z][\w\-]*)", clean[start:end]):
            if t.group(1).lower() != "number":
                line, col = _line_col(text, start + t.start(1))
                raise TaskError(
                    f"{filename}:{line}:{col}: object-valued :functions (a function of type '{t.group(1)}') are not "
                    "supported: the pddl parser takes numeric functions only. Write the function as a predicate, "
                    "e.g. (position ?obj ?loc) for (= (position ?obj) ?loc)"
                )


def parse_domain(text: str, filename: str = "<domain>") -> Domain:
    """Parse PDDL domain text; TaskError names the file and the problem.

    Actions without ``:precondition`` or ``:effect`` are taken as having empty
    ones; object-valued ``:functions`` are refused with their place.
    """
    _unsupported_domain_constructs(text, filename)
    try:
        domain = DomainParser()(_declare_derived(_fill_action_parts(text)))
    except Exception as e:  # the library raises lark and its own exception types
        raise _pddl_error(filename, "domain", e) from None
    for act in domain.actions:
        bad = _find_when(act.effect)
        if bad is not None:
            raise TaskError(
                f"{filename}: action '{act.name}': conditional effect {bad} is not supported "
                "(effects are literals, conjunctions and forall)"
            )
    return domain


def _find_when(f) -> object | None:
    if isinstance(f, When):
        return f
    if isinstance(f, And):
        for y in f.operands:
            w = _find_when(y)
            if w is not None:
                return w
    if isinstance(f, ForallEffect):
        return _find_when(f.effect)
    return None


def bundled_domains() -> list[str]:
    """Names of the PDDL domains shipped with tmkit_planner (``blocks``, ``tm-blocks``)."""
    from importlib import resources

    return sorted(
        p.name[: -len(".pddl")]
        for p in (resources.files("tmkit_planner") / "domains").iterdir()
        if p.name.endswith(".pddl")
    )


def resolve_domain(name_or_path: str) -> str:
    """Path of a bundled domain given by name, or ``name_or_path`` itself."""
    import os
    from importlib import resources

    if not os.path.exists(name_or_path) and name_or_path in bundled_domains():
        return str(resources.files("tmkit_planner") / "domains" / f"{name_or_path}.pddl")
    return name_or_path


def load_domain_file(path: str) -> Domain:
    """Parse a PDDL domain file (or a bundled domain by name, see :func:`bundled_domains`)."""
    path = resolve_domain(path)
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise TaskError(f"{path}: cannot read the PDDL domain: {e.strerror or e}") from None
    return parse_domain(text, filename=path)


def _requirements_text(domain: Domain) -> str:
    return " ".join(sorted(str(r) if str(r).startswith(":") else f":{r}" for r in domain.requirements))


def _sexp_parse(text: str):
    """Nested lists of atoms of an s-expression text (comments skipped)."""
    toks = re.findall(r"\(|\)|[^\s()]+", re.sub(r";[^\n]*", " ", text))
    stack: list[list] = [[]]
    for t in toks:
        if t == "(":
            stack.append([])
        elif t == ")":
            if len(stack) == 1:
                raise ValueError("unbalanced ')'")
            done = stack.pop()
            stack[-1].append(done)
        else:
            stack[-1].append(t)
    if len(stack) != 1:
        raise ValueError("unbalanced '('")
    return stack[0]


def _sexp_text(x) -> str:
    return "(" + " ".join(_sexp_text(y) for y in x) + ")" if isinstance(x, list) else x


def _typed_vars(items: list) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    pending: list[str] = []
    i = 0
    while i < len(items):
        t = items[i]
        if t == "-" and i + 1 < len(items):
            out += [(v, str(items[i + 1])) for v in pending]
            pending = []
            i += 2
            continue
        pending.append(str(t))
        i += 1
    return out + [(v, "object") for v in pending]


def _expand_quantifiers(x, objs_of: Callable[[str], list[str]]):
    """``exists``/``forall`` of a goal s-expression expanded into ``or``/``and`` over the objects.

    (pddl 0.5.1 parses quantifiers in domains but not in problem goals.)
    """
    if not isinstance(x, list) or not x:
        return x
    head = x[0].lower() if isinstance(x[0], str) else None
    if head in ("exists", "forall") and len(x) == 3 and isinstance(x[1], list):
        vs = _typed_vars(x[1])
        parts = []
        for combo in itertools.product(*[objs_of(t) for _, t in vs]):
            sub = dict(zip((v.lower() for v, _ in vs), combo, strict=True))
            parts.append(_expand_quantifiers(_rename(x[2], sub), objs_of))
        return ["or" if head == "exists" else "and", *parts]
    return [_expand_quantifiers(y, objs_of) for y in x]


def _rename(x, sub: Mapping[str, str]):
    if isinstance(x, list):
        return [_rename(y, sub) for y in x]
    return sub.get(x.lower(), x) if isinstance(x, str) else x


def _has_quantifier(text: str) -> bool:
    return re.search(r"\(\s*(exists|forall)\b", re.sub(r";[^\n]*", " ", text), re.IGNORECASE) is not None


def _goal_span(text: str) -> tuple[int, int] | None:
    """(start, end) of the formula inside a problem's ``(:goal ...)``."""
    clean = re.sub(r";[^\n]*", lambda m: " " * len(m.group()), text)
    for a, b, d in _sexp_spans(clean):
        if d == 1 and re.match(r"\(\s*:goal\b", clean[a:b], re.IGNORECASE):
            inner = [(x, y) for x, y, dd in _sexp_spans(clean) if dd == 2 and a < x < b]
            return inner[0] if inner else None
    return None


def _objects_by_type(domain: Domain, objects: Mapping[str, str]) -> Callable[[str], list[str]]:
    closure = _type_closure(domain)
    allobj = dict(objects)
    for c in domain.constants:
        allobj.setdefault(str(c.name), _single_type(c.type_tags, f"constant {c.name}", "<domain>"))

    def objs_of(t: str) -> list[str]:
        if t == "object":
            return sorted(allobj)
        return sorted(o for o, ot in allobj.items() if t in closure.get(ot, {ot}))

    return objs_of


def _parse_problem_text(domain: Domain, text: str, filename: str, objects: Mapping[str, str] | None = None) -> Problem:
    """Parse a problem; quantified goals are expanded over ``objects`` (default:
    the problem's own :objects) before the library sees them."""
    span = _goal_span(text) if _has_quantifier(text) else None
    if span is not None:
        goal_text = text[span[0] : span[1]]
        if objects is None:
            bare = _parse_problem_text(domain, text[: span[0]] + "(and)" + text[span[1] :], filename, {})
            objects = {str(o.name): _single_type(o.type_tags, f"object {o.name}", filename) for o in bare.objects}
        try:
            expanded = _expand_quantifiers(_sexp_parse(goal_text)[0], _objects_by_type(domain, objects))
        except (ValueError, IndexError) as e:
            raise TaskError(f"{filename}: cannot parse the goal: {e}") from None
        text = text[: span[0]] + _sexp_text(expanded) + text[span[1] :]
    return _parse_problem_text_plain(domain, text, filename)


def _parse_problem_text_plain(domain: Domain, text: str, filename: str) -> Problem:
    parser = ProblemParser()
    # pddl 0.5.1 checks goal connectives against the requirements of an empty
    # inner domain transformer; give it the domain's requirements (extended).
    # Goals may use not/or/= whatever the domain declares (TMKit's goal files do, e.g.
    # blocks-safety-goal.pddl's (not (safety-light)) over a :typing-only domain); the
    # grounder supports them all.
    reqs = set(domain.requirements)
    reqs |= {Requirements.DIS_PRECONDITION, Requirements.NEG_PRECONDITION, Requirements.EQUALITY}
    inner = getattr(getattr(parser, "_transformer", None), "_domain_transformer", None)
    if inner is not None and hasattr(inner, "_extended_requirements"):
        inner._extended_requirements = reqs
    clean = re.sub(r";[^\n]*", lambda m: " " * len(m.group()), text)
    if not re.search(r"\(\s*:init\b", clean, re.IGNORECASE):
        g = re.search(r"\(\s*:goal\b", clean, re.IGNORECASE)
        if g is not None:  # a goal-only file (TMKit's blocks-safety-goal.pddl): no facts of its own
            text = text[: g.start()] + "(:init) " + text[g.start() :]
    try:
        return parser(text)
    except Exception as e:
        raise _pddl_error(filename, "problem", e) from None


# --------------------------------------------------------------------------- grounding


@dataclass(frozen=True)
class GroundAction:
    """One grounded action: ``name`` with ``args``, its precondition and effects."""

    name: str
    args: tuple[str, ...]
    pre: Formula  # ground pddl formula
    add: frozenset[Atom]
    delete: frozenset[Atom]

    @property
    def text(self) -> str:
        """The plan-file form, e.g. ``UNSTACK block_c block_a`` (TMKit upper-cases names)."""
        return " ".join([self.name.upper(), *self.args])

    def __str__(self) -> str:
        return "(" + " ".join([self.name, *self.args]) + ")"


@dataclass
class TaskProblem:
    """A grounded planning problem."""

    domain_name: str
    objects: dict[str, str]  # name -> type
    init: frozenset[Atom]
    goal: Formula
    fluents: list[Atom]
    actions: list[GroundAction]
    static_true: frozenset[Atom]
    filename: str = "<problem>"

    def action_by_text(self, text: str) -> GroundAction:
        for a in self.actions:
            if a.text == text or str(a) == text:
                return a
        raise KeyError(text)

    def holds(self, formula: Formula, state: frozenset[Atom]) -> bool:
        return _eval(formula, state | self.static_true)

    def apply(self, state: frozenset[Atom], action: GroundAction) -> frozenset[Atom]:
        if not self.holds(action.pre, state):
            raise ValueError(f"{action} is not applicable")
        return frozenset((state - action.delete) | action.add)


def _type_closure(domain: Domain) -> dict[str, set[str]]:
    """type -> itself and all its ancestors."""
    parents = {str(k): (str(v) if v is not None else None) for k, v in domain.types.items()}
    out: dict[str, set[str]] = {}
    for t in parents:
        seen = {t}
        p = parents.get(t)
        while p is not None and p not in seen:
            seen.add(p)
            p = parents.get(p)
        out[t] = seen
    return out


def _single_type(tags: Iterable, what: str, filename: str) -> str:
    tags = sorted(str(t) for t in tags)
    if len(tags) > 1:
        raise TaskError(f"{filename}: {what}: 'either' types are not supported ({tags})")
    return tags[0] if tags else "object"


@dataclass
class _Grounder:
    """Grounds formulas and effects: quantifiers expanded over the typed objects,
    derived predicates (``:derived``) replaced by their ground definitions."""

    objs_of: Callable[[str], list[str]]
    derived: Mapping[str, tuple[tuple[str, ...], Formula]]  # name -> (parameter names, body)
    filename: str

    def formula(self, f: Formula, binding: Mapping[str, str], where: str, expanding: tuple[str, ...] = ()) -> Formula:
        def term(t) -> Constant:
            if isinstance(t, Variable):
                if t.name not in binding:
                    raise TaskError(f"{where}: unbound variable ?{t.name}")
                return Constant(binding[t.name])
            if isinstance(t, Constant):
                return Constant(t.name)
            raise TaskError(f"{where}: unsupported term {t!r} (function terms are not supported)")

        if isinstance(f, Predicate):
            name = str(f.name)
            if name in self.derived:
                params, body = self.derived[name]
                if name in expanding:
                    raise TaskError(f"{self.filename}: {where}: recursive :derived predicate '{name}' is not supported")
                if len(params) != len(f.terms):
                    raise TaskError(
                        f"{where}: derived predicate '{name}' takes {len(params)} arguments, got {len(f.terms)}"
                    )
                inner = {p: str(term(t).name) for p, t in zip(params, f.terms, strict=True)}
                return self.formula(body, inner, where, (*expanding, name))
            return Predicate(f.name, *[term(t) for t in f.terms])
        if isinstance(f, EqualTo):
            return EqualTo(term(f.left), term(f.right))
        if isinstance(f, Not):
            return Not(self.formula(f.argument, binding, where, expanding))
        if isinstance(f, And):
            return And(*[self.formula(x, binding, where, expanding) for x in f.operands])
        if isinstance(f, Or):
            return Or(*[self.formula(x, binding, where, expanding) for x in f.operands])
        if isinstance(f, Imply):
            return Imply(
                self.formula(f.operands[0], binding, where, expanding),
                self.formula(f.operands[1], binding, where, expanding),
            )
        if isinstance(f, (ExistsCondition, ForallCondition)):
            parts = [
                self.formula(f.condition, b, where, expanding) for b in self._bindings(f.variables, binding, where)
            ]
            return Or(*parts) if isinstance(f, ExistsCondition) else And(*parts)
        raise TaskError(f"{where}: unsupported construct {type(f).__name__} ({f})")

    def _bindings(self, variables, binding: Mapping[str, str], where: str):
        vs = sorted(variables, key=lambda v: str(v.name))
        domains = [self.objs_of(_single_type(v.type_tags, f"{where}: variable ?{v.name}", self.filename)) for v in vs]
        for combo in itertools.product(*domains):
            b = dict(binding)
            b.update({str(v.name): o for v, o in zip(vs, combo, strict=True)})
            yield b

    def effect(self, f: Formula | None, binding: Mapping[str, str], where: str) -> tuple[set[Atom], set[Atom]]:
        add: set[Atom] = set()
        delete: set[Atom] = set()

        def walk(x, b) -> None:
            if x is None:
                return
            if isinstance(x, And):
                for y in x.operands:
                    walk(y, b)
            elif isinstance(x, ForallEffect):
                for bb in self._bindings(x.variables, b, where):
                    walk(x.effect, bb)
            elif isinstance(x, Predicate):
                if str(x.name) in self.derived:
                    raise TaskError(
                        f"{where}: effect on derived predicate '{x.name}' (derived predicates cannot be changed by actions)"
                    )
                add.add(_atom(self.formula(x, b, where)))
            elif isinstance(x, Not) and isinstance(x.argument, Predicate):
                delete.add(_atom(self.formula(x.argument, b, where)))
            elif isinstance(x, When):
                raise TaskError(f"{where}: conditional effect (when ...) is not supported: {x}")
            else:
                raise TaskError(
                    f"{where}: effect {x} is not supported (effects are literals, conjunctions and forall; "
                    "no conditional or numeric effects)"
                )

        walk(f, binding)
        return add, delete - add


def _effect_predicates(f: Formula | None, out: set[str]) -> set[str]:
    """Names of the predicates an (ungrounded) effect changes."""
    if isinstance(f, And):
        for y in f.operands:
            _effect_predicates(y, out)
    elif isinstance(f, (ForallEffect, When)):
        _effect_predicates(f.effect, out)
    elif isinstance(f, Predicate):
        out.add(str(f.name))
    elif isinstance(f, Not):
        _effect_predicates(f.argument, out)
    return out


def _atom(p: Predicate) -> Atom:
    return (str(p.name), *[str(t.name) for t in p.terms])


def _eval(f: Formula, state: frozenset[Atom] | set[Atom]) -> bool:
    if isinstance(f, Predicate):
        return _atom(f) in state
    if isinstance(f, EqualTo):
        return f.left.name == f.right.name
    if isinstance(f, Not):
        return not _eval(f.argument, state)
    if isinstance(f, And):
        return all(_eval(x, state) for x in f.operands)
    if isinstance(f, Or):
        return any(_eval(x, state) for x in f.operands)
    if isinstance(f, Imply):
        return (not _eval(f.operands[0], state)) or _eval(f.operands[1], state)
    raise TaskError(f"unsupported construct {type(f).__name__} ({f})")


def _atoms_in(f: Formula, out: set[Atom]) -> set[Atom]:
    if isinstance(f, Predicate):
        out.add(_atom(f))
    elif isinstance(f, Not):
        _atoms_in(f.argument, out)
    elif isinstance(f, (And, Or, Imply)):
        for x in f.operands:
            _atoms_in(x, out)
    return out


def _positive_atoms(f: Formula) -> set[Atom] | None:
    """Atoms that must be true for ``f`` (None when f is not a plain conjunction)."""
    if isinstance(f, Predicate):
        return {_atom(f)}
    if isinstance(f, And):
        out: set[Atom] = set()
        for x in f.operands:
            sub = _positive_atoms(x)
            if sub is None:
                continue
            out |= sub
        return out
    return set()


def _effects(f: Formula, where: str) -> tuple[set[Atom], set[Atom]]:
    add: set[Atom] = set()
    delete: set[Atom] = set()
    items = f.operands if isinstance(f, And) else (f,)
    for x in items:
        if isinstance(x, Predicate):
            add.add(_atom(x))
        elif isinstance(x, Not) and isinstance(x.argument, Predicate):
            delete.add(_atom(x.argument))
        else:
            raise TaskError(
                f"{where}: effect {x} is not supported (effects must be a conjunction of literals; "
                "no conditional, quantified or numeric effects)"
            )
    return add, delete - add


def _simplify(f: Formula, static: frozenset[Atom], fluent_preds: set[str]) -> Formula | bool:
    """Evaluate static atoms and equality; return True/False or the residual formula."""
    if isinstance(f, Predicate):
        if f.name in fluent_preds:
            return f
        return _atom(f) in static
    if isinstance(f, EqualTo):
        return f.left.name == f.right.name
    if isinstance(f, Not):
        s = _simplify(f.argument, static, fluent_preds)
        return (not s) if isinstance(s, bool) else Not(s)
    if isinstance(f, And):
        parts = []
        for x in f.operands:
            s = _simplify(x, static, fluent_preds)
            if s is False:
                return False
            if s is not True:
                parts.append(s)
        return True if not parts else (parts[0] if len(parts) == 1 else And(*parts))
    if isinstance(f, Or):
        parts = []
        for x in f.operands:
            s = _simplify(x, static, fluent_preds)
            if s is True:
                return True
            if s is not False:
                parts.append(s)
        return False if not parts else (parts[0] if len(parts) == 1 else Or(*parts))
    if isinstance(f, Imply):
        a = _simplify(f.operands[0], static, fluent_preds)
        b = _simplify(f.operands[1], static, fluent_preds)
        if a is False or b is True:
            return True
        if a is True:
            return b
        if b is False:
            return Not(a)  # type: ignore[arg-type]
        return Imply(a, b)  # type: ignore[arg-type]
    raise TaskError(f"unsupported construct {type(f).__name__} ({f})")


def _object_list(objects: Mapping[str, str], limit: int = 12) -> str:
    """Objects for a message, grouped by type, long groups shortened."""
    by_type: dict[str, list[str]] = {}
    for o, t in sorted(objects.items()):
        by_type.setdefault(t, []).append(o)
    parts = []
    for t, names in by_type.items():
        shown = ", ".join(names[:limit]) + (f", ... ({len(names)} in all)" if len(names) > limit else "")
        parts.append(f"{t}: {shown}")
    return "; ".join(parts)


def _check_formula_symbols(f: Formula, predicates: Mapping[str, int], objects: Mapping[str, str], where: str) -> None:
    if isinstance(f, Predicate):
        name = str(f.name)
        if name not in predicates:
            raise TaskError(f"{where}: unknown predicate '{name}' (known: {', '.join(sorted(predicates))})")
        if len(f.terms) != predicates[name]:
            raise TaskError(
                f"{where}: predicate '{name}' takes {predicates[name]} arguments, got {len(f.terms)} in {f}"
            )
        for t in f.terms:
            if isinstance(t, Constant) and str(t.name) not in objects:
                raise TaskError(f"{where}: unknown object '{t.name}' in {f} (objects: {_object_list(objects)})")
    elif isinstance(f, EqualTo):
        for t in (f.left, f.right):
            if isinstance(t, Constant) and str(t.name) not in objects:
                raise TaskError(f"{where}: unknown object '{t.name}' in {f}")
    elif isinstance(f, Not):
        _check_formula_symbols(f.argument, predicates, objects, where)
    elif isinstance(f, (And, Or, Imply)):
        for x in f.operands:
            _check_formula_symbols(x, predicates, objects, where)
    else:
        raise TaskError(f"{where}: unsupported construct {type(f).__name__} ({f})")


def _check_goal_terms(f: Formula, objects: Mapping[str, str], where: str) -> None:
    """Unknown objects in a goal, named before quantifiers and derived predicates are expanded."""
    if isinstance(f, Predicate):
        for t in f.terms:
            if isinstance(t, Constant) and str(t.name) not in objects:
                raise TaskError(f"{where}: unknown object '{t.name}' in {f} (objects: {_object_list(objects)})")
    elif isinstance(f, Not):
        _check_goal_terms(f.argument, objects, where)
    elif isinstance(f, (And, Or, Imply)):
        for x in f.operands:
            _check_goal_terms(x, objects, where)
    elif isinstance(f, (ExistsCondition, ForallCondition)):
        _check_goal_terms(f.condition, objects, where)


def ground(
    domain: Domain,
    objects: Mapping[str, str],
    init: Iterable[Atom],
    goal: Formula,
    filename: str = "<problem>",
) -> TaskProblem:
    """Ground ``domain`` over ``objects`` (name -> type) with initial atoms and a goal."""
    closure = _type_closure(domain)
    all_objects = dict(objects)
    for c in domain.constants:
        all_objects.setdefault(str(c.name), _single_type(c.type_tags, f"constant {c.name}", filename))
    for name, t in all_objects.items():
        if t != "object" and t not in closure:
            raise TaskError(f"{filename}: object '{name}' has unknown type '{t}' (types: {', '.join(sorted(closure))})")
    derived = {
        str(d.predicate.name): (tuple(str(t.name) for t in d.predicate.terms), d.condition)
        for d in getattr(domain, "derived_predicates", ()) or ()
    }
    predicates = {str(p.name): len(p.terms) for p in domain.predicates if str(p.name) not in derived}
    init = frozenset(init)
    for a in init:
        if a[0] not in predicates:
            raise TaskError(f"{filename}: :init uses unknown predicate '{a[0]}'")
        if len(a) - 1 != predicates[a[0]]:
            raise TaskError(
                f"{filename}: :init atom {_atom_text(a)} has {len(a) - 1} arguments, '{a[0]}' takes {predicates[a[0]]}"
            )
        for o in a[1:]:
            if o not in all_objects:
                raise TaskError(f"{filename}: :init atom {_atom_text(a)} names unknown object '{o}'")

    def objs_of(t: str) -> list[str]:
        if t == "object":
            return sorted(all_objects)
        if t not in closure and not any(t in c for c in closure.values()):
            raise TaskError(f"{filename}: unknown type '{t}' (types: {', '.join(sorted(closure)) or 'none'})")
        return sorted(o for o, ot in all_objects.items() if t in closure.get(ot, {ot}))

    gr = _Grounder(objs_of, derived, filename)
    for a in init:
        if a[0] in derived:
            raise TaskError(f"{filename}: :init sets derived predicate '{a[0]}' (it is defined by :derived)")
    _check_goal_terms(goal, all_objects, f"{filename}: :goal")
    goal = gr.formula(goal, {}, f"{filename}: :goal")
    _check_formula_symbols(goal, predicates, all_objects, f"{filename}: :goal")

    # fluent predicates: the ones some action changes
    fluent_preds: set[str] = set()
    schemas = []
    for act in domain.actions:
        where = f"action '{act.name}'"
        fluent_preds |= _effect_predicates(act.effect, set())
        schemas.append((act, where))
    static = frozenset(a for a in init if a[0] not in fluent_preds)

    grounded: list[GroundAction] = []
    for act, where in schemas:
        params = [(p.name, _single_type(p.type_tags, f"{where} parameter ?{p.name}", filename)) for p in act.parameters]
        domains = [objs_of(t) for _, t in params]
        pre_schema = act.precondition if act.precondition is not None else And()
        for combo in itertools.product(*domains):
            binding = {name: o for (name, _), o in zip(params, combo, strict=True)}
            pre = gr.formula(pre_schema, binding, where)
            simple = _simplify(pre, static, fluent_preds)
            if simple is False:
                continue
            add, delete = gr.effect(act.effect, binding, where)
            grounded.append(
                GroundAction(
                    name=str(act.name),
                    args=tuple(combo),
                    pre=And() if simple is True else simple,
                    add=frozenset(add),
                    delete=frozenset(delete),
                )
            )

    # relaxed reachability: keep actions whose positive preconditions can become true
    reached = set(init)
    live: list[GroundAction] = []
    pending = grounded
    changed = True
    while changed:
        changed = False
        rest = []
        for a in pending:
            need = _positive_atoms(a.pre) or set()
            if need <= reached | static:
                live.append(a)
                if not a.add <= reached:
                    reached |= a.add
                    changed = True
            else:
                rest.append(a)
        pending = rest
    fluents = sorted(
        {a for a in init if a[0] in fluent_preds}
        | {x for a in live for x in a.add | a.delete}
        | {x for a in live for x in _atoms_in(a.pre, set()) if x[0] in fluent_preds}
        | {x for x in _atoms_in(goal, set()) if x[0] in fluent_preds}
    )
    return TaskProblem(
        domain_name=str(domain.name),
        objects=all_objects,
        init=frozenset(a for a in init if a[0] in fluent_preds),
        goal=goal,
        fluents=fluents,
        actions=live,
        static_true=static,
        filename=filename,
    )


def parse_problem(domain: Domain, text: str, filename: str = "<problem>") -> TaskProblem:
    """Parse and ground a PDDL problem for ``domain``."""
    prob = _parse_problem_text(domain, text, filename)
    if prob.domain_name and str(prob.domain_name) != str(domain.name):
        raise TaskError(f"{filename}: problem is for domain '{prob.domain_name}', not '{domain.name}'")
    objects = {str(o.name): _single_type(o.type_tags, f"object {o.name}", filename) for o in prob.objects}
    init: list[Atom] = []
    for x in prob.init:
        if not isinstance(x, Predicate):
            raise TaskError(f"{filename}: :init element {x} is not supported (only atoms)")
        init.append(_atom(x))
    if prob.goal is None:
        raise TaskError(f"{filename}: problem has no :goal")
    return ground(domain, objects, init, prob.goal, filename=filename)


def load_problem_file(domain: Domain, path: str) -> TaskProblem:
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise TaskError(f"{path}: cannot read the PDDL problem: {e.strerror or e}") from None
    return parse_problem(domain, text, filename=path)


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
    reqs = _requirements_text(domain)
    # a domain without :requirements gets none here either (an empty list does not parse);
    # the goal stays on line 5 for the error positions below
    text = (
        f"(define (problem goal) (:domain {domain.name})\n"
        + (f" (:requirements {reqs})\n" if reqs else "\n")
        + f" (:objects {decl})\n (:init)\n (:goal {goal_text}))"
    )
    try:
        prob = _parse_problem_text(domain, text, filename, objects)
    except TaskError as e:
        # point at the goal text, not at the problem wrapped around it
        msg = re.sub(
            r"line 5, column (\d+)",
            lambda m: f"column {max(1, int(m.group(1)) - 8)} of the goal",
            str(e),
        ).replace("cannot parse the PDDL problem", "cannot parse the goal formula")
        raise TaskError(msg) from None
    return ground(domain, objects, init, prob.goal, filename=filename)


# --------------------------------------------------------------------------- SMT planning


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
    acts = [
        (frozenset(_positive_atoms(a.pre) or set()) - problem.static_true, a.add, a.delete) for a in problem.actions
    ]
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


@dataclass(frozen=True)
class PartialState:
    """A learned constraint's context that fixes only some fluents (``true`` ones and
    ``false`` ones); ``PartialState()`` matches every state."""

    true: frozenset[Atom] = frozenset()
    false: frozenset[Atom] = frozenset()

    def __bool__(self) -> bool:
        return bool(self.true or self.false)


@dataclass
class TaskPlan:
    actions: list[GroundAction]
    states: list[frozenset[Atom]]  # states[0] = init, states[i+1] after actions[i]
    horizon: int


@dataclass
class SmtStats:
    horizon: int = 0
    solver_calls: int = 0
    solve_time: float = 0.0
    encode_time: float = 0.0
    constraints_learned: int = 0
    invariants: int = 0  # h^2 mutex pairs asserted (0 until the horizon reaches invariants_from)
    invariant_time: float = 0.0  # computing and asserting them (already part of encode_time)


class SmtPlanner:
    """Incremental SMT planner over a grounded :class:`TaskProblem` (TMKit's task layer).

    ``logic`` selects the Z3 solver (``"QF_FD"``, its SAT core, by default);
    From horizon ``invariants_from`` on (None: never) the h^2 mutexes of
    :func:`mutex_pairs` are asserted at every step.
    ``next_plan()`` returns the shortest plan not excluded by learned constraints,
    deepening the horizon as needed; ``forbid(state, action)`` excludes an action
    in a state at every step, in the same solver.
    """

    def __init__(
        self, problem: TaskProblem, max_horizon: int = 40, logic: str = "QF_FD", invariants_from: int | None = 10
    ):
        self.problem = problem
        self.max_horizon = max_horizon
        self.invariants_from = invariants_from
        self.mutexes: list[tuple[Atom, Atom]] = []
        self._mutex_tpl: z3.BoolRef | None = None
        # QF_FD: Z3's incremental SAT core (Boolean + pseudo-Boolean constraints), several
        # times faster than the general SMT core on these encodings; "" = the default solver
        self.solver = z3.SolverFor(logic) if logic else z3.Solver()
        self.stats = SmtStats()
        self._fidx = {f: i for i, f in enumerate(problem.fluents)}
        self._F: list[list[z3.BoolRef]] = []
        self._A: list[list[z3.BoolRef]] = []
        self._goal_lits: dict[int, z3.BoolRef] = {}
        self._learned: list[tuple[frozenset[Atom], int]] = []
        self._adders: dict[Atom, list[int]] = {f: [] for f in problem.fluents}
        self._deleters: dict[Atom, list[int]] = {f: [] for f in problem.fluents}
        for i, a in enumerate(problem.actions):
            for f in a.add:
                self._adders[f].append(i)
            for f in a.delete:
                self._deleters[f].append(i)
        t0 = time.perf_counter()
        self._add_state_vars()
        for f, v in zip(problem.fluents, self._F[0], strict=True):
            self.solver.add(v if f in problem.init else z3.Not(v))
        self.horizon = 0
        self.stats.encode_time += time.perf_counter() - t0

    # -- encoding
    def _add_state_vars(self) -> None:
        t = len(self._F)
        self._F.append([z3.Bool(f"f{t}_{'_'.join(f)}") for f in self.problem.fluents])

    def _formula(self, f: Formula, t: int) -> z3.BoolRef:
        if isinstance(f, Predicate):
            a = _atom(f)
            if a in self._fidx:
                return self._F[t][self._fidx[a]]
            return z3.BoolVal(a in self.problem.static_true)
        if isinstance(f, EqualTo):
            return z3.BoolVal(f.left.name == f.right.name)
        if isinstance(f, Not):
            return z3.Not(self._formula(f.argument, t))
        if isinstance(f, And):
            return z3.And([self._formula(x, t) for x in f.operands]) if f.operands else z3.BoolVal(True)
        if isinstance(f, Or):
            return z3.Or([self._formula(x, t) for x in f.operands]) if f.operands else z3.BoolVal(False)
        if isinstance(f, Imply):
            return z3.Implies(self._formula(f.operands[0], t), self._formula(f.operands[1], t))
        raise TaskError(f"unsupported construct {type(f).__name__} ({f})")

    def _state_is(self, state: frozenset[Atom] | PartialState, t: int) -> z3.BoolRef:
        if isinstance(state, PartialState):
            lits = [self._F[t][self._fidx[f]] for f in state.true if f in self._fidx]
            lits += [z3.Not(self._F[t][self._fidx[f]]) for f in state.false if f in self._fidx]
            return z3.And(lits) if lits else z3.BoolVal(True)
        return z3.And([v if f in state else z3.Not(v) for f, v in zip(self.problem.fluents, self._F[t], strict=True)])

    def _transition_template(self) -> z3.BoolRef:
        """The transition constraints over placeholder variables, built once.

        Each new step is a ``z3.substitute`` of this template (one call into Z3),
        which is much faster than building the step's terms from Python again.
        """
        if self._template is not None:
            return self._template
        k = len(self.problem.fluents)
        F0 = [z3.Bool(f"__f0_{i}") for i in range(k)]
        F1 = [z3.Bool(f"__f1_{i}") for i in range(k)]
        acts = [z3.Bool(f"__a_{j}") for j in range(len(self.problem.actions))]
        self._tpl_vars = (F0, F1, acts)
        saved = self._F
        self._F = [F0]  # _formula() reads state variables of step 0 from here
        parts: list[z3.BoolRef] = []
        if acts:
            parts.append(z3.PbEq([(a, 1) for a in acts], 1))
        else:
            parts.append(z3.BoolVal(False))
        for a, v in zip(self.problem.actions, acts, strict=True):
            parts.append(z3.Implies(v, self._formula(a.pre, 0)))
            for f in a.add:
                parts.append(z3.Or(z3.Not(v), F1[self._fidx[f]]))
            for f in a.delete:
                parts.append(z3.Or(z3.Not(v), z3.Not(F1[self._fidx[f]])))
        for f, i in self._fidx.items():
            adders = [acts[j] for j in self._adders[f]]
            deleters = [acts[j] for j in self._deleters[f]]
            parts.append(z3.Or(F0[i], z3.Not(F1[i]), *adders))
            parts.append(z3.Or(z3.Not(F0[i]), F1[i], *deleters))

        self._F = saved
        self._template = z3.And(parts)
        return self._template

    _template: z3.BoolRef | None = None

    def _add_step(self) -> None:
        """Add the transition from step t = horizon to t + 1."""
        t = self.horizon
        self._add_state_vars()
        acts = [z3.Bool(f"a{t}_{a.name}_{'_'.join(a.args)}") for a in self.problem.actions]
        self._A.append(acts)
        tpl = self._transition_template()
        F0, F1, A = self._tpl_vars
        pairs = (
            list(zip(F0, self._F[t], strict=True))
            + list(zip(F1, self._F[t + 1], strict=True))
            + list(zip(A, acts, strict=True))
        )
        self.solver.add(z3.substitute(tpl, *pairs) if pairs else tpl)
        if self._mutex_tpl is not None:
            self._add_invariants(t + 1)
        for state, ai in self._learned:
            self.solver.add(z3.Not(z3.And(self._state_is(state, t), acts[ai])))
        self.horizon = t + 1

    def _enable_invariants(self) -> None:
        """Compute the h^2 mutexes and assert them at every step, present and future.

        Done once the search gets past ``invariants_from`` steps: short problems do not
        pay for it, long ones prove too-short horizons unsatisfiable much faster."""
        t0 = time.perf_counter()
        self.mutexes = mutex_pairs(self.problem)
        self._transition_template()  # defines the placeholder variables
        F1 = self._tpl_vars[1]
        idx = self._fidx
        clauses = [z3.Or(z3.Not(F1[idx[p]]), z3.Not(F1[idx[q]])) for p, q in self.mutexes]
        self._mutex_tpl = z3.And(clauses) if clauses else z3.BoolVal(True)
        for t in range(1, self.horizon + 1):
            self._add_invariants(t)
        self.stats.invariants = len(self.mutexes)
        # part of encode_time: the caller (next_plan) times the whole set-up step
        self.stats.invariant_time += time.perf_counter() - t0

    def _add_invariants(self, t: int) -> None:
        assert self._mutex_tpl is not None
        F1 = self._tpl_vars[1]
        self.solver.add(z3.substitute(self._mutex_tpl, *zip(F1, self._F[t], strict=True)) if F1 else self._mutex_tpl)

    def _goal_lit(self, h: int) -> z3.BoolRef:
        if h not in self._goal_lits:
            g = z3.Bool(f"goal_at_{h}")
            self.solver.add(z3.Implies(g, self._formula(self.problem.goal, h)))
            self._goal_lits[h] = g
        return self._goal_lits[h]

    # -- search
    def forbid(self, state: frozenset[Atom] | PartialState, action: GroundAction) -> None:
        """Exclude ``action`` in symbolic ``state`` at every step (a learned constraint).

        ``state`` is a full state, or a :class:`PartialState` naming only the
        fluents the failure depends on."""
        ai = self.problem.actions.index(action)
        if not isinstance(state, PartialState):
            state = frozenset(f for f in state if f in self._fidx)
        self._learned.append((state, ai))
        self.stats.constraints_learned += 1
        for t in range(self.horizon):
            self.solver.add(z3.Not(z3.And(self._state_is(state, t), self._A[t][ai])))

    # a learned constraint's state is matched on the fluents it names only: an
    # empty state forbids the action everywhere

    def next_plan(
        self,
        deadline: float | None = None,
        on_horizon: Callable[[int], None] | None = None,
    ) -> TaskPlan | None:
        """The shortest plan consistent with everything learned, or None when none
        exists up to ``max_horizon``.  Raises TimeoutError past ``deadline``
        (a ``time.monotonic()`` value)."""
        h = self._first_open_horizon()
        while h <= self.max_horizon:
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"task planning timed out at horizon {h}")
            t0 = time.perf_counter()
            if self._mutex_tpl is None and self.invariants_from is not None and h >= self.invariants_from:
                self._enable_invariants()
            while self.horizon < h:
                self._add_step()
            g = self._goal_lit(h)
            self.stats.encode_time += time.perf_counter() - t0
            if on_horizon:
                on_horizon(h)
            # set on every check: a limit from an earlier call must not carry over
            self._set_timeout(None if deadline is None else max(1, int((deadline - time.monotonic()) * 1000)))
            t0 = time.perf_counter()
            res = self.solver.check(g)
            self.stats.solve_time += time.perf_counter() - t0
            self.stats.solver_calls += 1
            self.stats.horizon = h
            if res == z3.sat:
                self._open_horizon = h
                return self._extract(self.solver.model(), h)
            if res == z3.unknown:
                raise TimeoutError(f"task planning timed out at horizon {h} ({self.solver.reason_unknown()})")
            h += 1
            self._open_horizon = h
        return None

    _open_horizon = 0

    #: Z3's "no time limit" value of the ``timeout`` parameter (ms).
    NO_TIMEOUT_MS = 4294967295

    def _set_timeout(self, ms: int | None) -> None:
        """Limit the next solver check to ``ms`` milliseconds (None: no limit)."""
        self.solver_timeout_ms = self.NO_TIMEOUT_MS if ms is None else int(ms)
        self.solver.set("timeout", self.solver_timeout_ms)

    solver_timeout_ms: int = NO_TIMEOUT_MS

    def _first_open_horizon(self) -> int:
        return self._open_horizon

    def _extract(self, model: z3.ModelRef, h: int) -> TaskPlan:
        actions: list[GroundAction] = []
        for t in range(h):
            chosen = [
                a
                for a, v in zip(self.problem.actions, self._A[t], strict=True)
                if z3.is_true(model.eval(v, model_completion=True))
            ]
            actions.append(chosen[0])
        states = [self.problem.init]
        for a in actions:
            states.append(self.problem.apply(states[-1], a))
        if not self.problem.holds(self.problem.goal, states[-1]):  # pragma: no cover - encoding bug guard
            raise AssertionError("SMT plan does not reach the goal")
        return TaskPlan(actions=actions, states=states, horizon=h)


# --------------------------------------------------------------------------- problems over scenes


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
    declared = {str(o.name): _single_type(o.type_tags, f"object {o.name}", filename) for o in problem.objects}
    unknown = sorted(o for o in declared if o not in objects)
    if unknown:
        raise TaskError(
            f"{filename}: :objects names {', '.join(repr(u) for u in unknown)}, not in the scene "
            f"(scene objects: {_object_list(objects)}). With a scene, the objects come from it: "
            f"leave out :objects or use the scene's names{hint}"
        )
    given: set[Atom] = set()
    for x in problem.init:
        if not isinstance(x, Predicate):
            raise TaskError(f"{filename}: :init element {x} is not supported (only atoms)")
        given.add(_atom(x))
    if not given:
        return
    scene_init = set(init)
    key = lambda a: (a[0] == "clear", a)  # noqa: E731 - the telling atoms first
    only_problem = sorted(given - scene_init, key=key)
    only_scene = sorted(scene_init - given, key=key)
    if only_problem or only_scene:

        def show(atoms: list[Atom]) -> str:
            s = " ".join(_atom_text(a) for a in atoms[:6])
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
