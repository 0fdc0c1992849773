"""The grounded task model: atoms, ground actions, problems, formula evaluation, the task error."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterable, Iterator, Mapping
from typing import TYPE_CHECKING

from .formula import AND, EQ, IMPLY, NOT, OR, Formula
from .formula import text as formula_text

if TYPE_CHECKING:
    from typing import ClassVar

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


class Record:
    """A record class the way ``@dataclass`` makes one (``__init__`` by position or keyword,
    defaults, ``==`` and ``repr`` over the fields; with ``_frozen`` immutable and hashed)
    without the ``dataclasses`` module, which imports ``inspect`` (with ``dis``, ``ast`` and
    ``tokenize``: milliseconds of every task plan's start).  Subclasses list ``_fields``,
    ``_defaults`` and, when some fields are not compared or shown, ``_compared``."""

    __slots__ = ()
    _fields: tuple[str, ...] = ()
    _defaults: ClassVar[dict] = {}
    _compared: tuple[str, ...] | None = None
    _frozen = False

    def __init__(self, *args, **kw) -> None:
        fields = self._fields
        if len(args) > len(fields):
            raise TypeError(f"{type(self).__name__}() takes {len(fields)} arguments, got {len(args)}")
        values = dict(zip(fields, args, strict=False))
        for k, v in kw.items():
            if k not in fields or k in values:
                raise TypeError(f"{type(self).__name__}() got an unexpected or repeated argument {k!r}")
            values[k] = v
        for f in fields:
            if f not in values:
                if f not in self._defaults:
                    raise TypeError(f"{type(self).__name__}() is missing the argument {f!r}")
                values[f] = self._defaults[f]
            object.__setattr__(self, f, values[f])

    def _key(self) -> tuple:
        return tuple(getattr(self, f) for f in (self._compared or self._fields))

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    def __repr__(self) -> str:
        shown = ", ".join(f"{f}={getattr(self, f)!r}" for f in (self._compared or self._fields))
        return f"{type(self).__name__}({shown})"

    def __reduce__(self):
        return (type(self), tuple(getattr(self, f) for f in self._fields))

    def __init_subclass__(cls, **kw) -> None:
        super().__init_subclass__(**kw)
        if "__hash__" not in cls.__dict__:
            cls.__hash__ = (lambda self: hash(self._key())) if cls._frozen else None  # type: ignore[assignment]

    def __setattr__(self, name: str, value) -> None:
        if self._frozen:
            raise AttributeError(f"cannot assign to field {name!r} of a frozen {type(self).__name__}")
        object.__setattr__(self, name, value)

    def __delattr__(self, name: str) -> None:
        if self._frozen:
            raise AttributeError(f"cannot delete field {name!r} of a frozen {type(self).__name__}")
        object.__delattr__(self, name)


class GroundAction(Record):
    """One grounded action: ``name`` with ``args``, its precondition (a ground formula,
    :mod:`.formula`) and effects; immutable, equal and hashed by its fields."""

    __slots__ = ("add", "args", "delete", "name", "pre")
    _fields = ("name", "args", "pre", "add", "delete")
    _frozen = True

    name: str
    args: tuple[str, ...]
    pre: Formula
    add: frozenset[Atom]
    delete: frozenset[Atom]

    def __init__(
        self, name: str, args: tuple[str, ...], pre: Formula, add: frozenset[Atom], delete: frozenset[Atom]
    ) -> None:
        setattr_ = object.__setattr__
        setattr_(self, "name", name)
        setattr_(self, "args", args)
        setattr_(self, "pre", pre)
        setattr_(self, "add", add)
        setattr_(self, "delete", delete)

    def _key(self) -> tuple:
        return (self.name, self.args, self.pre, self.add, self.delete)

    def __hash__(self) -> int:
        return hash((self.name, self.args, self.pre, self.add, self.delete))

    @property
    def text(self) -> str:
        """The plan-file form, e.g. ``UNSTACK block_c block_a`` (TMKit upper-cases names)."""
        return " ".join([self.name.upper(), *self.args])

    def __str__(self) -> str:
        return "(" + " ".join([self.name, *self.args]) + ")"


class TaskProblem(Record):
    """A grounded planning problem (compared and shown without its ``domain``)."""

    _fields = ("domain_name", "objects", "init", "goal", "fluents", "actions", "static_true", "filename", "domain")
    _defaults: ClassVar[dict] = {"filename": "<problem>", "domain": None}
    _compared = _fields[:-1]

    domain_name: str
    objects: dict[str, str]  # name -> type
    init: frozenset[Atom]
    goal: Formula
    fluents: list[Atom]
    actions: list[GroundAction]
    static_true: frozenset[Atom]
    filename: str
    #: the lifted domain the problem was grounded from (Fast Downward's translator reads it)
    domain: object | None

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
