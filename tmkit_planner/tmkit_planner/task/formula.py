"""Formulas as plain tuples: the task layer's ground formulas (preconditions, goals) and
its lifted domain (action schemas), without the ``pddl`` library's objects.

An atom is a tuple of strings, ``("on", "a", "b")``; in a lifted formula a term that
starts with ``?`` is a variable (``("on", "?x", "b")``).  Every other node is a tuple
whose first element is an int tag:

* ``(NOT, f)``, ``(AND, f1, ...)``, ``(OR, f1, ...)``, ``(IMPLY, a, b)``, ``(EQ, s, t)``;
  ``(AND,)`` is true, ``(OR,)`` false;
* lifted only: ``(EXISTS, vars, f)`` and ``(FORALL, vars, f)`` (``vars``: ``(name, type
  tags)`` pairs, names without ``?``; ``FORALL`` also in effects), ``(WHEN, text)`` (a
  conditional effect) and ``(UNSUPPORTED, kind, text)`` (anything else, refused when
  grounded).

:func:`conj` and :func:`disj` build conjunctions and disjunctions the way the ``pddl``
library's ``And`` and ``Or`` do (duplicates dropped, nested ones flattened, one operand
stands for itself), so groundings are the formulas they were with the library's objects.
Tuples hash and compare in C: a ground action (its precondition included) is a cheap
dictionary key.
"""

from __future__ import annotations

import contextlib
from typing import Any

NOT, AND, OR, IMPLY, EQ, EXISTS, FORALL, WHEN, UNSUPPORTED = range(9)

#: the formula that always holds
TRUE: tuple = (AND,)

Formula = tuple  # an atom or a tagged node, see the module's docstring

_SYMBOL = {NOT: "not", AND: "and", OR: "or", IMPLY: "imply", EQ: "="}


def is_atom(f: Formula) -> bool:
    return type(f[0]) is str


def _junction(tag: int, parts) -> Formula:
    ops = list(dict.fromkeys(parts))
    if len(ops) == 1:
        return ops[0]
    if len(ops) > 1 and any(type(x[0]) is int and x[0] == tag for x in ops):
        seen: set = set()
        flat = []
        stack = ops[::-1]
        while stack:
            x = stack.pop()
            if type(x[0]) is int and x[0] == tag:
                stack.extend(reversed(x[1:]))
            elif x not in seen:
                seen.add(x)
                flat.append(x)
        if len(flat) == 1:
            return flat[0]
        ops = flat
    return (tag, *ops)


def conj(parts) -> Formula:
    """``(and parts...)`` as the ``pddl`` library's ``And(*parts)`` builds it."""
    return _junction(AND, parts)


def disj(parts) -> Formula:
    """``(or parts...)`` as the ``pddl`` library's ``Or(*parts)`` builds it."""
    return _junction(OR, parts)


def text(f: Formula) -> str:
    """PDDL text of a formula, as the ``pddl`` library prints it: ``(and (on a b) (not (clear a)))``."""
    tag = f[0]
    if type(tag) is str:
        return "(" + " ".join(f) + ")"
    if tag in _SYMBOL:
        return f"({_SYMBOL[tag]} {' '.join(t if isinstance(t, str) else text(t) for t in f[1:])})"
    if tag in (EXISTS, FORALL):
        vs = " ".join(f"?{v}" + (f" - {' '.join(tags)}" if tags else "") for v, tags in f[1])
        return f"({'exists' if tag == EXISTS else 'forall'} ({vs}) {text(f[2])})"
    return str(f[-1])


class Shown(tuple):
    """A formula that prints as PDDL text (``str``), as the ``pddl`` library's formulas do;
    equal to, and hashed as, the plain tuple.  A grounded problem's goal is one."""

    __slots__ = ()

    def __str__(self) -> str:
        return text(self)


# --------------------------------------------------------------------------- from the pddl library


def _term(t: Any) -> Any:
    from pddl.logic.terms import Constant, Variable

    if isinstance(t, Variable):
        return "?" + str(t.name)
    if isinstance(t, Constant):
        return str(t.name)
    return t  # refused with its place when grounded


def _vars(variables) -> tuple:
    return tuple((str(v.name), tuple(sorted(str(x) for x in v.type_tags))) for v in variables)


def lift(f: Any, effect: bool = False) -> Formula | None:
    """A ``pddl`` library formula (a condition, or with ``effect`` an effect) as a tuple
    formula; None stays None."""
    if f is None:
        return None
    from pddl.logic.base import And, ExistsCondition, ForallCondition, Imply, Not, Or
    from pddl.logic.effects import Forall as ForallEffect
    from pddl.logic.effects import When
    from pddl.logic.predicates import EqualTo, Predicate

    if isinstance(f, Predicate):
        return (str(f.name), *(_term(t) for t in f.terms))
    if isinstance(f, EqualTo):
        return (EQ, _term(f.left), _term(f.right))
    if isinstance(f, Not):
        return (NOT, lift(f.argument, effect))
    if isinstance(f, And):
        return (AND, *(lift(x, effect) for x in f.operands))
    if isinstance(f, Or):
        return (OR, *(lift(x, effect) for x in f.operands))
    if isinstance(f, Imply):
        return (IMPLY, lift(f.operands[0], effect), lift(f.operands[1], effect))
    if isinstance(f, ExistsCondition | ForallCondition):
        return (EXISTS if isinstance(f, ExistsCondition) else FORALL, _vars(f.variables), lift(f.condition, effect))
    if isinstance(f, ForallEffect):
        return (FORALL, _vars(f.variables), lift(f.effect, True))
    if isinstance(f, When):
        return (WHEN, str(f))
    return (UNSUPPORTED, type(f).__name__, str(f))


