"""The plan file's compiled kernel (:mod:`.kernels_jit`), built and loaded as the checker's are (ROS-free).

The kernel is a :class:`..kernelcache.KernelSet` of its own, not a function added
to the checker's kernels: it has its own ahead-of-time module in tmkit's cache (named by
a key of its own source), so that changing the checker's kernels does not rebuild it nor
the other way round, and a process that reads a plan file loads only this small module.
``tmkit kernels build`` (what setup runs) builds both.

``TMKIT_KERNELS`` chooses as for the checker, with one difference for ``auto`` (the
default): without the ahead-of-time module the parser does not use numba's just-in-time
compilation (importing numba and compiling would cost a process more than the parse of
even a large plan file saves) but its NumPy/orjson path, which reads the same values.
``jit`` uses numba's compilation of the same function; ``aot`` requires the module.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from ..kernelcache import KERNELS_ENV, KernelSet, select_set

__all__ = ["PLANFILE", "Q_MAX", "Q_MIN", "load", "origin", "power_table"]

#: The kernel's signature in the notation of :data:`..checker.kernels.SIGNATURES`:
#: (buf, pos, k, out, used, tab_hi, tab_lo, tab_e) -> (rows, pos).
PLANFILE = KernelSet(
    prefix="tmkit_planfile_kernels",
    jit_module=f"{__package__}.kernels_jit",
    signatures={
        "waypoints": ("Tuple((i8, i8))", ("u1[::1]", "i8", "i8", "f8[::1]!", "i8", "u8[::1]", "u8[::1]", "i8[::1]")),
    },
)

#: The decimal exponents the kernel's exact product covers (every value ``w * 10**q`` with
#: ``1 <= w < 10**19`` and ``Q_MIN <= q <= Q_MAX`` is a normal, finite double).
Q_MIN, Q_MAX = -307, 289


def power_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``5**q`` for ``Q_MIN <= q <= Q_MAX`` as a 128-bit integer ``T`` (high, low uint64 halves)
    with its highest bit set and a power of two: ``5**q = T * 2**e`` exactly, or
    ``T * 2**e < 5**q < (T + 1) * 2**e`` (``T`` rounded down).  The third array holds
    ``2*e + 1`` where ``T`` is rounded down, ``2*e`` where it is exact.  Computed with
    Python's integers, exactly."""
    count = Q_MAX - Q_MIN + 1
    hi = np.zeros(count, np.uint64)
    lo = np.zeros(count, np.uint64)
    te = np.zeros(count, np.int64)
    mask = (1 << 64) - 1
    for q in range(Q_MIN, Q_MAX + 1):
        if q >= 0:
            p = 5**q
            b = p.bit_length()
            if b <= 128:
                t, e, inexact = p << (128 - b), b - 128, 0
            else:
                t, e, inexact = p >> (b - 128), b - 128, 1  # 5**q is odd: bits were dropped
        else:
            d = 5**-q
            m = 127 + d.bit_length()
            t = (1 << m) // d
            while t.bit_length() > 128:
                m -= 1
                t = (1 << m) // d
            while t.bit_length() < 128:
                m += 1
                t = (1 << m) // d
            e, inexact = -m, 1  # 2**m / 5**-q is never an integer
        i = q - Q_MIN
        hi[i], lo[i], te[i] = t >> 64, t & mask, 2 * e + inexact
    return hi, lo, te


_LOCK = threading.Lock()
_LOADED: tuple[Callable[..., Any] | None, str] | None = None


def _choose(mode: str) -> tuple[Callable[..., Any] | None, str]:
    mode = mode.strip().lower() or "auto"
    if mode not in ("auto", "aot", "jit"):
        raise ValueError(f"{KERNELS_ENV}={mode!r}: expected auto, aot or jit")
    try:
        fns, _raw, why, _aot = select_set("jit" if mode == "jit" else "aot", PLANFILE)
    except RuntimeError as e:
        if mode == "aot":
            raise
        return None, f"NumPy/orjson bulk path ({e})"
    hi, lo, te = power_table()
    kernel = fns["waypoints"]

    def waypoints(buf: np.ndarray, pos: int, k: int, out: np.ndarray, used: int) -> tuple[int, int]:
        return kernel(buf, pos, k, out, used, hi, lo, te)

    return waypoints, why


def load() -> Callable[..., Any] | None:
    """The kernel of this process, ``waypoints(buf, pos, k, out, used) -> (rows, pos)``
    (:func:`.kernels_jit.waypoints` with its power table), or None where the parser uses its
    NumPy/orjson path instead (see the module docstring); chosen once, on first use."""
    global _LOADED
    if _LOADED is None:
        with _LOCK:
            if _LOADED is None:
                _LOADED = _choose(os.environ.get(KERNELS_ENV, "auto"))
    return _LOADED[0]


def origin() -> str:
    """Where the kernel of :func:`load` comes from (for ``tmkit kernels status``)."""
    load()
    assert _LOADED is not None
    return _LOADED[1]
