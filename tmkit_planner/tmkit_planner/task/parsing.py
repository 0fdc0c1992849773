"""PDDL text: domains and problems parsed with the ``pddl`` library, the constructs it lacks
filled in, quantified goals expanded, bundled domains found and domain files read."""

from __future__ import annotations

import itertools
import os
import re
import threading
from collections.abc import Callable, Mapping
from importlib import resources

from pddl.core import Domain, Problem
from pddl.logic.base import And
from pddl.logic.effects import Forall as ForallEffect
from pddl.logic.effects import When
from pddl.parser.domain import DomainParser, DomainTransformer
from pddl.parser.problem import ProblemParser
from pddl.requirements import Requirements

from .model import TaskError, _single_type, _type_closure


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
    return sorted(
        p.name[: -len(".pddl")]
        for p in (resources.files("tmkit_planner") / "domains").iterdir()
        if p.name.endswith(".pddl")
    )


def resolve_domain(name_or_path: str) -> str:
    """Path of a bundled domain given by name, or ``name_or_path`` itself."""
    if not os.path.exists(name_or_path) and name_or_path in bundled_domains():
        return str(resources.files("tmkit_planner") / "domains" / f"{name_or_path}.pddl")
    return name_or_path


def read_domain_file(path: str) -> str:
    """The text of a PDDL domain file; TaskError names the file when it cannot be read."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError as e:
        raise TaskError(f"{path}: cannot read the PDDL domain: {e.strerror or e}") from None


def load_domain_file(path: str) -> Domain:
    """Parse a PDDL domain file (or a bundled domain by name, see :func:`bundled_domains`)."""
    path = resolve_domain(path)
    return parse_domain(read_domain_file(path), filename=path)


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


_parsers = threading.local()


def _problem_parser() -> ProblemParser:
    """This thread's problem parser (building its grammar takes longer than parsing a
    problem), its transformer's state reset for the next problem."""
    parser = getattr(_parsers, "problem", None)
    if parser is None:
        parser = _parsers.problem = ProblemParser()
    tr = getattr(parser, "_transformer", None)
    if tr is not None and hasattr(tr, "_objects_by_name"):
        tr._objects_by_name = {}
        tr._domain_transformer = DomainTransformer()
    return parser


def _parse_problem_text_plain(domain: Domain, text: str, filename: str) -> Problem:
    parser = _problem_parser()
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
