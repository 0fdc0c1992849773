"""The grounded task model: atoms, ground actions, problems, formula evaluation, the task error."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field

from pddl.core import Domain
from pddl.logic.base import And, Formula, Imply, Not, Or
from pddl.logic.predicates import EqualTo, Predicate

Atom = tuple[str, ...]  # ("on", "block_a", "block_b")


class TaskError(ValueError):
    """Bad PDDL or an unsupported construct; the message names the file and the construct."""


@contextlib.contextmanager
def no_gc() -> Iterator[None]:
    """Cyclic garbage collection paused: grounding and translating build many small
    objects that live on, and collections over them took up to half the time."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def atom_text(a: Atom) -> str:
    return "(" + " ".join(a) + ")"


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
    #: the lifted domain the problem was grounded from (Fast Downward's translator reads it)
    domain: Domain | None = field(default=None, repr=False, compare=False)

    def holds(self, formula: Formula, state: frozenset[Atom]) -> bool:
        return _eval(formula, state | self.static_true)

    def apply(self, state: frozenset[Atom], action: GroundAction) -> frozenset[Atom]:
        if not self.holds(action.pre, state):
            raise ValueError(f"{action} is not applicable")
        return frozenset((state - action.delete) | action.add)


def type_closure(domain: Domain) -> dict[str, set[str]]:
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


def single_type(tags: Iterable, what: str, filename: str) -> str:
    tags = sorted(str(t) for t in tags)
    if len(tags) > 1:
        raise TaskError(f"{filename}: {what}: 'either' types are not supported ({tags})")
    return tags[0] if tags else "object"


def atom_of(p: Predicate) -> Atom:
    return (str(p.name), *[str(t.name) for t in p.terms])


def _eval(f: Formula, state: frozenset[Atom] | set[Atom]) -> bool:
    if isinstance(f, Predicate):
        return atom_of(f) in state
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


def atoms_in(f: Formula, out: set[Atom]) -> set[Atom]:
    if isinstance(f, Predicate):
        out.add(atom_of(f))
    elif isinstance(f, Not):
        atoms_in(f.argument, out)
    elif isinstance(f, (And, Or, Imply)):
        for x in f.operands:
            atoms_in(x, out)
    return out


def positive_atoms(f: Formula) -> set[Atom] | None:
    """Atoms that must be true for ``f`` (None when f is not a plain conjunction)."""
    if isinstance(f, Predicate):
        return {atom_of(f)}
    if isinstance(f, And):
        out: set[Atom] = set()
        for x in f.operands:
            sub = positive_atoms(x)
            if sub is None:
                continue
            out |= sub
        return out
    return set()


def object_list(objects: Mapping[str, str], limit: int = 12) -> str:
    """Objects for a message, grouped by type, long groups shortened."""
    by_type: dict[str, list[str]] = {}
    for o, t in sorted(objects.items()):
        by_type.setdefault(t, []).append(o)
    parts = []
    for t, names in by_type.items():
        shown = ", ".join(names[:limit]) + (f", ... ({len(names)} in all)" if len(names) > limit else "")
        parts.append(f"{t}: {shown}")
    return "; ".join(parts)
