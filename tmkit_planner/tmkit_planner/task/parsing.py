"""PDDL text: domains and problems parsed with the ``pddl`` library, the constructs it lacks
filled in, quantified goals expanded, bundled domains found and domain files read."""

from __future__ import annotations

import contextlib
import functools
import itertools
import os
import re
import threading
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from .. import files as _files
from .formula import LiftedDomain, lifted_domain
from .grounded import TaskError, single_type, type_closure

if TYPE_CHECKING:
    from pddl.core import Domain, Problem

# The ``pddl`` library and lark are imported on first use: a task plan whose domain comes
# from the cache (:func:`load_task_domain`) and whose problem the plain reader takes
# (:mod:`.reader`) never needs them.

#: lark's terminal names, as a reader of PDDL sees them.
_TERMINALS = {"LPAR": "'('", "RPAR": "')'", "$END": "the end of the file", "NAME": "a name", "VARIABLE": "a ?variable"}
#: Characters a PDDL file may hold besides printable text: tab, line feed, carriage return, form feed.
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0e-\x1f\x7f]")


def _terminal(name: str) -> str:
    if "END" in name.upper() and ("$" in name or "<" in name):
        return "the end of the file"
    return _TERMINALS.get(name, ":" + name.lower().replace("_", "-") if name.isupper() and len(name) > 4 else name)


def _map_back(pos: int, inserts: list[tuple[int, int]]) -> int:
    """A position in the text after ``inserts`` ((position in the text before, length), in
    order of position) as a position in the text before them."""
    acc = 0
    for p, n in sorted(inserts):
        start = p + acc
        if pos >= start + n:
            acc += n
        elif pos >= start:
            return p
        else:
            break
    return pos - acc


def _name_position(text: str, message: str) -> int | None:
    """Where the first name quoted in ``message`` occurs in ``text`` (comments skipped), or None."""
    clean = re.sub(r";[^\n]*", lambda m: " " * len(m.group()), text)
    for name in re.findall(r"'([^'\s()]+)'", message):
        m = re.search(r"(?<![\w\-?])" + re.escape(name) + r"(?![\w\-])", clean, re.IGNORECASE)
        if m is not None:
            return m.start()
    return None


def _pddl_error(
    filename: str, what: str, e: Exception, text: str = "", passes: list[list[tuple[int, int]]] | None = None
) -> TaskError:
    """The located TaskError (``file:line:col: ...``) of a failure of the ``pddl`` library on ``text``
    (the file's own text; ``passes`` are the inserts each pass made before the library saw it)."""
    import lark

    pos: int | None = None
    if isinstance(e, lark.exceptions.UnexpectedInput):
        at = getattr(e, "pos_in_stream", None)
        if isinstance(e, lark.exceptions.UnexpectedToken) and getattr(e.token, "start_pos", None) is not None:
            at = e.token.start_pos
        if isinstance(e, lark.exceptions.UnexpectedEOF) or (
            isinstance(e, lark.exceptions.UnexpectedToken) and e.token.type == "$END"
        ):
            at, passes = len(text.rstrip()), []  # just after the last character of the file
        if at is not None:
            pos = int(at)
            for inserts in reversed(passes or []):
                pos = _map_back(pos, inserts)
        if isinstance(e, lark.exceptions.UnexpectedToken):
            tok = e.token
            got = "end of file" if tok.type == "$END" else f"'{tok.value}'"
            expected = sorted(_terminal(t) for t in (e.expected or e.accepts or ()))
        elif isinstance(e, lark.exceptions.UnexpectedCharacters):
            got = f"'{e.char}'" if pos is None or pos >= len(text) else f"'{_token_at(text, pos)}'"
            expected = sorted(_terminal(t) for t in (e.allowed or ()))
        else:
            got = "end of file"
            expected = sorted(_terminal(t) for t in (getattr(e, "expected", None) or ()))
        msg = f"unexpected {got}"
        if expected:
            msg += f"; expected {', '.join(expected[:8])}{', ...' if len(expected) > 8 else ''}"
    else:
        inner = getattr(e, "orig_exc", None) or e
        msg = str(inner).strip() or type(inner).__name__
        pos = _name_position(text, msg)
        if pos is None:
            m = re.search(r"\(\s*define\b", text, re.IGNORECASE)
            pos = m.start() if m else 0
    line, col = _line_col(text, min(pos if pos is not None else 0, len(text)))
    return TaskError(f"{filename}:{line}:{col}: cannot parse the PDDL {what}: {msg}")


