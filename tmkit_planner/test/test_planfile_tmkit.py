"""TMKit's plan-file lexer rules (``src/planfile.l``) as this project's own cases,
the agreement of the bulk and the line-by-line paths, and bounded input."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tmkit_planner import planfile as pf
from tmkit_planner.planfile import Action, MotionPlan, Plan, PlanFileError, Reparent
from tmkit_planner.planfile import kernels as pk
from tmkit_planner.planfile import parser as pf_parser
from tmkit_planner.planfile import writer as pf_writer


def ops(text: str) -> list:
    return pf.parse_string(text, filename="f.tmp").ops


def err(text: str) -> PlanFileError:
    with pytest.raises(PlanFileError) as info:
        pf.parse_string(text, filename="f.tmp")
    return info.value


def mp(names: str, *rows) -> MotionPlan:
    return MotionPlan(tuple(names.split()), np.array(rows, dtype=np.float64))


# ------------------------------------------------------------------ files TMKit's lexer accepts

TMKIT_ACCEPTS = [
    # names are [[:graph:]]+: '#' inside a name is part of it
    ("m j#1 j2\np 1 2\n", [mp("j#1 j2", [1, 2])]),
    ("r obj#1 parent\n", [Reparent("obj#1", "parent")]),
    ("r obj parent#x\n", [Reparent("obj", "parent#x")]),
    # in a reparent both names may even start with '#'
    ("r #a #b\n", [Reparent("#a", "#b")]),
    # a '#' after a blank starts a comment after m's names, after r's names
    ("m a b # c d\np 1 2\n", [mp("a b", [1, 2])]),
    ("m a b #c\np 1 2\n", [mp("a b", [1, 2])]),
    ("r a b # c\n", [Reparent("a", "b")]),
    ("r a b\t#c\n", [Reparent("a", "b")]),
    # in p and a lines '#' starts a comment anywhere
    ("m a b\np 1 2#c\n", [mp("a b", [1, 2])]),
    ("m a b\np 1 2#c\np 3 4  #\n", [mp("a b", [1, 2], [3, 4])]),
    ("a GO#home\n", [Action("GO")]),
    ("a GO home   # why\n", [Action("GO home")]),
    # action text: the rest of the line trimmed, inner blanks kept
    ("a \t PICK  UP\tx \t\n", [Action("PICK  UP\tx")]),
    # after the two names of a reparent TMKit reads on: another statement may follow
    ("r x y a GO\n", [Reparent("x", "y"), Action("GO")]),
    ("r x y m j\np 1\n", [Reparent("x", "y"), mp("j", [1])]),
    ("r x y r y z\n", [Reparent("x", "y"), Reparent("y", "z")]),
    # leading blanks, blank and comment lines, comments between waypoints
    ("  \t a x\n\n   \n# c\n\tm q\n  p 1\n# c\n\np 2\n", [Action("x"), mp("q", [1], [2])]),
    # TMKit's number forms: -?INT(.DIGITS*)?(e-?INT)?
    (
        "m q\np 01\np -0\np 2.\np 2.50\np 1e3\np 1.e3\np 1.5e-3\np 0e0\np -7.25e-01\n",
        [mp("q", [1], [-0.0], [2], [2.5], [1000], [1000], [1.5e-3], [0], [-0.725])],
    ),
    # no final line end
    ("a x", [Action("x")]),
    ("m a\np 1", [mp("a", [1])]),
    ("r a b", [Reparent("a", "b")]),
    ("# only a comment\n", []),
    ("", []),
]


@pytest.mark.parametrize("text,expected", TMKIT_ACCEPTS)
def test_files_tmkit_accepts_read_the_same_ops(text, expected):
    got = ops(text)
    assert got == expected
    for a, b in zip(got, expected, strict=True):
        if isinstance(a, MotionPlan):
            assert np.array_equal(np.signbit(a.waypoints), np.signbit(b.waypoints))


def test_signed_zero_from_tmkit_spelling():
    w = ops("m q\np -0\n")[0].waypoints
    assert np.signbit(w[0, 0])


# ------------------------------------------------------------------ files TMKit's lexer rejects

TMKIT_REJECTS = [
    ("a\n", 1, 1),  # a statement letter needs a blank after it
    ("a #c\n", 1, 1),  # an action needs text
    ("p1\n", 1, 1),
    ("ab c\n", 1, 1),
    ("x 1\n", 1, 1),
    ("m a\np 1,5\n", 2, 3),  # numbers are separated by blanks
    ("m a\np 1.2.3\n", 2, 3),
    ("m a\np 1e\n", 2, 3),
    ("m a\np -\n", 2, 3),
    ("m a\np 0x1\n", 2, 3),
    ('m a\np "1"\n', 2, 3),
    ("m a\np 'nan'\n", 2, 3),
    ("m a\x0bb\np 1\n", 1, 4),  # only space and tab are blanks
    ("m a\xa0b\np 1\n", 1, 4),  # names are ASCII ([[:graph:]] in the C locale)
    ("r a\x1cb c\n", 1, 4),
    ("r caf\xe9 b\n", 1, 6),
    ("r a b c\n", 1, 7),  # nothing but a comment or a statement after a reparent
    ("a x\x00y\n", 1, 4),  # NUL
    ("# \x07 bell\n", 1, 3),  # control characters are errors anywhere, comments included
]


@pytest.mark.parametrize("text,line,col", TMKIT_REJECTS)
def test_files_tmkit_rejects_are_located_errors(text, line, col):
    e = err(text)
    assert (e.line, e.column) == (line, col), e.message
    assert str(e).startswith(f"f.tmp:{line}:{col}: ")


# ------------------------------------------------------------------ this project's extensions

EXTENSIONS = [
    ("a x\r\nm q\r\np 1\r\nr a b\r\n", [Action("x"), mp("q", [1]), Reparent("a", "b")]),
    ("m q\np +1\np .5\np -.5\np 1E2\np 1e+2\np 2.5E-1\n", [mp("q", [1], [0.5], [-0.5], [100], [100], [0.25])]),
    ("a x  # no line end", [Action("x")]),
    ("r a b  ", [Reparent("a", "b")]),
    ("# only a comment", []),
]


@pytest.mark.parametrize("text,expected", EXTENSIONS)
def test_extensions(text, expected):
    assert ops(text) == expected


# ------------------------------------------------------------------ regressions (issue 14)


@pytest.mark.parametrize(
    "text,line,col",
    [
        ("a a\ra\n", 1, 4),  # a CR inside an action
        ("# c\ra PICK\rm j\rp 1\r", 1, 4),  # CR-only line ends: never an empty plan
        ("a x\r\r\n", 1, 4),
        ("m a\np 1\r2\n", 2, 4),
    ],
)
def test_a_lone_carriage_return_is_a_located_error(text, line, col):
    e = err(text)
    assert (e.line, e.column) == (line, col)
    assert "carriage return" in e.message


@pytest.mark.parametrize("bad", ["\xa0", "\x0b", "\x1c", "\u2028"])
def test_odd_blanks_inside_reparent_names_are_located_errors(bad):
    e = err(f"r a{bad}b c\n")
    assert (e.line, e.column) == (1, 4)


def test_quoted_numbers_are_refused_in_large_blocks_too():
    e = err("m a b\n" + 'p "1" "2"\n' * 40)
    assert (e.line, e.column) == (2, 3) and "malformed number" in e.message


def test_the_writer_writes_only_tmkit_number_spellings():
    vals = [1e16, 1e22, 1.5e-7, 5e-324, -0.0, 1e300, 123456789012345680.0, 0.1, -2.5e-300]
    text = pf.dumps(Plan([MotionPlan(tuple(f"v{i}" for i in range(len(vals))), [vals])]))
    tokens = text.splitlines()[1].split()[1:]
    assert all(pf.TMKIT_NUMBER.fullmatch(t) for t in tokens), tokens
    assert [float(t) for t in tokens] == vals


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=20))
def test_every_written_number_is_a_tmkit_number(vals):
    text = pf.dumps(Plan([MotionPlan(tuple(f"v{i}" for i in range(len(vals))), [vals])]))
    tokens = text.splitlines()[1].split()[1:]
    assert all(pf.TMKIT_NUMBER.fullmatch(t) for t in tokens), tokens


@pytest.mark.parametrize("name", ["a b", "caf\xe9", "a\x00", ""])
def test_names_the_lexer_cannot_read_back_are_refused(name):
    with pytest.raises(ValueError):
        Reparent(name, "p")
    with pytest.raises(ValueError):
        MotionPlan((name,), [[0.0]])


def test_a_variable_name_cannot_start_a_comment():
    with pytest.raises(ValueError, match="comment"):
        MotionPlan(("#a",), [[0.0]])
    assert Reparent("#a", "b").frame == "#a"  # TMKit reads it back in a reparent


@pytest.mark.parametrize("text", ["a\rb", "a\x00", "x\u2028y", "a\x1b[31m"])
def test_actions_the_lexer_cannot_read_back_are_refused(text):
    with pytest.raises(ValueError):
        Action(text)


# ------------------------------------------------------------------ bulk path == exact path


# The number spellings are built from digit strings, not drawn with st.from_regex: the
# same languages, -?[0-9]{1,4}(\.[0-9]{0,4})?(e-?[0-9]{1,3})? (TMKit's) and
# [+-]?([0-9]{1,3}\.?[0-9]{0,3}|\.[0-9]{1,3})([eE][+-]?[0-9]{1,3})? (extended), at a
# fifth of the cost per token (regex generation was most of this test's time).
def _digits(lo: int, hi: int):
    return st.text("0123456789", min_size=lo, max_size=hi)


def _maybe(s):
    return st.one_of(st.just(""), s)


_tmkit_num = st.tuples(
    st.sampled_from(["", "-"]),
    _digits(1, 4),
    _maybe(_digits(0, 4).map(lambda d: "." + d)),
    _maybe(st.tuples(st.sampled_from(["e", "e-"]), _digits(1, 3)).map("".join)),
).map("".join)
_ext_num = st.tuples(
    st.sampled_from(["", "+", "-"]),
    st.one_of(
        st.tuples(_digits(1, 3), st.sampled_from(["", "."]), _digits(0, 3)).map("".join),
        _digits(1, 3).map(lambda d: "." + d),
    ),
    _maybe(st.tuples(st.sampled_from(["e", "E"]), st.sampled_from(["", "+", "-"]), _digits(1, 3)).map("".join)),
).map("".join)
_json_num = st.floats(allow_nan=False, allow_infinity=False).map(repr)
_bad_tok = st.sampled_from(['"1"', "1,", "0x1", "nan", "-", "1e", "01.", "1..2", "e5", "-0", "+0", "1e999", ""])
_token = st.one_of(_tmkit_num, _ext_num, _json_num, _bad_tok)
_sep = st.sampled_from([" ", " ", " ", "  ", "\t"])


@st.composite
def _block(draw):
    k = draw(st.integers(1, 4))
    n = draw(st.integers(8, 40))
    lines = []
    for _ in range(n):
        width = k if draw(st.integers(0, 9)) else draw(st.integers(0, k + 1))
        toks = [draw(_token) for _ in range(width)]
        lines.append("p " + "".join(draw(_sep) + t for t in toks).lstrip(" ") if toks else "p ")
    return "m " + " ".join(f"v{i}" for i in range(k)) + "\n" + "\n".join(lines) + draw(st.sampled_from(["\n", ""]))


#: The plan-file kernel: compiled ahead of time where setup built it, else numba's JIT of the same.
KERNEL = pk.load() or pk._choose("jit")[0]


def _outcome(text: str, bulk: bool, kernel: object = False):
    """The parse of ``text``: with the compiled kernel, with the NumPy/orjson bulk path, or
    (neither) the exact line parser alone."""
    parser = pf.Parser("f.tmp", kernel=kernel)
    if not bulk:
        parser._bulk = lambda block, rows: False  # type: ignore[method-assign]
    try:
        plan = parser.parse(text)
    except PlanFileError as e:
        return "error", [(x.line, x.column, x.message) for x in e.errors]
    return "ok", [(m.variables, m.waypoints.tolist(), np.signbit(m.waypoints).tolist()) for m in plan.motion_plans]


@pytest.mark.slow
@settings(max_examples=400, deadline=None)
@given(_block())
def test_bulk_and_exact_paths_accept_the_same_inputs_with_the_same_values(text):
    exact = _outcome(text, bulk=False)
    assert _outcome(text, bulk=True) == exact
    assert _outcome(text, bulk=False, kernel=KERNEL) == exact


@pytest.mark.parametrize("zeros", [False, True])
def test_the_bulk_path_is_taken_for_canonical_blocks(zeros):
    rng = np.random.default_rng(3)
    w = rng.normal(size=(200, 3)) * 10.0 ** rng.integers(-20, 20, (200, 3))
    if zeros:  # exact zeros (held joints) take the second bulk form
        w[::3, 1] = 0.0
        w[::7, 2] = -0.0
    plan = Plan([MotionPlan(("a", "b", "c"), w)])
    text = pf.dumps(plan)
    taken = []
    parser = pf.Parser("f.tmp", kernel=False)
    real = parser._bulk
    parser._bulk = lambda block, rows: taken.append(real(block, rows)) or taken[-1]  # type: ignore[method-assign]
    back = parser.parse(text)
    assert back == plan and np.array_equal(np.signbit(back[0].waypoints), np.signbit(w))
    assert taken == [True]


# ------------------------------------------------------------------ bounded input


def test_dev_zero_is_refused_at_once():
    with pytest.raises(PlanFileError) as info:
        pf.parse_file("/dev/zero")
    e = info.value
    assert (e.filename, e.line, e.column) == ("/dev/zero", 1, 1)
    assert "not a regular file" in e.message


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "plan.fifo"
    os.mkfifo(fifo)
    result = []

    def parse_fifo() -> None:
        with pytest.raises(PlanFileError) as info:
            pf.parse_file(fifo)
        result.append(info.value)

    t = threading.Thread(target=parse_fifo)
    t.start()
    t.join(timeout=30)
    if t.is_alive():  # unblock the reader so the test run can end, then fail
        with open(fifo, "w"):
            pass
        t.join()
        pytest.fail("parse_file blocked on a FIFO")
    assert "not a regular file" in result[0].message


def test_a_directory_is_refused(tmp_path):
    with pytest.raises(PlanFileError) as info:
        pf.parse_file(tmp_path)
    e = info.value
    assert "not a regular file" in e.message


def test_files_over_the_maximum_size_are_refused(tmp_path, monkeypatch):
    path = tmp_path / "big.tmp"
    path.write_text("a x\n" * 100)
    monkeypatch.setattr(pf_parser, "MAX_FILE_BYTES", 399)
    with pytest.raises(PlanFileError) as info:
        pf.parse_file(path)
    e = info.value
    assert "larger than the maximum of 399 bytes" in e.message
    monkeypatch.setattr(pf_parser, "MAX_FILE_BYTES", 400)
    assert len(pf.parse_file(path)) == 100


def test_a_missing_file_is_the_os_error(tmp_path):
    with pytest.raises(FileNotFoundError):
        pf.parse_file(tmp_path / "nope.tmp")


def test_write_file_leaves_no_temporary_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "out.tmp"
    path.write_text("a OLD\n")

    def broken(plan, stream, header=None):
        stream.write("a PARTIAL\n")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pf_writer, "write", broken)
    with pytest.raises(OSError):
        pf.write_file(Plan([Action("NEW")]), path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.tmp"]
    assert path.read_text() == "a OLD\n"


def test_write_file_from_many_threads_at_once(tmp_path):
    path = tmp_path / "out.tmp"
    plans = [Plan([Action(f"A{i}")]) for i in range(16)]
    threads = [threading.Thread(target=pf.write_file, args=(p, path)) for p in plans]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert pf.parse_file(path) in plans
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.tmp"]