def as_tuple(f: Any, effect: bool = False) -> Formula | None:
    """``f`` as a tuple formula: tuples (and None) as they are, ``pddl`` formulas lifted."""
    return f if f is None or isinstance(f, tuple) else lift(f, effect)


class LiftedDomain:
    """A PDDL domain as grounding reads it, in plain data (no ``pddl`` library objects):
    ``types`` (type -> parent or None), ``constants`` (name -> type tags), ``predicates``
    (name -> arity, derived ones included), ``derived`` (name -> (parameter names, body)),
    ``actions`` ((name, ((parameter, type tags), ...), precondition, effect) each, tuple
    formulas or None) and ``fd_text``, the domain's text for Fast Downward's translator."""

    __slots__ = (
        "actions",
        "constants",
        "derived",
        "fd_text",
        "library",
        "name",
        "predicates",
        "requirements",
        "source",
        "types",
    )

    def __init__(self, name, requirements, types, constants, predicates, derived, actions, fd_text=None):
        #: the ``pddl`` library's domain, when made (see :func:`.parsing.library_domain`)
        self.library: Any = None
        #: (text, filename) of the domain file, to parse it with the library when needed
        self.source: tuple[str, str] | None = None
        self.name = name
        self.requirements = tuple(requirements)
        self.types = dict(types)
        self.constants = dict(constants)
        self.predicates = dict(predicates)
        self.derived = dict(derived)
        self.actions = list(actions)
        self.fd_text = fd_text

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "requirements": list(self.requirements),
            "types": self.types,
            "constants": {k: list(v) for k, v in self.constants.items()},
            "predicates": self.predicates,
            "derived": {k: [list(p), _dump(b)] for k, (p, b) in self.derived.items()},
            "actions": [[n, [[p, list(t)] for p, t in ps], _dump(pre), _dump(eff)] for n, ps, pre, eff in self.actions],
            "fd_text": self.fd_text,
        }

    @classmethod
    def from_json(cls, d: dict) -> LiftedDomain:
        return cls(
            d["name"],
            d["requirements"],
            d["types"],
            {k: tuple(v) for k, v in d["constants"].items()},
            d["predicates"],
            {k: (tuple(p), _load(b)) for k, (p, b) in d["derived"].items()},
            [(n, tuple((p, tuple(t)) for p, t in ps), _load(pre), _load(eff)) for n, ps, pre, eff in d["actions"]],
            d["fd_text"],
        )


def _dump(f: Any) -> Any:
    """A tuple formula as JSON data (lists; a variable list of a quantifier stays a list of pairs)."""
    if f is None or isinstance(f, str):
        return f
    if not isinstance(f, tuple):
        raise TypeError(f"cannot store a {type(f).__name__} in a formula")
    if type(f[0]) is int and f[0] in (EXISTS, FORALL):
        return [f[0], [[v, list(t)] for v, t in f[1]], _dump(f[2])]
    return [x if isinstance(x, int | str) else _dump(x) for x in f]


def _load(x: Any) -> Any:
    if x is None or isinstance(x, str):
        return x
    if type(x[0]) is int and x[0] in (EXISTS, FORALL):
        return (x[0], tuple((v, tuple(t)) for v, t in x[1]), _load(x[2]))
    return tuple(y if isinstance(y, int | str) else _load(y) for y in x)


def lifted_domain(domain: Any) -> LiftedDomain:
    """A ``pddl`` library domain as a :class:`LiftedDomain` (a LiftedDomain as it is); the
    conversion of a domain object is kept on it."""
    if isinstance(domain, LiftedDomain):
        return domain
    cached = getattr(domain, "_tmkit_lifted", None)
    if cached is not None:
        return cached
    derived = {
        str(d.predicate.name): (tuple(str(t.name) for t in d.predicate.terms), lift(d.condition))
        for d in getattr(domain, "derived_predicates", ()) or ()
    }
    out = LiftedDomain(
        name=str(domain.name),
        requirements=sorted(str(r) for r in domain.requirements),
        types={str(k): (str(v) if v is not None else None) for k, v in domain.types.items()},
        constants={str(c.name): tuple(sorted(str(t) for t in c.type_tags)) for c in domain.constants},
        predicates={str(p.name): len(p.terms) for p in domain.predicates},
        derived=derived,
        actions=[
            (
                str(a.name),
                tuple((str(p.name), tuple(sorted(str(t) for t in p.type_tags))) for p in a.parameters),
                lift(a.precondition),
                lift(a.effect, True),
            )
            for a in domain.actions
        ],
    )
    out.library = domain
    with contextlib.suppress(AttributeError, TypeError):  # a domain object that takes no attribute
        object.__setattr__(domain, "_tmkit_lifted", out)
    return out