def _token_at(text: str, pos: int) -> str:
    m = re.match(r"[^\s()]+", text[pos:])
    return m.group() if m else text[pos]


def check_pddl_text(text: str, filename: str, what: str) -> None:
    """Empty text, text without a parenthesis and control characters are located errors."""
    m = _CONTROL.search(text)
    if m is not None:
        line, col = _line_col(text, m.start())
        raise TaskError(
            f"{filename}:{line}:{col}: the PDDL {what} holds the control character U+{ord(m.group()):04X}: "
            "is it a binary file?"
        )
    clean = re.sub(r";[^\n]*", "", text)
    if not clean.strip():
        kind = "empty" if not text.strip() else "only comments"
        raise TaskError(f"{filename}:1:1: the PDDL {what} is {kind}: expected (define ({what.split()[-1]} NAME) ...)")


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


def _fill_action_parts(text: str, inserted: list[tuple[int, int]] | None = None) -> str:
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
    if inserted is not None:
        inserted.extend((pos, len(add)) for pos, add in sorted(inserts))
    return text


def _declare_derived(text: str, inserted: list[tuple[int, int]] | None = None) -> str:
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
        at, add = preds[1] - 1, " " + " ".join(missing)
    else:
        assert first_derived is not None
        at, add = first_derived, "(:predicates " + " ".join(missing) + ") "
    if inserted is not None:
        inserted.append((at, len(add)))
    return text[:at] + add + text[at:]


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
    check_pddl_text(text, filename, "domain")
    _unsupported_domain_constructs(text, filename)
    first: list[tuple[int, int]] = []
    second: list[tuple[int, int]] = []
    filled = _fill_action_parts(text, first)
    try:
        with _PARSERS_LOCK:
            domain = _parser("domain")(_declare_derived(filled, second))
    except Exception as e:  # the library raises lark and its own exception types
        raise _pddl_error(filename, "domain", e, text, [first, second]) from None
    for act in domain.actions:
        bad = _find_when(act.effect)
        if bad is not None:
            raise TaskError(
                f"{filename}: action '{act.name}': conditional effect {bad} is not supported "
                "(effects are literals, conjunctions and forall)"
            )
    return domain


def _find_when(f) -> object | None:
    from pddl.logic.base import And
    from pddl.logic.effects import Forall as ForallEffect
    from pddl.logic.effects import When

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
    if not os.path.exists(name_or_path) and name_or_path in bundled_domains():
        from importlib import resources

        return str(resources.files("tmkit_planner") / "domains" / f"{name_or_path}.pddl")
    return name_or_path


def read_pddl_file(path: str, kind: str = "PDDL domain") -> str:
    """The text of a PDDL file, read within its bounds (:mod:`tmkit_planner.files`: a regular
    file of at most :data:`~tmkit_planner.files.MAX_PDDL_BYTES`, UTF-8); TaskError names the
    file (and the place of a byte that is not UTF-8) when it cannot be read."""
    try:
        return _files.read_input(path, kind)
    except _files.FileRefused as e:
        raise TaskError(str(e)) from None


def read_domain_file(path: str) -> str:
    """The text of a PDDL domain file; TaskError names the file when it cannot be read."""
    return read_pddl_file(path, "PDDL domain")


