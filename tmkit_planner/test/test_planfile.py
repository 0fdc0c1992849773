"""Plan-file parsing and writing: TMKit's lexer rules, errors, and round trips."""

from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tmkit_planner import planfile as pf
from tmkit_planner.planfile import Action, MotionPlan, Plan, PlanFileError, Reparent

SAMPLE = """\
# a TMKit plan
a PICK-UP block_a
m j1 j2 j3
p 0 0 0
p 0.5 -1 2.
r block_a hand
a STACK block_a   block_b
"""


def err(text: str) -> PlanFileError:
    with pytest.raises(PlanFileError) as info:
        pf.parse_string(text, filename="f.tmp")
    return info.value


# --------------------------------------------------------------------------- accepted input


def test_sample_parses_into_ordered_ops():
    plan = pf.parse_string(SAMPLE)
    assert [type(op).__name__ for op in plan] == ["Action", "MotionPlan", "Reparent", "Action"]
    assert plan[0] == Action("PICK-UP block_a")
    assert plan[1].variables == ("j1", "j2", "j3")
    assert plan[1].waypoints.tolist() == [[0, 0, 0], [0.5, -1, 2.0]]
    assert plan[2] == Reparent("block_a", "hand")
    assert plan[3].text == "STACK block_a   block_b"  # inner spacing kept
    assert plan.summary() == pf.PlanSummary(ops=4, actions=2, motion_plans=1, waypoints=2, reparents=1)


def test_leading_blanks_trailing_comments_crlf_and_no_final_newline():
    text = "  a   GO  home  # why\r\n\t m a b # vars\r\n  p 1 2   # first\r\n\r\n# mid\r\np 3 4\r\n r x  y #c"
    plan = pf.parse_string(text)
    assert plan[0] == Action("GO  home")
    assert plan[1].variables == ("a", "b")
    assert plan[1].waypoints.tolist() == [[1, 2], [3, 4]]
    assert plan[2] == Reparent("x", "y")


@pytest.mark.parametrize("text", ["a\n", "a   \n", "a # only a comment\n", "a#c\n", "\ta"])
def test_an_action_without_text_is_an_error(text):
    # TMKit's lexer reads no empty action (not even its own writer's bare `a`)
    e = err(text)
    assert e.line == 1 and ("no text" in e.message or "unknown statement" in e.message)


def test_there_is_no_empty_action():
    with pytest.raises(ValueError, match="empty"):
        Action("")
    with pytest.raises(ValueError, match="empty"):
        Action(" \t ")


@pytest.mark.parametrize(
    "token,value",
    [("-1", -1.0), ("2.", 2.0), ("1.5e-3", 1.5e-3), (".5", 0.5), ("+3", 3.0), ("1E+2", 100.0), ("-0.0", -0.0)],
)
def test_number_forms(token, value):
    plan = pf.parse_string(f"m q\np {token}\n")
    assert plan[0].waypoints[0, 0] == value


def test_frame_names_are_any_non_blank_characters():
    plan = pf.parse_string("r obj/1:a{b} robot::link-7.x\n")
    assert plan[0] == Reparent("obj/1:a{b}", "robot::link-7.x")


def test_comments_and_blanks_between_waypoints_keep_the_motion_open():
    text = "m a\np 1\n\n# note\n   \np 2\n" + "".join(f"p {i}\n" for i in range(20)) + "# x\np 99\n"
    plan = pf.parse_string(text)
    assert len(plan) == 1
    assert plan[0].waypoints[:, 0].tolist() == [1, 2, *range(20), 99]


def test_consecutive_motion_plans_are_separate_ops():
    plan = pf.parse_string("m a\np 1\nm a b\np 1 2\n")
    assert [len(op.variables) for op in plan] == [1, 2]


def test_fast_and_slow_paths_agree_on_large_blocks():
    rng = np.random.default_rng(1)
    w = rng.uniform(-4, 4, size=(500, 7))
    plan = Plan([MotionPlan(tuple(f"j{i}" for i in range(7)), w)])
    canonical = pf.dumps(plan)
    # the same values in unusual spellings that only the line-by-line path accepts
    odd = canonical.replace("p ", "  p\t ").replace("\n", "  \r\n")
    assert pf.parse_string(canonical) == plan
    assert pf.parse_string(odd) == plan


def test_start_configuration_plan():
    plan = pf.parse_string("m j1 j2\np 0.1 0.2\n")
    assert plan.configuration() == {"j1": 0.1, "j2": 0.2}
    with pytest.raises(ValueError, match="exactly one"):
        pf.parse_string("m j1\np 0\np 1\n").configuration()


