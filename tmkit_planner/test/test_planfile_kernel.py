"""The plan file's compiled waypoint kernel: every value it reads is ``float()``'s, every line it
does not read goes to the exact parser, and errors stay located as the exact parser locates them."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tmkit_planner import planfile as pf
from tmkit_planner.planfile import PlanFileError
from tmkit_planner.planfile import kernels as pk
from tmkit_planner.planfile.syntax import NUMBER

#: Compiled ahead of time where setup built it, else numba's JIT of the same function.
KERNEL = pk.load() or pk._choose("jit")[0]


def _read(token: str) -> float | None:
    """The kernel's value of one token on a ``p`` line of one variable (None: it left the line)."""
    data = ("p " + token + "\n").encode()
    out = np.empty(1)
    rows, pos = KERNEL(np.frombuffer(data, np.uint8), 0, 1, out, 0)
    if rows == 0:
        assert pos == 0
        return None
    assert rows == 1 and pos == len(data)
    return float(out[0])


def _same(a: float, b: float) -> bool:
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


def _check(token: str) -> None:
    x = _read(token)
    if x is not None:
        assert _same(x, float(token)), (token, x, float(token))
    # and through the parser (the kernel, then the exact parser for what it leaves), as float() gives
    text = f"m v\np {token}\n"
    try:
        want = float(token)
    except ValueError:
        want = None
    if want is None or not math.isfinite(want) or not NUMBER.fullmatch(token):
        with pytest.raises(PlanFileError):
            pf.Parser("f", kernel=KERNEL).parse(text)
        return
    got = pf.Parser("f", kernel=KERNEL).parse(text)[0].waypoints[0, 0]
    assert _same(float(got), want), (token, got, want)


# ------------------------------------------------------------------ numbers: == float()

ADVERSARIAL = [
    "0", "-0", "+0", "0.0", "-0.0", "0e999999", "-0e-999999", ".0", "0.", "-.0e5",
    "1", "-1", "+1", "1.", ".5", "5e-1", "1E5", "1e+5", "1e-5", "1e22", "1e23", "-1e-22", "1e-23",
    "9007199254740992", "9007199254740993", "9007199254740995", "18014398509481985",
    "9999999999999999999", "10000000000000000000", "99999999999999999999", "12345678901234567890123",
    "0.1", "0.2", "0.3", "2.2250738585072014e-308", "2.2250738585072011e-308", "4.9e-324", "5e-324",
    "1.7976931348623157e308", "1.7976931348623158e308", "1.7976931348623159e308", "1e308", "1e309",
    "1e-307", "1e-308", "1e-320", "1e289", "1e290", "123456789012345678e289", "1e-300",
    # half-way cases and their neighbours (the exact parser's fallback)
    "9007199254740993.0", "9007199254740993.00000000001", "9007199254740992.99999999999",
    "1.00000000000000011102230246251565404236316680908203125",
    "1.00000000000000011102230246251565404236316680908203124",
    "1.00000000000000011102230246251565404236316680908203126",
    "2.5907293009542466", "-3.141592653589793", "3.141592653589793", "0.000123456789012345678",
    "7.2057594037927933e16", "5.0216813883093446e-16", "8.98846567431158e307",
    "00000000000000000000000000001.5", "1.50000000000000000000000000000",
]  # fmt: skip


@pytest.mark.parametrize("token", ADVERSARIAL)
def test_adversarial_tokens_read_as_float_reads_them(token):
    _check(token)


def test_the_fast_path_reads_the_common_tokens_itself():
    # not a timing assert: which tokens the kernel reads without the exact parser
    for token in ["2.5907293009542466", "-0.5", "1e-5", "3", "-1.25e+3", "0", "-0"]:
        assert _read(token) is not None, token


@settings(max_examples=3000, deadline=None)
@given(st.integers(0, 2**64 - 1))
def test_every_doubles_shortest_text_reads_back_to_it(bits):
    x = struct.unpack("<d", struct.pack("<Q", bits))[0]
    if math.isfinite(x):
        for token in {repr(x), repr(x).replace("e+", "e"), f"{x:.17g}", f"{x:.17e}", f"{x:.20e}", f"{x:.15g}"}:
            _check(token)


_digits = st.text("0123456789", min_size=1, max_size=24)


@settings(max_examples=3000, deadline=None)
@given(
    st.sampled_from(["", "-", "+"]),
    _digits,
    st.one_of(st.just(""), st.just("."), _digits.map(lambda d: "." + d)),
    st.one_of(st.just(""), st.tuples(st.sampled_from("eE"), st.sampled_from(["", "+", "-"]), st.integers(0, 400))),
)
def test_random_decimal_tokens_read_as_float_reads_them(sign, whole, frac, exp):
    e = "" if exp == "" else f"{exp[0]}{exp[1]}{exp[2]}"
    _check(sign + whole + frac + e)


@settings(max_examples=2000, deadline=None)
@given(st.integers(1, 2**64 - 1), st.integers(-330, 320))
def test_mantissa_and_exponent_near_the_limits(w, q):
    for token in (f"{w}e{q}", f"-{w}e{q}", f"{w}.0e{q}", f"0.{w}e{q}"):
        _check(token)