def load_domain_file(path: str) -> Domain:
    """Parse a PDDL domain file (or a bundled domain by name, see :func:`bundled_domains`)."""
    path = resolve_domain(path)
    return parse_domain(read_domain_file(path), filename=path)


#: The version of the domain cache's format (part of its key): change it when what
#: :func:`.formula.lifted_domain` makes of a domain changes.
_DOMAIN_CACHE_FORMAT = 1


def _pddl_version() -> str:
    """The ``pddl`` library's version, read without importing it."""
    import importlib.util

    spec = importlib.util.find_spec("pddl")
    if spec is None or not spec.submodule_search_locations:
        return "none"
    path = os.path.join(next(iter(spec.submodule_search_locations)), "__version__.py")
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except OSError:
        return "unknown"


def load_task_domain(path: str) -> LiftedDomain:
    """A PDDL domain file (or a bundled domain by name) as grounding reads it
    (:class:`.formula.LiftedDomain`), from tmkit's cache when the same bytes were parsed
    before: the ``pddl`` library parses a domain once, later processes read its result, a
    JSON file ``pddl-domain-CRC-LENGTH.json`` in :func:`..files.cache_dir` (read only when
    :func:`..files.read_cache` trusts it; nothing in it can run code).  It is used when it
    holds the file's whole text, the library's version and the cache's format; any mismatch
    or unreadable file means a parse (and a new file when the cache is usable).  A domain the library
    refuses is never cached: its errors are the library's, located, every time."""
    import binascii
    import json

    path = resolve_domain(path)
    text = read_domain_file(path)
    # the file name from a checksum, the match by the whole text (kept in the file)
    key = f"{_DOMAIN_CACHE_FORMAT}|{_pddl_version()}"
    name = f"pddl-domain-{binascii.crc32(text.encode()):08x}-{len(text)}.json"
    data = _files.read_cache(name, "a parsed PDDL domain")
    if data is not None:
        try:
            doc = json.loads(data)
            if isinstance(doc, dict) and doc.get("key") == key and doc.get("text") == text:
                out = LiftedDomain.from_json(doc["domain"])
                out.source = (text, path)
                return out
        except Exception:  # a file half written, or of another layout: parse anew
            pass
    dom = parse_domain(text, filename=path)
    out = lifted_domain(dom)
    out.source = (text, path)
    if out.fd_text is None:
        from pddl.formatter import domain_to_string

        out.fd_text = domain_to_string(dom)
    if _files.cache_dir() is not None:
        try:
            blob = json.dumps({"key": key, "text": text, "domain": out.to_json()}, separators=(",", ":"))
        except TypeError:  # a construct the cache cannot hold (it is refused when grounded)
            return out
        _files.write_cache(name, blob.encode())
    return out


def library_domain(domain: Domain | LiftedDomain) -> Domain:
    """The ``pddl`` library's domain of ``domain`` (parsed from its file's text the first time
    for a domain read from the cache)."""
    if not isinstance(domain, LiftedDomain):
        return domain
    if domain.library is None:
        if domain.source is None:
            raise TaskError(f"the domain '{domain.name}' has no text to parse")
        text, filename = domain.source
        lib = parse_domain(text, filename)
        with contextlib.suppress(AttributeError, TypeError):
            object.__setattr__(lib, "_tmkit_lifted", domain)
        domain.library = lib
    return domain.library


def requirements_text(domain: Domain) -> str:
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
    closure = type_closure(domain)
    allobj = dict(objects)
    for c in domain.constants:
        allobj.setdefault(str(c.name), single_type(c.type_tags, f"constant {c.name}", "<domain>"))

    def objs_of(t: str) -> list[str]:
        if t == "object":
            return sorted(allobj)
        return sorted(o for o, ot in allobj.items() if t in closure.get(ot, {ot}))

    return objs_of


