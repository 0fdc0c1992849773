"""The grounded task model: atoms, ground actions, problems, formula evaluation, the task error."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field

from .formula import AND, EQ, IMPLY, NOT, OR, Formula
from .formula import text as formula_text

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
    pre: Formula  # ground formula (:mod:`.formula`)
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
    domain: object | None = field(default=None, repr=False, compare=False)

    def holds(self, formula: Formula, state: frozenset[Atom]) -> bool:
        return _eval(formula, state | self.static_true)

    def apply(self, state: frozenset[Atom], action: GroundAction) -> frozenset[Atom]:
        if not self.holds(action.pre, state):
            raise ValueError(f"{action} is not applicable")
        return frozenset((state - action.delete) | action.add)


def type_closure(domain) -> dict[str, set[str]]:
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


def atom_of(p) -> Atom:
    """The atom of a ``pddl`` library predicate (a tuple atom as it is)."""
    if isinstance(p, tuple):
        return p
    return (str(p.name), *[str(t.name) for t in p.terms])


def _eval(f: Formula, state: frozenset[Atom] | set[Atom]) -> bool:
    tag = f[0]
    if type(tag) is str:
        return f in state
    if tag == NOT:
        return not _eval(f[1], state)
    if tag == AND:
        return all(_eval(x, state) for x in f[1:])
    if tag == OR:
        return any(_eval(x, state) for x in f[1:])
    if tag == IMPLY:
        return (not _eval(f[1], state)) or _eval(f[2], state)
    if tag == EQ:
        return f[1] == f[2]
    raise TaskError(f"unsupported construct ({formula_text(f)})")


def atoms_in(f: Formula, out: set[Atom]) -> set[Atom]:
    tag = f[0]
    if type(tag) is str:
        out.add(f)
    elif tag == NOT:
        atoms_in(f[1], out)
    elif tag in (AND, OR, IMPLY):
        for x in f[1:]:
            atoms_in(x, out)
    return out


def positive_atoms(f: Formula) -> set[Atom] | None:
    """Atoms that must be true for ``f`` (None when f is not a plain conjunction)."""
    tag = f[0]
    if type(tag) is str:
        return {f}
    if tag == AND:
        out: set[Atom] = set()
        for x in f[1:]:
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
