"""Compiled kernels, built ahead of time into tmkit's cache and loaded without numba (ROS-free).

The mechanism the checker's kernels (:mod:`.checker.kernels`, which explains why) and the plan
file's number reader (:mod:`.planfile.kernels`) share.  A :class:`KernelSet` names numba
functions (a module of ``@njit`` functions and their signatures); :func:`build` compiles them
ahead of time with numba's ``pycc`` into an extension module of the cache directory
(:func:`.files.cache_dir`) named by a :func:`key` of their source, their signatures, NumPy's and
Python's versions and the machine; :func:`select_set` loads that module from a file no other
user can write to (:func:`.files.open_trusted`, on the open descriptor) or falls back to numba's
just-in-time compilation of the same functions.  Each set has its own module and key.
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import importlib.machinery
import importlib.util
import os
import platform
import shutil
import sys
import sysconfig
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .files import UntrustedPath, cache_dir, open_trusted, open_trusted_dir, warn_untrusted

__all__ = ["KEEP_BUILDS", "KERNELS_ENV", "KernelSet", "aot_path", "build", "key", "select_set"]

#: The environment variable that chooses the kernels: ``auto`` (default), ``jit`` or ``aot``.
KERNELS_ENV = "TMKIT_KERNELS"

#: Modules of different keys kept in the cache (the newest; other checkouts sharing it keep theirs).
KEEP_BUILDS = 4

_DTYPES = {
    "f8": np.dtype(np.float64),
    "i8": np.dtype(np.int64),
    "b1": np.dtype(np.bool_),
    "u1": np.dtype(np.uint8),
    "u8": np.dtype(np.uint64),
}
_SCALARS = {"f8": float, "i8": int, "b1": bool}
_EXT = sysconfig.get_config_var("EXT_SUFFIX") or ".so"


@dataclass(frozen=True)
class KernelSet:
    """A set of kernels: the numba functions of ``jit_module`` (a module's import path) named in
    ``signatures`` (each kernel's return type and argument types in numba's notation, every array
    C-contiguous, ``[::1]``; a trailing ``!`` marks an array the kernel writes to), compiled ahead
    of time into the module ``{prefix}_{key}`` of the cache.  A set has its own module and key:
    changing one set's source rebuilds only that set."""

    prefix: str
    jit_module: str
    signatures: dict[str, tuple[str, tuple[str, ...]]]

    @property
    def source(self) -> Path:
        spec = importlib.util.find_spec(self.jit_module)
        if spec is None or spec.origin is None:
            raise ImportError(f"no module {self.jit_module}")
        return Path(spec.origin)


def key(kset: KernelSet) -> str:
    """What an ahead-of-time module was built from: a digest of the kernels' source and
    signatures, NumPy's version, the interpreter's ABI and the machine (of ``kset``)."""
    h = hashlib.sha256(kset.source.read_bytes())
    h.update(repr(sorted(kset.signatures.items())).encode())
    h.update(f"{np.__version__}|{sys.implementation.cache_tag}|{_EXT}|{platform.machine()}".encode())
    return h.hexdigest()[:16]


def _module_name(kset: KernelSet) -> str:
    return f"{kset.prefix}_{key(kset)}"


def aot_path(directory: str, kset: KernelSet) -> str:
    """Where the ahead-of-time module of this :func:`key` is in the cache ``directory``."""
    return os.path.join(directory, "kernels", _module_name(kset) + _EXT)


def _arg_checks(name: str, signatures: dict) -> list[tuple[str, Any, int, bool]]:
    out = []
    for t in signatures[name][1]:
        code = t[:2]
        if "[" in t:
            out.append(("array", _DTYPES[code], t.count(",") + 1, t.endswith("!")))
        else:
            out.append(("scalar", _SCALARS[code], 0, False))
    return out


def _guarded(name: str, fn: Callable[..., Any], signatures: dict) -> Callable[..., Any]:
    """``fn`` behind a check of every argument against its ``signatures`` entry (``TypeError``)."""
    checks = _arg_checks(name, signatures)
    n = len(checks)

    def call(*args: Any) -> Any:
        if len(args) != n:
            raise TypeError(f"kernel {name}: {n} arguments expected, got {len(args)}")
        conv = list(args)
        for i, (kind, t, ndim, written) in enumerate(checks):
            a = args[i]
            if kind == "scalar":
                conv[i] = t(a)
            elif not (
                isinstance(a, np.ndarray)
                and a.dtype == t
                and a.ndim == ndim
                and a.flags.c_contiguous
                and (a.flags.writeable or not written)
            ):
                got = type(a).__name__
                if isinstance(a, np.ndarray):
                    layout = "" if a.flags.c_contiguous else ", not C-contiguous"
                    got = f"{a.ndim}-d {a.dtype}{layout}{'' if a.flags.writeable else ', read-only'}"
                raise TypeError(
                    f"kernel {name}: argument {i} must be a C-contiguous {'writeable ' if written else ''}"
                    f"{ndim}-d {t} array, got {got}"
                )
        return fn(*conv)

    call.__name__ = name
    call.__doc__ = f"The ahead-of-time kernel {name} (arguments checked)."
    return call


#: The ``/proc/self/fd`` paths the dynamic loader has mapped a module from, and that module's name:
#: it knows a library by the path it was opened by, so a descriptor number once used for one
#: module and later reused for another would give the first one again.
_VIA: dict[str, str] = {}


def _import_aot(fd: int, path: str, kset: KernelSet) -> Any:
    """The extension module in the open, checked file ``fd`` (``path`` names it in messages):
    loaded through ``/proc/self/fd``, so what the dynamic loader maps is the file that was
    checked, not whatever the name points to by then."""
    via = f"/proc/self/fd/{fd}"
    if not os.path.exists(via):
        raise ImportError(f"cannot load {path} from its checked descriptor (no /proc/self/fd on this system)")
    name = _module_name(kset)
    dups: list[int] = []
    try:
        while _VIA.get(via, name) != name:  # that path was another module's: the same file by another number
            dups.append(os.dup(fd))
            via = f"/proc/self/fd/{dups[-1]}"
        loader = importlib.machinery.ExtensionFileLoader(name, via)
        spec = importlib.util.spec_from_file_location(name, via, loader=loader)
        if spec is None:
            raise ImportError(f"cannot load {path}")
        mod = importlib.util.module_from_spec(spec)
        loader.exec_module(mod)
        _VIA[via] = name
        return mod
    finally:
        for d in dups:
            os.close(d)


def _jit_module(kset: KernelSet) -> Any:
    """:mod:`.kernels_jit`, numba's on-disk cache of its compiled functions (pickled index
    files) in ``numba/`` of the cache directory, and used only where :func:`..files.open_trusted_dir`
    trusts the directory numba chose and every file in it is trusted (:func:`..files.open_trusted`);
    otherwise the functions compile in memory, with a :class:`..files.CacheWarning`."""
    _point_numba_cache(kset)
    from numba.core.caching import NullCache

    kernels_jit = importlib.import_module(kset.jit_module)
    for fn in vars(kernels_jit).values():
        cache = getattr(fn, "_cache", None)
        where = getattr(cache, "cache_path", None)
        if where is None:
            continue
        try:
            _check_numba_cache(where)
        except UntrustedPath as e:
            warn_untrusted(e, f"numba's compiled {getattr(fn, '__name__', 'kernel')}")
            fn._cache = NullCache()
        except OSError:
            fn._cache = NullCache()
    return kernels_jit


def _point_numba_cache(kset: KernelSet) -> None:
    """Before :mod:`.kernels_jit` is imported (its functions choose their cache then): numba's
    cache in ``numba/`` of the cache directory, unless ``NUMBA_CACHE_DIR`` names another."""
    if kset.jit_module in sys.modules or os.environ.get("NUMBA_CACHE_DIR"):
        return
    d = cache_dir()
    if d is not None:
        from numba.core import config

        config.CACHE_DIR = os.path.join(d, "numba")


def _check_numba_cache(where: str) -> None:
    os.makedirs(where, mode=0o700, exist_ok=True)
    dfd = open_trusted_dir(where)
    try:
        names = os.listdir(dfd)
    finally:
        os.close(dfd)
    for name in names:
        os.close(open_trusted(os.path.join(where, name)))


def select_set(mode: str, kset: KernelSet) -> tuple[dict, dict, str, bool]:
    """The functions of ``kset`` in ``mode`` (``auto``, ``aot`` or ``jit``, as ``TMKIT_KERNELS``):
    (checked functions by name, the same unchecked, origin, whether compiled ahead of time)."""
    mode = mode.strip().lower() or "auto"
    if mode not in ("auto", "aot", "jit"):
        raise ValueError(f"{KERNELS_ENV}={mode!r}: expected auto, aot or jit")
    if mode == "jit":
        why = f"{KERNELS_ENV}=jit"
    else:
        d = cache_dir()
        path = aot_path(d, kset) if d is not None else None
        fd = -1
        if path is None:
            why = "no usable cache directory (files.cache_dir)"
        else:
            try:
                fd = open_trusted(path)
            except FileNotFoundError:
                why = f"no ahead-of-time module {path} (make setup builds it)"
            except UntrustedPath as e:
                warn_untrusted(e, f"the kernels {kset.prefix}")
                why = f"{e}: not loaded"
            except OSError as e:
                why = f"{path} does not open: {e.strerror or e}"
        if fd >= 0:
            try:
                mod = _import_aot(fd, path, kset)
                raw = {name: getattr(mod, name) for name in kset.signatures}
            except (ImportError, AttributeError, OSError) as e:
                why = f"{path} does not load: {e}"
            else:
                fns = {name: _guarded(name, fn, kset.signatures) for name, fn in raw.items()}
                return fns, raw, f"compiled ahead of time ({path})", True
            finally:
                os.close(fd)
        if mode == "aot":
            raise RuntimeError(f"{KERNELS_ENV}=aot: {why}")
    kernels_jit = _jit_module(kset)

    fns = {name: getattr(kernels_jit, name) for name in kset.signatures}  # numba checks types itself
    return fns, fns, f"numba's just-in-time compilation ({why})", False


def build(directory: str | None, kset: KernelSet) -> str:
    """Compile the kernels ahead of time into ``directory`` (default: the cache directory)
    unless the module of this :func:`key` is there; returns its path.  Of other keys' modules
    there the newest are kept, :data:`KEEP_BUILDS` in all.  Needs numba and a C compiler;
    takes 5-10 s."""
    d = directory if directory is not None else cache_dir()
    if d is None:
        raise RuntimeError("no usable cache directory to build the kernels into (files.cache_dir)")
    name = _module_name(kset)
    out = aot_path(d, kset)
    if os.path.isfile(out):
        return out
    kdir = os.path.dirname(out)
    os.makedirs(kdir, mode=0o700, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".build-", dir=kdir)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numba.pycc is marked for deprecation (it still works)
            from numba.pycc import CC

            _point_numba_cache(kset)
            kernels_jit = importlib.import_module(kset.jit_module)

            cc = CC(name)
            cc.output_dir = tmp
            for fn_name, (ret, args) in kset.signatures.items():
                sig = f"{ret}({', '.join(a.rstrip('!') for a in args)})"
                cc.export(fn_name, sig)(getattr(kernels_jit, fn_name).py_func)
            cc.compile()
        os.chmod(os.path.join(tmp, name + _EXT), 0o700)
        os.replace(os.path.join(tmp, name + _EXT), out)  # atomic: a reader sees all or nothing
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    # other keys' modules: other checkouts (or versions) of tmkit sharing the cache keep theirs,
    # up to KEEP_BUILDS in all; the oldest go
    others = [p for p in glob.glob(os.path.join(kdir, f"{kset.prefix}_*" + _EXT)) if p != out]
    others.sort(key=lambda p: _mtime(p), reverse=True)
    for old in others[KEEP_BUILDS - 1 :]:
        with contextlib.suppress(OSError):
            os.remove(old)
    return out


def _mtime(path: str) -> float:
    try:
        return os.stat(path).st_mtime
    except OSError:
        return 0.0