def parse_problem_text(domain: Domain, text: str, filename: str, objects: Mapping[str, str] | None = None) -> Problem:
    """Parse a problem; quantified goals are expanded over ``objects`` (default:
    the problem's own :objects) before the library sees them."""
    span = _goal_span(text) if _has_quantifier(text) else None
    if span is not None:
        goal_text = text[span[0] : span[1]]
        if objects is None:
            bare = parse_problem_text(domain, text[: span[0]] + "(and)" + text[span[1] :], filename, {})
            objects = {str(o.name): single_type(o.type_tags, f"object {o.name}", filename) for o in bare.objects}
        try:
            expanded = _expand_quantifiers(_sexp_parse(goal_text)[0], _objects_by_type(domain, objects))
        except (ValueError, IndexError) as e:
            raise TaskError(f"{filename}: cannot parse the goal: {e}") from None
        text = text[: span[0]] + _sexp_text(expanded) + text[span[1] :]
    return _parse_problem_text_plain(domain, text, filename)


#: One parser of each kind per process: building one loads the grammar (from :func:`_lark`'s cache;
#: compiling it takes 0.05-0.2 s); a parse holds the lock, since a problem parse sets the parser's
#: requirements.
_PARSERS: dict[str, Any] = {}
_PARSERS_LOCK = threading.RLock()

#: The version of the grammar cache's format (part of its key).
_CACHE_FORMAT = 1


def _to_json(x: Any) -> Any:
    """lark's serialised parser (dicts, lists, tuples, strings, numbers) as JSON data that keeps
    tuples and non-string keys: such a dict is ``{"{": [[key, value], ...]}``, a tuple
    ``{"(": [...]}`` (:func:`_json_hook` reads them back)."""
    if isinstance(x, dict):
        if all(type(k) is str for k in x) and "{" not in x and "(" not in x:
            return {k: _to_json(v) for k, v in x.items()}
        return {"{": [[_to_json(k), _to_json(v)] for k, v in x.items()]}
    if isinstance(x, tuple):
        return {"(": [_to_json(v) for v in x]}
    if isinstance(x, list):
        return [_to_json(v) for v in x]
    if x is None or isinstance(x, str | int | float | bool):
        return x
    raise TypeError(f"cannot cache a {type(x).__name__} of lark's parser")


def _json_hook(d: dict) -> Any:
    if len(d) == 1:
        if "{" in d:
            return {k: v for k, v in d["{"]}
        if "(" in d:
            return tuple(d["("])
    return d


def _lark(kind: str, start: str, transformer: Any) -> Any:
    """The ``pddl`` library's LALR parser of ``start``, its grammar analysis cached on disk as
    JSON data (``pddl-KIND.json`` in :func:`..files.cache_dir`; loading it takes a tenth of a
    build).  Nothing in the cache can run code: it is read with ``json`` and handed to lark's
    own deserialisation of parse tables; it is read only when :func:`..files.read_cache` trusts
    it, and keyed by the grammar, ``start``, lark's and pddl's versions and the format: any
    mismatch, unreadable or untrusted file means a build (and a new file when the cache is
    usable)."""
    import hashlib
    import json

    import lark
    import pddl
    from lark import Lark
    from lark.grammar import Rule
    from lark.lexer import TerminalDef
    from pddl.parser import GRAMMAR_FILE, PARSERS_DIRECTORY

    grammar = GRAMMAR_FILE.read_text()
    key = hashlib.sha256(
        f"{_CACHE_FORMAT}|{lark.__version__}|{pddl.__version__}|{start}|{grammar}".encode()
    ).hexdigest()
    name = f"pddl-{kind}.json"
    data = _files.read_cache(name, f"the PDDL {kind} grammar")
    if data is not None:
        try:
            doc = json.loads(data, object_hook=_json_hook)
            if isinstance(doc, dict) and doc.get("key") == key:
                return Lark._load_from_dict(doc["data"], doc["memo"], transformer=transformer)
        except Exception:  # a file half written, or of another layout: build it anew
            pass
    parser = Lark(grammar, parser="lalr", import_paths=[PARSERS_DIRECTORY], start=start, transformer=transformer)
    if _files.cache_dir() is not None:
        tables, memo = parser.memo_serialize([TerminalDef, Rule])
        tables["options"] = {k: v for k, v in tables["options"].items() if k not in _NOT_CACHED}
        try:
            text = json.dumps({"key": key, "data": _to_json(tables), "memo": _to_json(memo)}, separators=(",", ":"))
        except TypeError:
            return parser
        _files.write_cache(name, text.encode())
    return parser