def test_parse_file_and_stream(tmp_path):
    path = tmp_path / "plan.tmp"
    path.write_text(SAMPLE)
    assert pf.parse_file(path) == pf.parse_string(SAMPLE)
    with open(path) as f:
        assert pf.parse_stream(f) == pf.parse_string(SAMPLE)


def test_parse_file_errors_carry_the_path(tmp_path):
    path = tmp_path / "bad.tmp"
    path.write_text("a ok\nm x\np 1 2\n")
    with pytest.raises(PlanFileError) as info:
        pf.parse_file(path)
    assert info.value.filename == str(path)
    assert str(info.value).startswith(f"{path}:3:1: ")


def test_non_utf8_file_is_a_plan_file_error(tmp_path):
    path = tmp_path / "bin.tmp"
    path.write_bytes(b"a ok\na \xff\xfe\n")
    with pytest.raises(PlanFileError) as info:
        pf.parse_file(path)
    e = info.value
    assert (e.line, e.column) == (2, 3)
    assert "UTF-8" in e.message


# --------------------------------------------------------------------------- errors


def test_waypoint_without_motion_start():
    e = err("a X\n# c\np 1 2\n")
    assert (e.line, e.column) == (3, 1)
    assert "does not follow a motion plan 'm'" in e.message


def test_waypoint_after_an_action_is_not_part_of_the_previous_motion():
    e = err("m a\np 1\na X\np 2\n")
    assert e.line == 4


def test_waypoint_width_mismatch_names_both_counts():
    e = err("m a b c\np 1 2 3\np 1 2\n")
    assert (e.line, e.column) == (3, 1)
    assert "2 values" in e.message and "3 variables" in e.message and "line 1" in e.message


@pytest.mark.parametrize("token", ["1e999", "-2e400", "1" * 400])
def test_numbers_out_of_range(token):
    e = err(f"m a b\np 0 {token}\n")
    assert (e.line, e.column) == (2, 5)
    assert "out of range" in e.message and "finite" in e.message


@pytest.mark.parametrize("token", ["nan", "inf", "-inf", "NaN", "infinity", "1_0", "\u0661", "0x1p3"])
def test_words_python_reads_as_floats_are_malformed_numbers(token):
    e = err(f"m a b\np 0 {token}\n")
    assert (e.line, e.column) == (2, 5)
    assert "malformed number" in e.message


@pytest.mark.parametrize("token", ["1x", "--1", "1.2.3", "0x10", "true", "null", "[1]", "1,2", "é"])
def test_malformed_numbers(token):
    e = err(f"m a b\np 0 {token}\n")
    assert (e.line, e.column) == (2, 5)
    assert "malformed number" in e.message and token in e.message


@pytest.mark.parametrize("bad", ["true", "null", "false", "1.2.3", "nan", "2e999", "[1]"])
def test_malformed_values_inside_a_large_block_are_reported_at_their_line(bad):
    rows = ["p 0.5 1.5"] * 40
    rows[23] = f"p 0.5 {bad}"
    e = err("m a b\n" + "\n".join(rows) + "\n")
    assert (e.line, e.column) == (25, 7)


def test_unknown_statement_letters():
    e = err("a ok\nx 1 2\n")
    assert (e.line, e.column) == (2, 1)
    assert "unknown statement 'x'" in e.message
    e = err("  act now\n")
    assert (e.line, e.column) == (1, 3)
    assert "unknown statement 'act'" in e.message
    e = err("m a\np1\n")
    assert "unknown statement 'p1'" in e.message


@pytest.mark.parametrize("line,count", [("r", 0), ("r a", 1), ("r a   ", 1)])
def test_reparent_needs_exactly_two_names(line, count):
    e = err(line + "\n")
    assert f"exactly two names (FRAME NEW_PARENT), got {count}" in e.message


@pytest.mark.parametrize("line,col,word", [("r a b c", 7, "c"), ("r a # b", 7, "b"), ("r a b  xy # c", 8, "xy")])
def test_reparent_takes_no_third_name(line, col, word):
    e = err(line + "\n")
    assert (e.line, e.column) == (1, col)
    assert f"unexpected {word!r} after the two names" in e.message


def test_motion_without_variables():
    e = err("m   # none\np 1\n")
    assert (e.line, e.column) == (1, 1)
    assert "at least one variable" in e.message


def test_variable_named_twice():
    e = err("m a b a\np 1 2 3\n")
    assert (e.line, e.column) == (1, 7)
    assert "'a' named twice" in e.message


