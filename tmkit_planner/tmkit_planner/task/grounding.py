"""Grounding: actions over the typed objects, static and relaxed-reachability pruning,
derived predicates and quantifiers expanded.

Grounding reads the domain as plain data (:class:`.formula.LiftedDomain`; a ``pddl``
library domain is converted once) and builds ground formulas as tuples
(:mod:`.formula`): no library object is made per ground action."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from .formula import (
    AND,
    EQ,
    EXISTS,
    FORALL,
    IMPLY,
    NOT,
    OR,
    TRUE,
    UNSUPPORTED,
    WHEN,
    Formula,
    Shown,
    as_tuple,
    conj,
    disj,
    lifted_domain,
)
from .formula import text as formula_text
from .grounded import (
    Atom,
    GroundAction,
    TaskError,
    TaskProblem,
    atom_text,
    atoms_in,
    no_gc,
    object_list,
    positive_atoms,
    single_type,
    type_closure,
)


def _is_var(t: Any) -> bool:
    return isinstance(t, str) and t.startswith("?")


class _Grounder:
    """Grounds formulas and effects: quantifiers expanded over the typed objects,
    derived predicates (``:derived``) replaced by their ground definitions."""

    def __init__(
        self,
        objs_of: Callable[[str], list[str]],
        derived: Mapping[str, tuple[tuple[str, ...], Formula]],  # name -> (parameter names, body)
        filename: str,
    ) -> None:
        self.objs_of = objs_of
        self.derived = derived
        self.filename = filename

    def _arg(self, t, binding: Mapping[str, str], where: str) -> str:
        if isinstance(t, str):
            if t.startswith("?"):
                name = t[1:]
                if name not in binding:
                    raise TaskError(f"{where}: unbound variable ?{name}")
                return binding[name]
            return t
        raise TaskError(f"{where}: unsupported term {t!r} (function terms are not supported)")

    def predicate(self, atom: Atom) -> Atom:
        return atom

    def negation(self, atom: Atom) -> Formula:
        return (NOT, atom)

    def conjunction(
        self, template: list[tuple], binding: Mapping[str, str], static: frozenset[Atom], fluent_preds: set[str]
    ) -> Formula | bool:
        """A :func:`_literal_template` precondition under ``binding``, static atoms and
        equalities evaluated: what ``_simplify(formula(...))`` gives, without building the
        ground formula first."""
        parts: list[Formula] = []
        for neg, kind, name, args in template:
            vals = tuple([binding[x] if v else x for v, x in args])
            if kind == "=":
                if (vals[0] == vals[1]) == neg:
                    return False
                continue
            atom = (name, *vals)
            if name in fluent_preds:
                parts.append((NOT, atom) if neg else atom)
            elif (atom in static) == neg:
                return False
        if not parts:
            return True
        out = conj(parts)  # one literal, or the same conjunction the general path builds
        if out == TRUE:
            return True
        return out

    def atom(self, f: Atom, binding: Mapping[str, str], where: str) -> Atom:
        """The ground atom of (non-derived) ``f`` under ``binding``."""
        return (f[0], *[self._arg(t, binding, where) for t in f[1:]])

    def formula(self, f, binding: Mapping[str, str], where: str, expanding: tuple[str, ...] = ()) -> Formula:
        f = as_tuple(f)
        tag = f[0]
        if type(tag) is str:
            name = tag
            if name in self.derived:
                params, body = self.derived[name]
                if name in expanding:
                    raise TaskError(f"{self.filename}: {where}: recursive :derived predicate '{name}' is not supported")
                if len(params) != len(f) - 1:
                    raise TaskError(
                        f"{where}: derived predicate '{name}' takes {len(params)} arguments, got {len(f) - 1}"
                    )
                inner = {p: self._arg(t, binding, where) for p, t in zip(params, f[1:], strict=True)}
                return self.formula(body, inner, where, (*expanding, name))
            return self.atom(f, binding, where)
        if tag == EQ:
            return (EQ, self._arg(f[1], binding, where), self._arg(f[2], binding, where))
        if tag == NOT:
            return (NOT, self.formula(f[1], binding, where, expanding))
        if tag == AND:
            return conj([self.formula(x, binding, where, expanding) for x in f[1:]])
        if tag == OR:
            return disj([self.formula(x, binding, where, expanding) for x in f[1:]])
        if tag == IMPLY:
            return (IMPLY, self.formula(f[1], binding, where, expanding), self.formula(f[2], binding, where, expanding))
        if tag in (EXISTS, FORALL):
            parts = [self.formula(f[2], b, where, expanding) for b in self._bindings(f[1], binding, where)]
            return disj(parts) if tag == EXISTS else conj(parts)
        raise _unsupported(where, f)

    def _bindings(self, variables, binding: Mapping[str, str], where: str):
        vs = sorted(variables)
        domains = [self.objs_of(single_type(tags, f"{where}: variable ?{v}", self.filename)) for v, tags in vs]
        for combo in itertools.product(*domains):
            b = dict(binding)
            b.update({v: o for (v, _), o in zip(vs, combo, strict=True)})
            yield b

    def effect(self, f, binding: Mapping[str, str], where: str) -> tuple[set[Atom], set[Atom]]:
        add: set[Atom] = set()
        delete: set[Atom] = set()

        def walk(x, b) -> None:
            if x is None:
                return
            tag = x[0]
            if type(tag) is str:
                if tag in self.derived:
                    raise TaskError(
                        f"{where}: effect on derived predicate '{tag}' "
                        "(derived predicates cannot be changed by actions)"
                    )
                add.add(self.atom(x, b, where))
            elif tag == AND:
                for y in x[1:]:
                    walk(y, b)
            elif tag == FORALL:
                for bb in self._bindings(x[1], b, where):
                    walk(x[2], bb)
            elif tag == NOT and type(x[1][0]) is str:
                if x[1][0] in self.derived:
                    raise TaskError(
                        f"{where}: effect on derived predicate '{x[1][0]}' "
                        "(derived predicates cannot be changed by actions)"
                    )
                delete.add(self.atom(x[1], b, where))
            elif tag == WHEN:
                raise TaskError(f"{where}: conditional effect (when ...) is not supported: {x[1]}")
            else:
                raise TaskError(
                    f"{where}: effect {formula_text(x)} is not supported (effects are literals, conjunctions and "
                    "forall; no conditional or numeric effects)"
                )

        walk(as_tuple(f, True), binding)
        return add, delete - add


def _unsupported(where: str, f: Formula) -> TaskError:
    if f[0] == UNSUPPORTED:
        return TaskError(f"{where}: unsupported construct {f[1]} ({f[2]})")
    return TaskError(f"{where}: unsupported construct ({formula_text(f)})")


_ArgSpec = tuple[tuple[bool, str], ...]  # (is a variable, name) per argument


def _args_template(terms, params: set[str]) -> _ArgSpec | None:
    out = []
    for t in terms:
        if not isinstance(t, str):
            return None
        if t.startswith("?"):
            if t[1:] not in params:
                return None
            out.append((True, t[1:]))
        else:
            out.append((False, t))
    return tuple(out)


def _literal_template(f, params: set[str], derived: Mapping) -> list[tuple] | None:
    """A precondition that is one literal or a flat conjunction of literals (over the
    action's parameters, no derived predicates), as (negated, kind, name, args) entries;
    None for anything else (the general path grounds those)."""
    f = as_tuple(f)
    parts = f[1:] if f[0] == AND else (f,)
    out = []
    for x in parts:
        neg = x[0] == NOT
        y = x[1] if neg else x
        if type(y[0]) is str and y[0] not in derived:
            args = _args_template(y[1:], params)
            kind, name = "p", y[0]
        elif y[0] == EQ:
            args = _args_template(y[1:], params)
            kind, name = "=", "="
        else:
            return None
        if args is None:
            return None
        out.append((neg, kind, name, args))
    return out


_Compiled = Callable[["_Grounder", Mapping[str, str], frozenset, set], "Formula | bool"]


def _compile_literal(f, params: set[str], derived: Mapping) -> _Compiled | None:
    tpl = _literal_template(f, params, derived)
    if tpl is None:
        return None
    (n, kind, name, args) = tpl[0]

    def lit(gr, b, static, fluent_preds):
        vals = tuple([b[x] if v else x for v, x in args])
        if kind == "=":
            return (vals[0] == vals[1]) != n
        atom = (name, *vals)
        if name in fluent_preds:
            return (NOT, atom) if n else atom
        return (atom in static) != n

    return lit


def _compile_junction(f, params: set[str], derived: Mapping) -> _Compiled | None:
    subs = [_compile_formula(x, params, derived) for x in f[1:]]
    if any(c is None for c in subs):
        return None
    is_and = f[0] == AND
    op = conj if is_and else disj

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
        return parts[0] if len(parts) == 1 else op(parts)

    return junction


def _compile_imply(f, params: set[str], derived: Mapping) -> _Compiled | None:
    a, c2 = (_compile_formula(x, params, derived) for x in f[1:])
    if a is None or c2 is None:
        return None

    def imply(gr, b, static, fluent_preds):
        x, z = a(gr, b, static, fluent_preds), c2(gr, b, static, fluent_preds)
        if x is False or z is True:
            return True
        if x is True:
            return z
        if z is False:
            return (NOT, x)
        return (IMPLY, x, z)

    return imply


def _compile_formula(f, params: set[str], derived: Mapping) -> _Compiled | None:
    """A precondition of literals under and/or/not/imply (over the action's parameters, no
    derived predicates or quantifiers) as a function of the binding that returns what
    ``_simplify(formula(...))`` returns, without building the ground formula first; None
    for anything else."""
    f = as_tuple(f)
    neg = f[0] == NOT
    y = f[1] if neg else f
    if type(y[0]) is str or y[0] == EQ:
        return _compile_literal(f, params, derived)
    if neg:
        inner = _compile_formula(y, params, derived)
        if inner is None:
            return None

        def negation(gr, b, static, fluent_preds):
            x = inner(gr, b, static, fluent_preds)
            return (not x) if isinstance(x, bool) else (NOT, x)

        return negation
    if f[0] in (AND, OR):
        return _compile_junction(f, params, derived)
    if f[0] == IMPLY:
        return _compile_imply(f, params, derived)
    return None


def _effect_template(f, params: set[str], derived: Mapping) -> tuple[list, list] | None:
    """A conjunction of effect literals as (add, delete) lists of (predicate, args); None
    for anything else (forall, when, derived predicates: the general path)."""
    f = as_tuple(f, True)
    if f is None:
        return [], []
    parts = f[1:] if f[0] == AND else (f,)
    add, delete = [], []
    for x in parts:
        neg = x[0] == NOT
        y = x[1] if neg else x
        if type(y[0]) is not str or y[0] in derived:
            return None
        args = _args_template(y[1:], params)
        if args is None:
            return None
        (delete if neg else add).append((y[0], args))
    return add, delete


def _effect_predicates(f, out: set[str]) -> set[str]:
    """Names of the predicates an (ungrounded) effect changes."""
    f = as_tuple(f, True)
    if f is None:
        return out
    tag = f[0]
    if type(tag) is str:
        out.add(tag)
    elif tag == AND:
        for y in f[1:]:
            _effect_predicates(y, out)
    elif tag == FORALL:
        _effect_predicates(f[2], out)
    elif tag == NOT:
        _effect_predicates(f[1], out)
    return out


def _simplify(f: Formula, static: frozenset[Atom], fluent_preds: set[str]) -> Formula | bool:
    """Evaluate static atoms and equality; return True/False or the residual formula."""
    tag = f[0]
    if type(tag) is str:
        if tag in fluent_preds:
            return f
        return f in static
    if tag == EQ:
        return f[1] == f[2]
    if tag == NOT:
        s = _simplify(f[1], static, fluent_preds)
        return (not s) if isinstance(s, bool) else (NOT, s)
    if tag == AND:
        parts = []
        for x in f[1:]:
            s = _simplify(x, static, fluent_preds)
            if s is False:
                return False
            if s is not True:
                parts.append(s)
        return True if not parts else (parts[0] if len(parts) == 1 else conj(parts))
    if tag == OR:
        parts = []
        for x in f[1:]:
            s = _simplify(x, static, fluent_preds)
            if s is True:
                return True
            if s is not False:
                parts.append(s)
        return False if not parts else (parts[0] if len(parts) == 1 else disj(parts))
    if tag == IMPLY:
        a = _simplify(f[1], static, fluent_preds)
        b = _simplify(f[2], static, fluent_preds)
        if a is False or b is True:
            return True
        if a is True:
            return b
        if b is False:
            return (NOT, a)
        return (IMPLY, a, b)
    raise _unsupported("", f)


def _check_formula_symbols(f: Formula, predicates: Mapping[str, int], objects: Mapping[str, str], where: str) -> None:
    tag = f[0]
    if type(tag) is str:
        if tag not in predicates:
            raise TaskError(f"{where}: unknown predicate '{tag}' (known: {', '.join(sorted(predicates))})")
        if len(f) - 1 != predicates[tag]:
            raise TaskError(
                f"{where}: predicate '{tag}' takes {predicates[tag]} arguments, got {len(f) - 1} in {formula_text(f)}"
            )
        for t in f[1:]:
            if t not in objects:
                raise TaskError(f"{where}: unknown object '{t}' in {formula_text(f)} (objects: {object_list(objects)})")
    elif tag == EQ:
        for t in f[1:]:
            if t not in objects:
                raise TaskError(f"{where}: unknown object '{t}' in {formula_text(f)}")
    elif tag == NOT:
        _check_formula_symbols(f[1], predicates, objects, where)
    elif tag in (AND, OR, IMPLY):
        for x in f[1:]:
            _check_formula_symbols(x, predicates, objects, where)
    else:
        raise _unsupported(where, f)


def _check_goal_terms(f: Formula, objects: Mapping[str, str], where: str) -> None:
    """Unknown objects in a goal, named before quantifiers and derived predicates are expanded."""
    tag = f[0]
    if type(tag) is str:
        for t in f[1:]:
            if isinstance(t, str) and not t.startswith("?") and t not in objects:
                raise TaskError(f"{where}: unknown object '{t}' in {formula_text(f)} (objects: {object_list(objects)})")
    elif tag == NOT:
        _check_goal_terms(f[1], objects, where)
    elif tag in (AND, OR, IMPLY):
        for x in f[1:]:
            _check_goal_terms(x, objects, where)
    elif tag in (EXISTS, FORALL):
        _check_goal_terms(f[2], objects, where)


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
    domain,
    gr: _Grounder,
    static: frozenset[Atom],
    fluent_preds: set[str],
    filename: str,
) -> list[GroundAction]:
    """Every action schema over every typed binding whose precondition the static atoms do not refute."""
    grounded: list[GroundAction] = []
    for act_name, act_params, act_pre, act_eff in lifted_domain(domain).actions:
        where = f"action '{act_name}'"
        params = [(p, single_type(tags, f"{where} parameter ?{p}", filename)) for p, tags in act_params]
        domains = [gr.objs_of(t) for _, t in params]
        pre_schema = act_pre if act_pre is not None else TRUE
        names = {name for name, _ in params}
        fast_pre = _literal_template(pre_schema, names, gr.derived)
        compiled = _compile_formula(pre_schema, names, gr.derived) if fast_pre is None else None
        fast_eff = _effect_template(act_eff, names, gr.derived)
        pnames = [name for name, _ in params]
        for combo in itertools.product(*domains):
            binding = dict(zip(pnames, combo, strict=True))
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
                add, delete = gr.effect(act_eff, binding, where)
            grounded.append(
                GroundAction(
                    name=act_name,
                    args=tuple(combo),
                    pre=TRUE if simple is True else simple,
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
    domain,
    objects: Mapping[str, str],
    init: Iterable[Atom],
    goal,
    filename: str = "<problem>",
) -> TaskProblem:
    """Ground ``domain`` (a ``pddl`` library domain or a :class:`.formula.LiftedDomain`) over
    ``objects`` (name -> type) with initial atoms and a goal (a ``pddl`` formula or a tuple one)."""
    lifted = lifted_domain(domain)
    closure = type_closure(lifted)
    all_objects = dict(objects)
    for c, tags in lifted.constants.items():
        all_objects.setdefault(c, single_type(tags, f"constant {c}", filename))
    for name, t in all_objects.items():
        if t != "object" and t not in closure:
            raise TaskError(f"{filename}: object '{name}' has unknown type '{t}' (types: {', '.join(sorted(closure))})")
    derived = lifted.derived
    predicates = {p: n for p, n in lifted.predicates.items() if p not in derived}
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
    goal = as_tuple(goal)
    _check_goal_terms(goal, all_objects, f"{filename}: :goal")
    goal = Shown(gr.formula(goal, {}, f"{filename}: :goal"))
    _check_formula_symbols(goal, predicates, all_objects, f"{filename}: :goal")

    # fluent predicates: the ones some action changes
    fluent_preds: set[str] = set()
    for _name, _params, _pre, eff in lifted.actions:
        fluent_preds |= _effect_predicates(eff, set())
    static = frozenset(a for a in init if a[0] not in fluent_preds)
    with no_gc():
        live = _relaxed_reachable(_ground_actions(lifted, gr, static, fluent_preds, filename), init, static)
    fluents = sorted(
        {a for a in init if a[0] in fluent_preds}
        | {x for a in live for x in a.add | a.delete}
        | {x for a in live for x in atoms_in(a.pre, set()) if x[0] in fluent_preds}
        | {x for x in atoms_in(goal, set()) if x[0] in fluent_preds}
    )
    return TaskProblem(
        domain_name=lifted.name,
        objects=all_objects,
        init=frozenset(a for a in init if a[0] in fluent_preds),
        goal=goal,
        fluents=fluents,
        actions=live,
        static_true=static,
        filename=filename,
        domain=domain,
    )
