"""The checker's compiled kernels, compiled ahead of time where ``make setup`` built them (ROS-free).

The prefilter's and the certified walk's loops (:mod:`.kernels_jit`) are numba
functions.  Compiled on a process's first call (from numba's cache), they cost every
process about 0.3 s before its first check: importing numba, then numba's start-up
(its typing and lowering registries, SciPy's BLAS for its linear algebra).  So
``make setup`` also compiles them ahead of time with numba's ``pycc`` into a plain
extension module in tmkit's cache directory (:func:`..files.cache_dir`), named by a
key of the kernels' source, their signatures, NumPy's and Python's versions and the
machine (:func:`key`).  :func:`load` imports that module without numba (under a
millisecond); where there is none (another key: the source changed, NumPy was
upgraded, or setup did not run) it falls back to numba's just-in-time compilation of
the same functions, which gives the same results.

``TMKIT_KERNELS`` chooses: ``auto`` (the default, as above), ``jit`` (always numba's
JIT) or ``aot`` (the ahead-of-time module, an error without it).

The ahead-of-time functions take exactly the types of :data:`SIGNATURES` and do not
check them (a wrong dtype crashes the process, an array that is not C-contiguous is
read wrongly); :func:`load` therefore wraps each in a check that raises
``TypeError`` naming the argument.  The module is loaded only from a cache directory
and a file that no other user can write to (:func:`..files.open_trusted`: the directories on the
way, no symbolic link, the file's owner and mode, checked on the open descriptor the module is then
loaded from); numba's own cache of the just-in-time kernels (pickled index files) is used under
the same rule.

Command line: ``tmkit kernels build`` (what setup runs; nothing to do when the
module is there) and ``tmkit kernels status`` (which kernels a process uses, and why).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from .. import kernelcache as _kc
from ..kernelcache import KEEP_BUILDS, KERNELS_ENV, KernelSet, select_set

__all__ = [
    "KEEP_BUILDS",
    "KERNELS_ENV",
    "SIGNATURES",
    "KernelSet",
    "Kernels",
    "aot_path",
    "build",
    "key",
    "load",
    "select",
    "select_set",
]

#: Each kernel's return type and argument types in numba's notation, every array
#: C-contiguous (``[::1]``); a trailing ``!`` marks an array the kernel writes to.
SIGNATURES: dict[str, tuple[str, tuple[str, ...]]] = {
    # (Q, IT, FT, out, counts, R, P, C, count)
    "run": (
        "b1[::1]",
        ("f8[:,::1]", "i8[::1]", "f8[::1]", "b1[::1]!", "i8[::1]!", "f8[:,:,::1]!", "f8[:,::1]!", "f8[:,::1]!", "b1"),
    ),
    # (q (1, nq), IT, FT, out, R, P, C, coarse_above)
    "lower_bounds": (
        "f8[::1]",
        ("f8[:,::1]", "i8[::1]", "f8[::1]", "f8[::1]!", "f8[:,:,::1]!", "f8[:,::1]!", "f8[:,::1]!", "f8"),
    ),
    # (coef, piece, tau, out)
    "poly_q": ("void", ("f8[:,:,::1]", "i8", "f8", "f8[::1]!")),
    # (p, u, g, keep, D, U, due, coef, u0, IT, FT, R, P, C, coarse, lb, q, off,
    #  exact_below, floor, kf, clear, best, count)
    "walk": (
        "Tuple((i8, f8, i8))",
        (
            "i8", "f8", "f8[::1]!", "f8[::1]!", "f8[:,::1]", "f8[::1]", "b1[::1]!", "f8[:,:,::1]", "f8[::1]",
            "i8[::1]", "f8[::1]", "f8[:,:,::1]!", "f8[:,::1]!", "f8[:,::1]!", "f8", "f8[::1]!", "f8[:,::1]!",
            "f8[::1]", "f8", "f8", "f8", "b1[::1]", "f8[::1]!", "i8[::1]!",
        ),
    ),
    # (q (nq,), IT, FT, X, K): X limits, box extents, then scratch; K keys, then room for as many
    "candidates_one": ("i8", ("f8[::1]", "i8[::1]", "f8[::1]", "f8[::1]!", "i8[::1]!")),
    # (Q, IT, FT, X, K, cand, count)
    "candidates": ("i8", ("f8[:,::1]", "i8[::1]", "f8[::1]", "f8[::1]!", "i8[::1]!", "i8[::1]!", "i8[::1]!")),
}  # fmt: skip


_SOURCE = Path(__file__).with_name("kernels_jit.py")


def _checker() -> KernelSet:
    return _CheckerSet("tmkit_kernels", f"{__package__}.kernels_jit", SIGNATURES)


class _CheckerSet(KernelSet):
    @property
    def source(self) -> Path:
        return _SOURCE  # read at each use (a test points it elsewhere)


@dataclass(frozen=True)
class Kernels:
    """The kernels a process uses, and where they come from (``origin``, for logs and ``status``).

    ``run``, ``lower_bounds``, ``poly_q``, ``walk``, ``candidates_one`` and ``candidates`` (the
    prefilter's pairs the exact check must decide) check their arguments; ``unchecked``
    has the same functions without the check (about 2 us less per call), for a caller
    whose arrays are its own, checked once through the checked function, and whose
    other arguments it converts itself (the prefilter's per-state call)."""

    run: Callable[..., Any]
    lower_bounds: Callable[..., Any]
    poly_q: Callable[..., Any]
    walk: Callable[..., Any]
    origin: str
    ahead_of_time: bool
    unchecked: Any = None
    candidates_one: Callable[..., Any] | None = None
    candidates: Callable[..., Any] | None = None


def key(kset: KernelSet | None = None) -> str:
    """What an ahead-of-time module was built from (of ``kset``, default the checker's): see
    :func:`..kernelcache.key`."""
    return _kc.key(kset or _checker())


def _module_name(kset: KernelSet | None = None) -> str:
    return _kc._module_name(kset or _checker())


def aot_path(directory: str, kset: KernelSet | None = None) -> str:
    """Where the ahead-of-time module of this :func:`key` is in the cache ``directory``."""
    return _kc.aot_path(directory, kset or _checker())


def _jit_module(kset: KernelSet | None = None) -> Any:
    """:mod:`.kernels_jit` (or ``kset``'s module), numba's cache used only where it is trusted."""
    return _kc._jit_module(kset or _checker())


def select(mode: str = "auto") -> Kernels:
    """The kernels of ``mode`` (``auto``, ``aot`` or ``jit``, as ``TMKIT_KERNELS``), loaded anew.
    Raises ``RuntimeError`` for ``aot`` without a loadable module, ``ValueError`` for another mode."""
    fns, raw, origin, aot = select_set(mode, _checker())
    return Kernels(**fns, origin=origin, ahead_of_time=aot, unchecked=SimpleNamespace(**raw))


_LOCK = threading.Lock()
_LOADED: Kernels | None = None


def load() -> Kernels:
    """The kernels of this process (chosen once, on first use; see the module docstring)."""
    global _LOADED
    if _LOADED is None:
        with _LOCK:
            if _LOADED is None:
                _LOADED = select(os.environ.get(KERNELS_ENV, "auto"))
    return _LOADED


def build(directory: str | None = None, kset: KernelSet | None = None) -> str:
    """Compile the kernels (of ``kset``, default the checker's) ahead of time into ``directory``
    (default: the cache directory) unless the module of this :func:`key` is there; returns its
    path.  Of other keys' modules there the newest are kept, :data:`KEEP_BUILDS` in all.  Needs
    numba and a C compiler; takes 5-10 s."""
    return _kc.build(directory, kset or _checker())