def test_motion_without_waypoints():
    e = err("m a b\na next\n")
    assert e.line == 1 and "not followed by any waypoint" in e.message
    e = err("a x\nm a b\n")
    assert e.line == 2


def test_all_errors_are_collected_first_one_raised():
    e = err("x\nm a\np 1 2\nr a\n")
    assert [(x.line, x.column) for x in e.errors] == [(1, 1), (3, 1), (4, 1)]
    assert e.errors[0] is e


def test_error_count_is_capped():
    e = err("x\n" * (pf.MAX_REPORTED_ERRORS + 50))
    assert len(e.errors) == pf.MAX_REPORTED_ERRORS


# --------------------------------------------------------------------------- model and writing


def test_model_validation():
    with pytest.raises(ValueError, match="at least one variable"):
        MotionPlan((), np.zeros((1, 0)))
    with pytest.raises(ValueError, match="named twice"):
        MotionPlan(("a", "a"), [[1, 2]])
    with pytest.raises(ValueError, match="shape"):
        MotionPlan(("a", "b"), [[1, 2, 3]])
    with pytest.raises(ValueError, match="finite"):
        MotionPlan(("a",), [[math.nan]])
    with pytest.raises(ValueError, match="at least one waypoint"):
        MotionPlan(("a",), np.zeros((0, 1)))
    with pytest.raises(ValueError, match="blanks"):
        Reparent("a b", "c")
    with pytest.raises(ValueError, match="'#'"):
        Action("x # y")
    with pytest.raises(ValueError):
        Plan(["a X"])  # type: ignore[list-item]


def test_waypoints_are_read_only_copies():
    src = np.zeros((2, 2))
    mp = MotionPlan(("a", "b"), src)
    src[0, 0] = 5
    assert mp.waypoints[0, 0] == 0
    with pytest.raises(ValueError):
        mp.waypoints[0, 0] = 1


def test_write_is_canonical_and_lossless():
    vals = [0.1, 1 / 3, -2.5e-300, 1e22, 5e-324, -0.0, 123456789.125, math.pi]
    plan = Plan([Action("A b"), MotionPlan(tuple(f"v{i}" for i in range(len(vals))), [vals]), Reparent("o", "p")])
    text = pf.dumps(plan)
    back = pf.parse_string(text)
    assert back == plan
    assert np.signbit(back[1].waypoints[0, 5])
    assert text.splitlines()[0] == "a A b"
    assert text.splitlines()[1] == "m v0 v1 v2 v3 v4 v5 v6 v7"
    assert text.splitlines()[-1] == "r o p"
    # floats are written with the shortest text that reads back exactly
    for tok, v in zip(text.splitlines()[2].split()[1:], vals, strict=True):
        assert float(tok) == v and len(tok) <= len(repr(v)) + 1


def test_write_header_and_stream(tmp_path):
    plan = pf.parse_string(SAMPLE)
    buf = io.StringIO()
    pf.write(plan, buf, header="made by a test\nsecond line")
    assert buf.getvalue().startswith("# made by a test\n# second line\na PICK-UP")
    assert pf.parse_string(buf.getvalue()) == plan
    path = tmp_path / "out.tmp"
    pf.write_file(plan, path)
    assert pf.parse_file(path) == plan
    assert not list(tmp_path.glob("*.tmp-*"))  # no temporary left behind


# --------------------------------------------------------------------------- properties

# TMKit's names: [[:graph:]]+ in the C locale; a variable name cannot start with '#'
_name = st.text(alphabet=st.characters(min_codepoint=0x21, max_codepoint=0x7E), min_size=1, max_size=12)
_var_name = _name.filter(lambda s: not s.startswith("#"))
_action_text = (
    st.text(
        alphabet=st.characters(blacklist_categories=("Zl", "Zp", "Cc", "Cs"), blacklist_characters="#"),
        min_size=1,
        max_size=30,
    )
    .map(lambda s: s.strip(" \t"))
    .filter(bool)
)
_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def _motion(draw):
    names = draw(st.lists(_var_name, min_size=1, max_size=6, unique=True))
    n = draw(st.integers(1, 30))
    rows = draw(st.lists(st.lists(_finite, min_size=len(names), max_size=len(names)), min_size=n, max_size=n))
    return MotionPlan(tuple(names), np.array(rows, dtype=np.float64).reshape(n, len(names)))