@settings(max_examples=1000, deadline=None)
@given(st.integers(2**52, 2**53 - 1), st.integers(-1100, 960))
def test_halfway_points_between_doubles(m, e):
    # (2m + 1) * 2**(e - 1): exactly half-way between the doubles m * 2**e and (m + 1) * 2**e
    odd, j = 2 * m + 1, 1 - e
    exact = str(odd << -j) if j <= 0 else f"{odd * 5**j}e-{j}"  # its exact decimal value
    _check(exact)
    _check(f"{float(odd) * 2.0 ** (e - 1) if -1070 < e < 970 else 1.0:.25e}")  # near it, 26 digits


# ------------------------------------------------------------------ lines: kernel == exact parser


def _outcome(text: str, kernel: object):
    parser = pf.Parser("f.tmp", kernel=kernel)
    if kernel is False:
        parser._bulk = lambda block, rows: False  # type: ignore[method-assign]
    try:
        plan = parser.parse(text)
    except PlanFileError as e:
        return "error", [(x.filename, x.line, x.column, x.message) for x in e.errors]
    return "ok", [
        (type(op).__name__, op.waypoints.tobytes() if isinstance(op, pf.MotionPlan) else repr(op)) for op in plan
    ]


_tok = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(ADVERSARIAL),
    st.sampled_from(["1x", "1e", "+", ".", "1..2", "0x10", "1e5.5", "--1", "1_0", "nan", "inf", "1,", "\x0b1"]),
)
_sep = st.sampled_from([" ", " ", "  ", "\t", " \t"])
_end = st.sampled_from(["\n", "\n", "\r\n", " \n", " # c\n", "#c\r\n", "\r\r\n", " #\x7f\n", " # é\n", "\r"])


@st.composite
def _plan_text(draw):
    k = draw(st.integers(1, 4))
    lines = ["a GO", "m " + " ".join(f"v{i}" for i in range(k))]
    for _ in range(draw(st.integers(1, 30))):
        kind = draw(st.integers(0, 19))
        if kind == 0:
            lines.append(draw(st.sampled_from(["", "# note", "  p 1", "r a b", "a X", "m q", "x 1", "p"])))
            continue
        width = k if kind > 2 else draw(st.integers(0, k + 1))
        toks = [draw(_tok) for _ in range(width)]
        lines.append("p" + "".join(draw(_sep) + t for t in toks) + draw(_end).rstrip("\n"))
    return "\n".join(lines) + draw(st.sampled_from(["\n", ""]))


@settings(max_examples=1500, deadline=None)
@given(_plan_text())
def test_the_kernel_path_and_the_exact_line_parser_agree(text):
    exact = _outcome(text, kernel=False)
    assert _outcome(text, kernel=KERNEL) == exact
    assert _outcome(text, kernel=None) == exact  # what parse_string uses in this process


MALFORMED = [
    ("m a b\np 1 2\np 1 2x\n", 3, 5, "malformed number '2x'"),
    ("m a b\np 1 2\np 1\n", 3, 1, "waypoint has 1 values but the motion plan 'm' on line 1 has 2 variables"),
    ("m a b\np 1 2\np 1 2 3\n", 3, 1, "waypoint has 3 values but the motion plan 'm' on line 1 has 2 variables"),
    ("m a\np 1\np 1e999\n", 3, 3, "number '1e999' is out of range; waypoints must be finite"),
    ("m a\np 1\np 1\rp 2\n", 3, 4, "carriage return not followed by a line feed (line ends are LF or CRLF)"),
    ("m a\np 1\np 1 # \x7f\n", 3, 7, "control character U+007F is not allowed in a plan file"),
    ("m a\np 1\np 1\x0b\n", 3, 4, "control character U+000B is not allowed in a plan file"),
    ("m a\np 1\np 1..2\n", 3, 3, "malformed number '1..2'"),
    ("p 1\n", 1, 1, "waypoint 'p' does not follow a motion plan 'm' line or another 'p' line"),
]


@pytest.mark.parametrize("text,line,col,msg", MALFORMED)
def test_malformed_waypoints_keep_their_located_errors(text, line, col, msg):
    for kernel in (KERNEL, False):
        with pytest.raises(PlanFileError) as info:
            pf.Parser("f.tmp", kernel=kernel).parse(text)
        e = info.value
        assert (e.filename, e.line, e.column, e.message) == ("f.tmp", line, col, msg)


def test_a_large_plan_reads_back_exactly_through_the_kernel():
    rng = np.random.default_rng(5)
    w = rng.uniform(-np.pi, np.pi, size=(5000, 7))
    w[::11] *= 10.0 ** rng.integers(-300, 300, (len(w[::11]), 7))
    w[::13, 3] = -0.0
    plan = pf.Plan([pf.Action("GO"), pf.MotionPlan(tuple(f"j{i}" for i in range(7)), w), pf.Reparent("o", "h")])
    text = pf.dumps(plan)
    back = pf.Parser("f", kernel=KERNEL).parse(text)
    assert back == plan and np.array_equal(np.signbit(back[1].waypoints), np.signbit(w))
    # an error deep in the block is located on its line
    lines = text.split("\n")
    lines[3001] = lines[3001] + " 7"
    with pytest.raises(PlanFileError) as info:
        pf.Parser("f", kernel=KERNEL).parse("\n".join(lines))
    assert (info.value.line, info.value.column) == (3002, 1)


def test_the_kernel_refuses_arguments_of_other_types():
    if not pk.load():
        pytest.skip("no ahead-of-time kernel (the JIT checks types itself)")
    with pytest.raises(TypeError):
        KERNEL(np.zeros(4, np.int64), 0, 1, np.empty(1), 0)
