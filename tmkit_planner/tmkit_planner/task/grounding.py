"""Grounding: actions over the typed objects, static and relaxed-reachability pruning,
derived predicates and quantifiers expanded."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from pddl.core import Domain
from pddl.logic.base import And, ExistsCondition, ForallCondition, Formula, Imply, Not, Or
from pddl.logic.effects import Forall as ForallEffect
from pddl.logic.effects import When
from pddl.logic.predicates import EqualTo, Predicate
from pddl.logic.terms import Constant, Variable

from .grounded import (
    Atom,
    GroundAction,
    TaskError,
    TaskProblem,
    atom_of,
    atom_text,
    atoms_in,
    no_gc,
    object_list,
    positive_atoms,
    single_type,
    type_closure,
)


@dataclass
class _Grounder:
    """Grounds formulas and effects: quantifiers expanded over the typed objects,
    derived predicates (``:derived``) replaced by their ground definitions."""

    objs_of: Callable[[str], list[str]]
    derived: Mapping[str, tuple[tuple[str, ...], Formula]]  # name -> (parameter names, body)
    filename: str

    def __post_init__(self) -> None:
        # ground terms and atoms are built once each: the pddl library's constructors
        # validate every name, which dominated the grounding time
        self._constants: dict[str, Constant] = {}
        self._predicates: dict[Atom, Predicate] = {}
        self._negations: dict[Atom, Not] = {}

    def _arg(self, t, binding: Mapping[str, str], where: str) -> str:
        if isinstance(t, Variable):
            name = t.name
            if name not in binding:
                raise TaskError(f"{where}: unbound variable ?{name}")
            return binding[name]
        if isinstance(t, Constant):
            return str(t.name)
        raise TaskError(f"{where}: unsupported term {t!r} (function terms are not supported)")

    def constant(self, name: str) -> Constant:
        c = self._constants.get(name)
        if c is None:
            c = self._constants[name] = Constant(name)
        return c

    def predicate(self, atom: Atom) -> Predicate:
        p = self._predicates.get(atom)
        if p is None:
            p = self._predicates[atom] = Predicate(atom[0], *[self.constant(o) for o in atom[1:]])
        return p

    def negation(self, atom: Atom) -> Not:
        n = self._negations.get(atom)
        if n is None:
            n = self._negations[atom] = Not(self.predicate(atom))
        return n

    def conjunction(
        self, template: list[tuple], binding: Mapping[str, str], static: frozenset[Atom], fluent_preds: set[str]
    ) -> Formula | bool:
        """A :func:`_literal_template` precondition under ``binding``, static atoms and
        equalities evaluated: what ``_simplify(formula(...))`` gives, without building the
        ground formula first."""
        parts: list[Formula] = []
        for neg, kind, name, args in template:
            vals = tuple(binding[x] if v else x for v, x in args)
            if kind == "=":
                if (vals[0] == vals[1]) == neg:
                    return False
                continue
            atom = (name, *vals)
            if name in fluent_preds:
                parts.append(self.negation(atom) if neg else self.predicate(atom))
            elif (atom in static) == neg:
                return False
        if not parts:
            return True
        out = And(*parts)  # one literal, or the same conjunction the general path builds
        if isinstance(out, And) and not out.operands:
            return True
        return out

    def atom(self, f: Predicate, binding: Mapping[str, str], where: str) -> Atom:
        """The ground atom of (non-derived) ``f`` under ``binding``."""
        return (str(f.name), *[self._arg(t, binding, where) for t in f.terms])

    def formula(self, f: Formula, binding: Mapping[str, str], where: str, expanding: tuple[str, ...] = ()) -> Formula:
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
                inner = {p: self._arg(t, binding, where) for p, t in zip(params, f.terms, strict=True)}
                return self.formula(body, inner, where, (*expanding, name))
            return self.predicate(self.atom(f, binding, where))
        if isinstance(f, EqualTo):
            return EqualTo(
                self.constant(self._arg(f.left, binding, where)), self.constant(self._arg(f.right, binding, where))
            )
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
        domains = [self.objs_of(single_type(v.type_tags, f"{where}: variable ?{v.name}", self.filename)) for v in vs]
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
                        f"{where}: effect on derived predicate '{x.name}' "
                        "(derived predicates cannot be changed by actions)"
                    )
                add.add(self.atom(x, b, where))
            elif isinstance(x, Not) and isinstance(x.argument, Predicate):
                if str(x.argument.name) in self.derived:
                    raise TaskError(
                        f"{where}: effect on derived predicate '{x.argument.name}' "
                        "(derived predicates cannot be changed by actions)"
                    )
                delete.add(self.atom(x.argument, b, where))
            elif isinstance(x, When):
                raise TaskError(f"{where}: conditional effect (when ...) is not supported: {x}")
            else:
                raise TaskError(
                    f"{where}: effect {x} is not supported (effects are literals, conjunctions and forall; "
                    "no conditional or numeric effects)"
                )

        walk(f, binding)
        return add, delete - add


_ArgSpec = tuple[tuple[bool, str], ...]  # (is a variable, name) per argument


def _args_template(terms, params: set[str]) -> _ArgSpec | None:
    out = []
    for t in terms:
        if isinstance(t, Variable):
            if t.name not in params:
                return None
            out.append((True, str(t.name)))
        elif isinstance(t, Constant):
            out.append((False, str(t.name)))
        else:
            return None
    return tuple(out)


def _literal_template(f: Formula, params: set[str], derived: Mapping) -> list[tuple] | None:
    """A precondition that is one literal or a flat conjunction of literals (over the
    action's parameters, no derived predicates), as (negated, kind, name, args) entries;
    None for anything else (the general path grounds those)."""
    parts = f.operands if isinstance(f, And) else (f,)
    out = []
    for x in parts:
        neg = isinstance(x, Not)
        y = x.argument if neg else x
        if isinstance(y, Predicate) and str(y.name) not in derived:
            args = _args_template(y.terms, params)
            kind, name = "p", str(y.name)
        elif isinstance(y, EqualTo):
            args = _args_template((y.left, y.right), params)
            kind, name = "=", "="
        else:
            return None
        if args is None:
            return None
        out.append((neg, kind, name, args))
    return out


_Compiled = Callable[["_Grounder", Mapping[str, str], frozenset, set], "Formula | bool"]


def _compile_literal(f: Formula, params: set[str], derived: Mapping) -> _Compiled | None:
    tpl = _literal_template(f, params, derived)
    if tpl is None:
        return None
    (n, kind, name, args) = tpl[0]

    def lit(gr, b, static, fluent_preds):
        vals = tuple(b[x] if v else x for v, x in args)
        if kind == "=":
            return (vals[0] == vals[1]) != n
        atom = (name, *vals)
        if name in fluent_preds:
            return gr.negation(atom) if n else gr.predicate(atom)
        return (atom in static) != n

    return lit


def _compile_junction(f: And | Or, params: set[str], derived: Mapping) -> _Compiled | None:
    subs = [_compile_formula(x, params, derived) for x in f.operands]
    if any(c is None for c in subs):
        return None
    is_and = isinstance(f, And)
    op = And if is_and else Or

    def junction(gr, b, static, fluent_preds):
        parts = []
        for c in subs:
            x = c(gr, b, static, fluent_preds)  # type: ignore[misc]
            if x is (not is_and):
                return not is_and  # a false conjunct, a true disjunct
            if x is not is_and:
                parts.append(x)
        if not parts:
            return is_and
        return parts[0] if len(parts) == 1 else op(*parts)

    return junction


def _compile_imply(f: Imply, params: set[str], derived: Mapping) -> _Compiled | None:
    a, c2 = (_compile_formula(x, params, derived) for x in f.operands)
    if a is None or c2 is None:
        return None

    def imply(gr, b, static, fluent_preds):
        x, z = a(gr, b, static, fluent_preds), c2(gr, b, static, fluent_preds)
        if x is False or z is True:
            return True
        if x is True:
            return z
        if z is False:
            return Not(x)
        return Imply(x, z)

    return imply


def _compile_formula(f: Formula, params: set[str], derived: Mapping) -> _Compiled | None:
    """A precondition of literals under and/or/not/imply (over the action's parameters, no
    derived predicates or quantifiers) as a function of the binding that returns what
    ``_simplify(formula(...))`` returns, without building the ground formula first; None
    for anything else."""
    neg = isinstance(f, Not)
    y = f.argument if neg else f
    if isinstance(y, (Predicate, EqualTo)):
        return _compile_literal(f, params, derived)
    if neg:
        inner = _compile_formula(y, params, derived)
        if inner is None:
            return None

        def negation(gr, b, static, fluent_preds):
            x = inner(gr, b, static, fluent_preds)
            return (not x) if isinstance(x, bool) else Not(x)

        return negation
    if isinstance(f, (And, Or)):
        return _compile_junction(f, params, derived)
    if isinstance(f, Imply):
        return _compile_imply(f, params, derived)
    return None


def _effect_template(f: Formula | None, params: set[str], derived: Mapping) -> tuple[list, list] | None:
    """A conjunction of effect literals as (add, delete) lists of (predicate, args); None
    for anything else (forall, when, derived predicates: the general path)."""
    if f is None:
        return [], []
    parts = f.operands if isinstance(f, And) else (f,)
    add, delete = [], []
    for x in parts:
        neg = isinstance(x, Not)
        y = x.argument if neg else x
        if not isinstance(y, Predicate) or str(y.name) in derived:
            return None
        args = _args_template(y.terms, params)
        if args is None:
            return None
        (delete if neg else add).append((str(y.name), args))
    return add, delete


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


def _simplify(f: Formula, static: frozenset[Atom], fluent_preds: set[str]) -> Formula | bool:
    """Evaluate static atoms and equality; return True/False or the residual formula."""
    if isinstance(f, Predicate):
        if f.name in fluent_preds:
            return f
        return atom_of(f) in static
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
                raise TaskError(f"{where}: unknown object '{t.name}' in {f} (objects: {object_list(objects)})")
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
                raise TaskError(f"{where}: unknown object '{t.name}' in {f} (objects: {object_list(objects)})")
    elif isinstance(f, Not):
        _check_goal_terms(f.argument, objects, where)
    elif isinstance(f, (And, Or, Imply)):
        for x in f.operands:
            _check_goal_terms(x, objects, where)
    elif isinstance(f, (ExistsCondition, ForallCondition)):
        _check_goal_terms(f.condition, objects, where)


def _check_init(
    init: frozenset[Atom], predicates: Mapping[str, int], objects: Mapping[str, str], filename: str
) -> None:
    """Every :init atom names a known predicate with its arity and known objects."""
    for a in init:
        if a[0] not in predicates:
            raise TaskError(f"{filename}: :init uses unknown predicate '{a[0]}'")
        if len(a) - 1 != predicates[a[0]]:
            raise TaskError(
                f"{filename}: :init atom {atom_text(a)} has {len(a) - 1} arguments, '{a[0]}' takes {predicates[a[0]]}"
            )
        for o in a[1:]:
            if o not in objects:
                raise TaskError(f"{filename}: :init atom {atom_text(a)} names unknown object '{o}'")


def _ground_actions(
    domain: Domain,
    gr: _Grounder,
    static: frozenset[Atom],
    fluent_preds: set[str],
    filename: str,
) -> list[GroundAction]:
    """Every action schema over every typed binding whose precondition the static atoms do not refute."""
    grounded: list[GroundAction] = []
    for act in domain.actions:
        where = f"action '{act.name}'"
        params = [(p.name, single_type(p.type_tags, f"{where} parameter ?{p.name}", filename)) for p in act.parameters]
        domains = [gr.objs_of(t) for _, t in params]
        pre_schema = act.precondition if act.precondition is not None else And()
        names = {name for name, _ in params}
        fast_pre = _literal_template(pre_schema, names, gr.derived)
        compiled = _compile_formula(pre_schema, names, gr.derived) if fast_pre is None else None
        fast_eff = _effect_template(act.effect, names, gr.derived)
        for combo in itertools.product(*domains):
            binding = {name: o for (name, _), o in zip(params, combo, strict=True)}
            if fast_pre is not None:
                simple = gr.conjunction(fast_pre, binding, static, fluent_preds)
            elif compiled is not None:
                simple = compiled(gr, binding, static, fluent_preds)
            else:
                simple = _simplify(gr.formula(pre_schema, binding, where), static, fluent_preds)
            if simple is False:
                continue
            if fast_eff is not None:
                add = {(p, *[binding[x] if v else x for v, x in args]) for p, args in fast_eff[0]}
                delete = {(p, *[binding[x] if v else x for v, x in args]) for p, args in fast_eff[1]} - add
            else:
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
    return grounded


def _relaxed_reachable(
    grounded: list[GroundAction], init: frozenset[Atom], static: frozenset[Atom]
) -> list[GroundAction]:
    """Relaxed reachability: the actions whose positive preconditions can become true."""
    reached = set(init) | static
    live: list[GroundAction] = []
    pending = [(frozenset(positive_atoms(a.pre) or ()), a) for a in grounded]
    changed = True
    while changed:
        changed = False
        rest = []
        for need, a in pending:
            if need <= reached:
                live.append(a)  # in the order they become reachable
                if not a.add <= reached:
                    reached |= a.add
                    changed = True
            else:
                rest.append((need, a))
        pending = rest
    return live


def ground(
    domain: Domain,
    objects: Mapping[str, str],
    init: Iterable[Atom],
    goal: Formula,
    filename: str = "<problem>",
) -> TaskProblem:
    """Ground ``domain`` over ``objects`` (name -> type) with initial atoms and a goal."""
    closure = type_closure(domain)
    all_objects = dict(objects)
    for c in domain.constants:
        all_objects.setdefault(str(c.name), single_type(c.type_tags, f"constant {c.name}", filename))
    for name, t in all_objects.items():
        if t != "object" and t not in closure:
            raise TaskError(f"{filename}: object '{name}' has unknown type '{t}' (types: {', '.join(sorted(closure))})")
    derived = {
        str(d.predicate.name): (tuple(str(t.name) for t in d.predicate.terms), d.condition)
        for d in getattr(domain, "derived_predicates", ()) or ()
    }
    predicates = {str(p.name): len(p.terms) for p in domain.predicates if str(p.name) not in derived}
    init = frozenset(init)
    _check_init(init, predicates, all_objects, filename)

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
    for act in domain.actions:
        fluent_preds |= _effect_predicates(act.effect, set())
    static = frozenset(a for a in init if a[0] not in fluent_preds)
    with no_gc():
        live = _relaxed_reachable(_ground_actions(domain, gr, static, fluent_preds, filename), init, static)
    fluents = sorted(
        {a for a in init if a[0] in fluent_preds}
        | {x for a in live for x in a.add | a.delete}
        | {x for a in live for x in atoms_in(a.pre, set()) if x[0] in fluent_preds}
        | {x for x in atoms_in(goal, set()) if x[0] in fluent_preds}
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
        domain=domain,
    )