#: lark's options that are objects, or given again on loading: not in the cache.
_NOT_CACHED = frozenset(
    {"import_paths", "transformer", "postlex", "lexer_callbacks", "tree_class", "_plugins", "edit_terminals"}
)


@functools.cache
def _parser_classes() -> tuple[type, type]:
    """The ``pddl`` library's domain and problem parsers, their grammar from :func:`_lark`'s cache."""
    from lark import Transformer
    from pddl.parser.domain import DomainParser
    from pddl.parser.problem import ProblemParser

    class _CachedDomainParser(DomainParser):
        def __init__(self) -> None:
            Transformer.__init__(self)
            self._transformer = self.transformer_cls()
            self._parser = _lark("domain", self.start_symbol, self._transformer)

    class _CachedProblemParser(ProblemParser):
        def __init__(self) -> None:
            Transformer.__init__(self)
            self._transformer = self.transformer_cls()
            self._parser = _lark("problem", self.start_symbol, self._transformer)

    return _CachedDomainParser, _CachedProblemParser


def _parser(kind: str) -> Any:
    p = _PARSERS.get(kind)
    if p is None:
        dom_cls, prob_cls = _parser_classes()
        p = _PARSERS[kind] = dom_cls() if kind == "domain" else prob_cls()
    return p


def _parse_problem_text_plain(domain: Domain, text: str, filename: str) -> Problem:
    from pddl.parser.domain import DomainTransformer

    with _PARSERS_LOCK:
        parser = _parser("problem")
        # the transformer keeps the last problem's objects: reset them for this one
        tr = getattr(parser, "_transformer", None)
        if tr is not None and hasattr(tr, "_objects_by_name"):
            tr._objects_by_name = {}
            tr._domain_transformer = DomainTransformer()
        return _parse_problem_text_locked(domain, text, filename, parser)


def _parse_problem_text_locked(domain: Domain, text: str, filename: str, parser: Any) -> Problem:
    # pddl 0.5.1 checks goal connectives against the requirements of an empty
    # inner domain transformer; give it the domain's requirements (extended).
    # Goals may use not/or/= whatever the domain declares (TMKit's goal files do, e.g.
    # blocks-safety-goal.pddl's (not (safety-light)) over a :typing-only domain); the
    # grounder supports them all.
    from pddl.requirements import Requirements

    reqs = set(domain.requirements)
    reqs |= {Requirements.DIS_PRECONDITION, Requirements.NEG_PRECONDITION, Requirements.EQUALITY}
    inner = getattr(getattr(parser, "_transformer", None), "_domain_transformer", None)
    if inner is not None and hasattr(inner, "_extended_requirements"):
        inner._extended_requirements = reqs
    check_pddl_text(text, filename, "problem")
    original, added = text, []
    clean = re.sub(r";[^\n]*", lambda m: " " * len(m.group()), text)
    if not re.search(r"\(\s*:init\b", clean, re.IGNORECASE):
        g = re.search(r"\(\s*:goal\b", clean, re.IGNORECASE)
        if g is not None:  # a goal-only file (TMKit's blocks-safety-goal.pddl): no facts of its own
            text = text[: g.start()] + "(:init) " + text[g.start() :]
            added.append((g.start(), len("(:init) ")))
    try:
        return parser(text)
    except Exception as e:
        raise _pddl_error(filename, "problem", e, original, [added]) from None
