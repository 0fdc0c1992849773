"""The plan file's compiled kernel: plain waypoint lines read straight into a float64 array (ROS-free).

Callers never import this module: they take the kernel from :func:`.kernels.load`,
which gives the same function compiled ahead of time (a plain extension module that
``tmkit kernels build`` makes from this file, loaded without numba) and falls back to
this one, compiled by numba, where there is none.

:func:`waypoints` reads ``p`` lines from a byte offset on, one row of ``k`` values a
line, and stops at the first line it does not read: one that is not a ``p`` line, or
that it cannot prove valid and read exactly.  It only ever *accepts* lines; every
error, and every line outside what it reads, goes to the exact line parser
(:class:`.parser.Parser`), which reports it or reads it with ``float()``.

A line it reads: ``p``, a blank, then exactly ``k`` numbers (TMKit's number grammar,
:data:`.syntax.NUMBER`) separated by blanks, then optionally blanks and a ``#`` comment
of printable ASCII or tabs, then the line end (LF, CRLF, or the end of the buffer).

A number is read to the double nearest its decimal value, ties to even, as ``float()``
does, or not read (the line goes to the exact parser):

* up to 19 significant digits ``w`` (a ``uint64``) and a decimal exponent ``q``;
* ``w`` below 2**53 and ``|q| <= 22``: ``w`` and ``10**|q|`` are exact doubles, and one
  IEEE multiplication or division of them is correctly rounded;
* otherwise, for ``-307 <= q <= 289`` (every such value is a normal, finite double):
  ``5**q`` as a 128-bit integer ``T`` and a power of two (exact for ``0 <= q <= 55``,
  else rounded down, so that the true value lies between ``w*T`` and ``w*(T+1)``).  The
  192-bit products of the normalized ``w`` with both ends are rounded to 53 bits; when
  both ends round to the same double the value does too (rounding is monotonic), and
  that double is the answer.  When they differ (the value is within about 2**-64 of a
  half-way point) the line goes to the exact parser.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.cpython.unsafe.numbers import leading_zeros
from numba.extending import intrinsic

__all__ = ["waypoints"]

_U0 = np.uint64(0)
_U1 = np.uint64(1)
_U10 = np.uint64(10)
_U8D = np.uint64(100000000)
_ZEROS8 = np.uint64(0x3030303030303030)
_HIGH8 = np.uint64(0xF0F0F0F0F0F0F0F0)
_SIX8 = np.uint64(0x0606060606060606)
_THREE8 = np.uint64(0x3333333333333333)
_U32 = np.uint64(32)
_M32 = np.uint64(0xFFFFFFFF)
_U63 = np.uint64(63)
_TWO52 = np.uint64(1 << 52)
_TWO53 = np.uint64(1 << 53)
_Q_FAST = 22
_Q_MIN = -307
_Q_MAX = 289
#: 10**0 .. 10**22, all exact doubles.
_POW10 = np.array([10.0**i for i in range(_Q_FAST + 1)], dtype=np.float64)


@intrinsic
def _mul64(typingctx, a, b):  # pragma: no cover - compiled
    """The 128-bit product of two uint64, as (high, low)."""
    sig = types.UniTuple(types.uint64, 2)(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        wide = ir.IntType(128)
        p = builder.mul(builder.zext(args[0], wide), builder.zext(args[1], wide))
        hi = builder.trunc(builder.lshr(p, ir.Constant(wide, 64)), ir.IntType(64))
        lo = builder.trunc(p, ir.IntType(64))
        return context.make_tuple(builder, signature.return_type, (hi, lo))

    return sig, codegen


@intrinsic
def _load8(typingctx, buf, i):  # pragma: no cover - compiled
    """The 8 bytes ``buf[i:i+8]`` as a little-endian uint64 (the caller checks ``i + 8 <= len(buf)``)."""
    sig = types.uint64(buf, types.intp)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, value=args[0])
        ptr = builder.gep(ary.data, [args[1]])
        wide = builder.bitcast(ptr, ir.IntType(64).as_pointer())
        return builder.load(wide, align=1)

    return sig, codegen


@intrinsic
def _as_double(typingctx, bits):  # pragma: no cover - compiled
    """The double whose IEEE 754 bits are the uint64 ``bits``."""
    sig = types.float64(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


@njit(cache=True, nogil=True, inline="always")
def _eight_digits(v):  # pragma: no cover - compiled
    """Whether the 8 bytes of ``v`` are all ASCII digits, and their value (first byte the most significant)."""
    if ((v & _HIGH8) | (((v + _SIX8) & _HIGH8) >> np.uint64(4))) != _THREE8:
        return False, _U0
    v = v - _ZEROS8
    v = (v * _U10 + (v >> np.uint64(8))) & np.uint64(0x00FF00FF00FF00FF)
    v = (v * np.uint64(100) + (v >> np.uint64(16))) & np.uint64(0x0000FFFF0000FFFF)
    v = (v * np.uint64(10000) + (v >> _U32)) & _M32
    return True, v


@njit(cache=True, nogil=True, inline="always")
def _round192(p2, p1, p0):  # pragma: no cover - compiled
    """A 192-bit integer with bit 190 or 191 its highest, rounded to 53 bits (ties to even):
    (mantissa in [2**52, 2**53), shift) with the value about mantissa * 2**(128 + shift)."""
    sh = np.uint64(11) if (p2 >> _U63) != _U0 else np.uint64(10)
    mant = p2 >> sh
    half = _U1 << (sh - _U1)
    low = p2 & ((_U1 << sh) - _U1)
    if low > half or (low == half and (p1 != _U0 or p0 != _U0 or (mant & _U1) != _U0)):
        mant += _U1
        if mant == _TWO53:
            mant = mant >> _U1
            sh += _U1
    return mant, np.int64(sh)


@njit(cache=True, nogil=True, inline="always")
def _decimal(w, q, neg, tab_hi, tab_lo, tab_e):  # pragma: no cover - compiled
    """``w * 10**q`` correctly rounded, and whether it could be proven (see the module docstring)."""
    if w <= _TWO53 and -_Q_FAST <= q <= _Q_FAST:
        x = np.float64(w)
        x = x * _POW10[q] if q >= 0 else x / _POW10[-q]
        return (-x if neg else x), True
    if q < _Q_MIN or q > _Q_MAX:
        return 0.0, False
    # normalize w to [2**63, 2**64)
    lz = leading_zeros(w)
    wn = w << np.uint64(lz)
    i = q - _Q_MIN
    th = tab_hi[i]
    tl = tab_lo[i]
    h1, l1 = _mul64(wn, tl)
    h2, l2 = _mul64(wn, th)
    p0 = l1
    p1 = h1 + l2
    p2 = h2 + (_U1 if p1 < h1 else _U0)
    m, sh = _round192(p2, p1, p0)
    if tab_e[i] & 1:  # T rounded down: the upper end w * (T + 1) must round the same
        u0 = p0 + wn
        u1 = p1 + (_U1 if u0 < p0 else _U0)
        u2 = p2 + (_U1 if u1 < p1 else _U0)
        mu, shu = _round192(u2, u1, u0)
        if mu != m or shu != sh:
            return 0.0, False
    # the value is m * 2**e, a normal double: its biased exponent is e + 52 + 1023
    e = (tab_e[i] >> 1) + q - np.int64(lz) + 128 + sh
    bits = (np.uint64(e + 1075) << np.uint64(52)) | (m - _TWO52)
    if neg:
        bits |= _U1 << _U63
    return _as_double(bits), True


@njit(cache=True, nogil=True)
def _significant(buf, first, end):  # pragma: no cover - compiled
    """The significant digits of the digits (and point) in ``buf[first:end]``: all but leading zeros."""
    i = first
    while i < end and (buf[i] == 48 or buf[i] == 46):
        i += 1
    count = 0
    while i < end:
        if buf[i] != 46:
            count += 1
        i += 1
    return count


@njit(cache=True, nogil=True, inline="always")
def _line_end(buf, i, n):  # pragma: no cover - compiled
    """After a line's values at ``buf[i]``: an optional comment of tabs and printable ASCII, an
    optional CR, then LF or the end.  (offset of the next line, whether the line ends so)."""
    if i < n and buf[i] == 35:  # '#'
        while i < n:
            c = buf[i]
            if c == 10 or c == 13:
                break
            if c != 9 and (c < 32 or c > 126):
                return i, False
            i += 1
    if i < n and buf[i] == 13:
        i += 1
        if i < n and buf[i] != 10:
            return i, False  # a CR inside a line: the exact parser reports it
    if i < n:
        i += 1  # the LF
    return i, True


@njit(cache=True, nogil=True)
def waypoints(buf, pos, k, out, used, tab_hi, tab_lo, tab_e):  # noqa: C901  # pragma: no cover - compiled
    """Read ``p`` lines of ``k`` values from ``buf[pos:]`` into ``out[used:]``, a row after the other,
    up to the first line it does not read (or the end of ``buf``, or a full ``out``).

    Returns (rows read, offset of the first line not read: ``len(buf)`` at the end).

    One function on purpose: the number's scan split out into a function returning its
    value and offset ran 1.4 times slower (numba kept the offset out of a register)."""
    n = buf.shape[0]
    cap = out.shape[0]
    rows = 0
    while pos < n:
        if used + k > cap or buf[pos] != 112:  # 'p'
            break
        i = pos + 1
        if i >= n or (buf[i] != 32 and buf[i] != 9):
            break
        col = 0
        ok = True
        while True:
            while i < n and (buf[i] == 32 or buf[i] == 9):
                i += 1
            if i >= n:
                break
            c = buf[i]
            if c == 10 or c == 13 or c == 35:  # end of the values: LF, CR or '#'
                break
            if col >= k:
                ok = False
                break
            # one number: [+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?
            neg = False
            if c == 43 or c == 45:
                neg = c == 45
                i += 1
            # the digits, before and after the point, into w, 8 at a time where they can be (it
            # wraps past 19 significant digits: such a number is not read here)
            w = _U0
            first = i
            while i + 8 <= n:
                all8, v8 = _eight_digits(_load8(buf, i))
                if not all8:
                    break
                w = w * _U8D + v8
                i += 8
            while i < n and 48 <= buf[i] <= 57:
                w = w * _U10 + np.uint64(buf[i] - 48)
                i += 1
            digits = i - first
            if i < n and buf[i] == 46:  # '.'
                i += 1
                frac = i
                while i + 8 <= n:
                    all8, v8 = _eight_digits(_load8(buf, i))
                    if not all8:
                        break
                    w = w * _U8D + v8
                    i += 8
                while i < n and 48 <= buf[i] <= 57:
                    w = w * _U10 + np.uint64(buf[i] - 48)
                    i += 1
                q = frac - i
                digits += i - frac
            else:
                q = 0
            if digits == 0:
                ok = False
                break
            if digits > 19 and _significant(buf, first, i) > 19:
                ok = False
                break
            if i < n and (buf[i] == 101 or buf[i] == 69):  # 'e' 'E'
                i += 1
                eneg = False
                if i < n and (buf[i] == 43 or buf[i] == 45):
                    eneg = buf[i] == 45
                    i += 1
                ex = 0
                ed = 0
                while i < n and 48 <= buf[i] <= 57:
                    if ex < 100000:
                        ex = ex * 10 + np.int64(buf[i] - 48)
                    ed += 1
                    i += 1
                if ed == 0:
                    ok = False
                    break
                q = q - ex if eneg else q + ex
            if i < n:
                c = buf[i]
                if c != 32 and c != 9 and c != 10 and c != 13 and c != 35:
                    ok = False  # more in the token: not a number, the exact parser says so
                    break
            if w == _U0:
                x = -0.0 if neg else 0.0
            else:
                x, exact = _decimal(w, q, neg, tab_hi, tab_lo, tab_e)
                if not exact:
                    ok = False
                    break
            out[used + col] = x
            col += 1
        if not ok or col != k:
            break
        nxt, ok = _line_end(buf, i, n)
        if not ok:
            break
        pos = nxt
        used += k
        rows += 1
    return rows, pos
