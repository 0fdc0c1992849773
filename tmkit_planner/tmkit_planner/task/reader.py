"""A plain reader of the PDDL problems most files are: objects, atoms in ``:init`` and a goal
of ``and``/``or``/``not``/``imply``/``=`` over atoms, read into the task layer's own data
(:mod:`.formula`) without the ``pddl`` library or lark.

It reads a problem only when it is sure it reads it the way the library does (the same
objects with the same types, the same atoms, the same goal formula; checked against the
library on many generated problems in the tests); anything else (another section, a
quantifier, a keyword or a character out of place, any syntax error) returns None, and the
library parses the file, with its located errors."""

from __future__ import annotations

import re

from .formula import EQ, IMPLY, NOT, Formula, conj, disj

#: a PDDL name, as the library's grammar has it
_NAME = re.compile(r"[a-zA-Z][a-zA-Z0-9\-_]*\Z")
_TOKEN = re.compile(r"[()]|[^\s()]+")
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0e-\x1f\x7f]")
#: the grammar's keywords: a name spelled like one is left to the library
_RESERVED = frozenset(
    [
        "problem",
        "define",
        "domain",
        "forall",
        "exists",
        "when",
        "object",
        "and",
        "or",
        "not",
        "imply",
        "either",
        "oneof",
        "assign",
        "scale-up",
        "scale-down",
        "increase",
        "decrease",
        "maximize",
        "minimize",
        "total-cost",
        "number",
        "at",
        "over",
        "start",
        "end",
    ]
)


class _NotPlain(Exception):
    """Not a problem this reader takes: the library reads it."""


def _name(x) -> str:
    if not isinstance(x, str) or _NAME.match(x) is None or x in _RESERVED:
        raise _NotPlain
    return x


def _sexp(text: str) -> list:
    if "\\" in text or '"' in text or "#" in text:
        raise _NotPlain
    toks = _TOKEN.findall(re.sub(r";[^\n]*", " ", text))
    stack: list[list] = [[]]
    for t in toks:
        if t == "(":
            stack.append([])
        elif t == ")":
            if len(stack) == 1:
                raise _NotPlain
            done = stack.pop()
            stack[-1].append(done)
        else:
            stack[-1].append(t)
    if len(stack) != 1 or len(stack[0]) != 1 or not isinstance(stack[0][0], list):
        raise _NotPlain
    return stack[0][0]


def _typed_names(items: list) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    pending: list[str] = []
    i = 0
    while i < len(items):
        t = items[i]
        if t == "-":
            if not pending or i + 1 >= len(items):
                raise _NotPlain
            ty = items[i + 1]
            if ty != "object":
                _name(ty)
            out += [(v, ty) for v in pending]
            pending = []
            i += 2
            continue
        pending.append(_name(t))
        i += 1
    return out + [(v, "object") for v in pending]


def _atom(x) -> tuple[str, ...]:
    if not isinstance(x, list) or not x:
        raise _NotPlain
    return tuple(_name(t) for t in x)


def _goal(x) -> Formula:
    if not isinstance(x, list) or not x:
        raise _NotPlain
    head = x[0]
    if head == "and":
        return conj([_goal(y) for y in x[1:]])
    if head == "or":
        return disj([_goal(y) for y in x[1:]])
    if head == "not" and len(x) == 2:
        return (NOT, _goal(x[1]))
    if head == "imply" and len(x) == 3:
        return (IMPLY, _goal(x[1]), _goal(x[2]))
    if head == "=" and len(x) == 3:
        return (EQ, _name(x[1]), _name(x[2]))
    return _atom(x)


def read_problem(text: str, domain_name: str, domain_requirements=(), typing: bool = True):
    """``(objects, init atoms, goal)`` of a plain problem of domain ``domain_name``
    (``objects``: name -> type, in the file's order), or None when the library must read it.
    ``domain_requirements``: the domain's (a problem may repeat them); ``typing``: whether the
    domain declares types (typed objects otherwise go to the library)."""
    if not text.isascii() or _CONTROL.search(text) is not None:
        return None  # the library's checks name the character
    try:
        top = _sexp(text)
        if len(top) < 4 or top[0] != "define":
            return None
        head, dom = top[1], top[2]
        if not (isinstance(head, list) and len(head) == 2 and head[0] == "problem"):
            return None
        _name(head[1])
        if not (isinstance(dom, list) and len(dom) == 2 and dom[0] == ":domain") or _name(dom[1]) != domain_name:
            return None
        order = (":requirements", ":objects", ":init", ":goal")
        sections: dict[str, list] = {}
        at = 0
        for sec in top[3:]:
            if not isinstance(sec, list) or not sec or sec[0] not in order[at:]:
                return None
            at = order.index(sec[0]) + 1
            sections[sec[0]] = sec[1:]
        if ":init" not in sections or ":goal" not in sections or len(sections[":goal"]) != 1:
            return None
        reqs = sections.get(":requirements")
        if reqs is not None and (not reqs or any(r not in domain_requirements for r in reqs)):
            return None
        objects: dict[str, str] = {}
        for name, ty in _typed_names(sections.get(":objects", [])):
            if name in objects or (ty != "object" and not typing):
                return None
            objects[name] = ty
        init = [_atom(x) for x in sections[":init"]]
        goal = _goal(sections[":goal"][0])
    except (_NotPlain, RecursionError):
        return None
    return objects, init, goal