_op = st.one_of(
    _action_text.map(Action),
    st.builds(Reparent, _name, _name),
    _motion(),
)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(st.lists(_op, max_size=12))
def test_write_then_parse_is_the_identity(ops):
    plan = Plan(ops)
    text = pf.dumps(plan)
    back = pf.parse_string(text)
    assert back == plan
    # signed zeros survive too
    for a, b in zip(plan.motion_plans, back.motion_plans, strict=True):
        assert np.array_equal(np.signbit(a.waypoints), np.signbit(b.waypoints))
    assert pf.dumps(back) == text


_plan_alphabet = st.sampled_from([*list("armp# \t\r\n01-.e+x5naif,[]"), "\n", "p ", "m a b\n", "é"])


@pytest.mark.slow
@settings(max_examples=1000, deadline=None)
@given(st.lists(_plan_alphabet, max_size=80).map("".join))
def test_arbitrary_text_parses_or_raises_plan_file_error(text):
    try:
        plan = pf.parse_string(text)
    except PlanFileError as e:
        assert e.line >= 1 and e.column >= 1 and e.message
        assert all(isinstance(x, PlanFileError) for x in e.errors)
    else:
        assert pf.parse_string(pf.dumps(plan)) == plan


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_any_unicode_text_parses_or_raises_plan_file_error(text):
    with contextlib.suppress(PlanFileError):
        pf.parse_string(text)


def test_integer_minus_zero_keeps_its_sign_in_large_blocks():
    text = "m a b\n" + "p 1 2\n" * 30 + "p -0 1\n"
    plan = pf.parse_string(text)
    assert np.signbit(plan[0].waypoints[-1, 0])


@pytest.mark.parametrize("sep", ["\x1f", "\x0b", "\x0c", "\x1c", "\x85"])
def test_control_characters_are_located_errors(sep):
    # Python's str.split() treats these as blanks; TMKit's lexer does not
    rows = "".join(f"p 1{sep}2 3\n" for _ in range(20))
    e = err("m a b\n" + rows)
    assert (e.line, e.column) == (2, 4) and "control character" in e.message
    e = err(f"{sep}{sep}\n")
    assert (e.line, e.column) == (1, 1) and "control character" in e.message


@pytest.mark.parametrize("sep", ["\xa0", "\u2003", "\u3000"])
def test_only_space_and_tab_separate_tokens(sep):
    rows = "".join(f"p 1{sep}2 3\n" for _ in range(20))
    e = err("m a b\n" + rows)
    assert (e.line, e.column) == (2, 3) and "malformed number" in e.message
    e = err(f"{sep}{sep}\n")
    assert e.line == 1 and "unknown statement" in e.message


#: Any code point, lone surrogates included (``st.text()`` leaves them out; a ``str`` may hold them).
_any_char = st.characters(min_codepoint=0, max_codepoint=0x10FFFF, exclude_categories=())
_surrogate = st.characters(min_codepoint=0xD800, max_codepoint=0xDFFF, exclude_categories=())
_text_with_surrogates = st.lists(
    st.one_of(_plan_alphabet, _any_char, _surrogate, st.just("p 1 2\n"), st.just("p 0.5 -1e3\n")), max_size=120
).map("".join)


@pytest.mark.slow
@settings(max_examples=1500, deadline=None)
@given(_text_with_surrogates)
def test_any_str_with_surrogates_is_a_plan_or_a_located_plan_file_error(text):
    try:
        plan = pf.parse_string(text, filename="s.tmp")
    except PlanFileError as e:
        assert e.filename == "s.tmp" and e.line >= 1 and e.column >= 1 and e.message
        assert str(e).startswith(f"s.tmp:{e.line}:{e.column}: ")
        assert all(isinstance(x, PlanFileError) and x.line >= 1 for x in e.errors)
    else:
        assert not any("\ud800" <= c <= "\udfff" for c in text)  # a surrogate is never read into a plan
        assert pf.parse_string(pf.dumps(plan)) == plan


@pytest.mark.parametrize(
    "text,line,col",
    [
        ("a pick\ud800\n", 1, 7),
        ("# comment \udc00\n", 1, 11),
        ("m a b\np 1 2\np 1 \udfff\n", 3, 5),
        ("m a b\n" + "p 1 2\n" * 40 + "p 3 4\ud83d\n", 42, 6),  # inside a bulk block of waypoints
        ("r obj\udc80 table\n", 1, 6),
    ],
)
def test_a_lone_surrogate_is_a_located_plan_file_error(text, line, col):
    e = err(text)
    assert (e.line, e.column) == (line, col) and "lone surrogate" in e.message
