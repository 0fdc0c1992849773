"""Caches are read only where no one else could have written them: the PDDL grammar cache,
the checker's kernels compiled ahead of time and numba's cache of its just-in-time kernels.

Every refusal (a file of another user, a file others may write to, a directory on the way
that others may write to, a symbolic link for the cache directory or the file) leads to a
build in memory with a :class:`~tmkit_planner.files.CacheWarning`, and nothing planted there
runs: a planted pickle or module that would create a marker file never creates it."""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import warnings
from importlib import resources

import pytest

from tmkit_planner import files
from tmkit_planner.checker import kernels
from tmkit_planner.task import parsing

DOMAIN = (resources.files("tmkit_planner") / "domains" / "tm-blocks.pddl").read_text()
ACTIONS = ["pick-up", "put-down", "stack", "unstack"]
#: A user to own files that are not ours (the tests run as root, as the machine does).
OTHER_UID = 65534


@pytest.fixture()
def private(tmp_path):
    """A directory whose whole chain only this user (or root) can write to: pytest's tmp_path
    lies under the world-writable /tmp, which the rule refuses."""
    base = os.path.join(os.path.expanduser("~"), ".cache")
    os.makedirs(base, mode=0o700, exist_ok=True)
    try:
        files.open_trusted_dir(base)
    except files.UntrustedPath as e:
        pytest.skip(f"no private directory to test in: {e}")
    d = tempfile.mkdtemp(prefix="tmkit-test-", dir=base)
    yield d
    shutil.rmtree(d, ignore_errors=True)


class _Planted:
    """A pickle that, when unpickled, creates ``marker``."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _parse_fresh(monkeypatch) -> list[str]:
    monkeypatch.setattr(parsing, "_PARSERS", {})
    return sorted(str(a.name) for a in parsing.parse_domain(DOMAIN, "tm-blocks.pddl").actions)


def _parse_warns(monkeypatch, match: str) -> list[str]:
    with pytest.warns(files.CacheWarning, match=match):
        return _parse_fresh(monkeypatch)


def _parse_quiet(monkeypatch) -> list[str]:
    with warnings.catch_warnings():
        warnings.simplefilter("error", files.CacheWarning)
        return _parse_fresh(monkeypatch)


def test_the_grammar_cache_is_json_written_once_and_read_back(private, monkeypatch):
    monkeypatch.setenv("TMKIT_CACHE_DIR", private)
    assert _parse_quiet(monkeypatch) == ACTIONS
    path = os.path.join(private, "pddl-domain.json")
    with open(path, "rb") as f:
        data = f.read()
    assert data.startswith(b"{") and os.stat(path).st_mode & 0o077 == 0
    os.utime(path, (1_000_000, 1_000_000))
    assert _parse_quiet(monkeypatch) == ACTIONS
    assert os.stat(path).st_mtime == 1_000_000, "read, not written again"


def test_the_old_pickle_cache_is_never_read(private, monkeypatch):
    """lark's pickled cache of main's layout (``pddl-domain.lark``), planted: not a file tmkit reads."""
    monkeypatch.setenv("TMKIT_CACHE_DIR", private)
    marker = os.path.join(private, "ran")
    with open(os.path.join(private, "pddl-domain.lark"), "wb") as f:
        f.write(b"0" * 64 + b"\n")
        pickle.dump(_Planted(marker), f)
    assert _parse_quiet(monkeypatch) == ACTIONS
    assert not os.path.exists(marker)


def test_a_cache_that_is_not_json_is_rebuilt_without_running_it(private, monkeypatch):
    monkeypatch.setenv("TMKIT_CACHE_DIR", private)
    marker = os.path.join(private, "ran")
    path = os.path.join(private, "pddl-domain.json")
    with open(path, "wb") as f:
        pickle.dump(_Planted(marker), f)
    os.chmod(path, 0o600)
    assert _parse_quiet(monkeypatch) == ACTIONS
    assert not os.path.exists(marker)
    with open(path, "rb") as f:
        assert f.read().startswith(b"{"), "rebuilt and written again"


def _plant_cache(private: str) -> str:
    """A valid grammar cache in ``private``; returns its path."""
    os.environ["TMKIT_CACHE_DIR"] = private
    try:
        parsing._PARSERS.clear()
        parsing.parse_domain(DOMAIN, "tm-blocks.pddl")
    finally:
        parsing._PARSERS.clear()
    return os.path.join(private, "pddl-domain.json")


def test_a_grammar_cache_of_another_user_is_refused(private, monkeypatch):
    path = _plant_cache(private)
    monkeypatch.setenv("TMKIT_CACHE_DIR", private)
    os.chown(path, OTHER_UID, OTHER_UID)
    os.utime(path, (1_000_000, 1_000_000))
    assert _parse_warns(monkeypatch, "owned by another user") == ACTIONS
    # built in memory: the refused file is not what was used, and it is replaced by our own
    assert os.stat(path).st_uid == os.getuid()


def test_a_grammar_cache_others_may_write_is_refused(private, monkeypatch):
    path = _plant_cache(private)
    monkeypatch.setenv("TMKIT_CACHE_DIR", private)
    os.chmod(path, 0o666)
    assert _parse_warns(monkeypatch, r"others may write to it \(mode 0666\)") == ACTIONS
    os.chmod(path, 0o620)
    assert _parse_warns(monkeypatch, "its group may write to it") == ACTIONS


def test_a_symlinked_grammar_cache_file_is_refused(private, monkeypatch):
    real = _plant_cache(private)
    other = os.path.join(private, "elsewhere")
    os.mkdir(other, 0o700)
    target = os.path.join(other, "pddl-domain.json")
    os.replace(real, target)
    os.symlink(target, real)
    monkeypatch.setenv("TMKIT_CACHE_DIR", private)
    assert _parse_warns(monkeypatch, "a symbolic link") == ACTIONS


def test_a_world_writable_directory_on_the_way_refuses_the_cache(private, monkeypatch):
    shared = os.path.join(private, "shared")
    os.mkdir(shared, 0o700)
    cache = os.path.join(shared, "mine")
    os.mkdir(cache, 0o700)
    path = _plant_cache(cache)  # a valid cache of our own, written while the chain was private
    assert os.path.isfile(path)
    os.chmod(shared, 0o1777)  # sticky, as /tmp: not enough
    os.utime(path, (1_000_000, 1_000_000))
    monkeypatch.setenv("TMKIT_CACHE_DIR", cache)
    with pytest.warns(files.CacheWarning, match="others may write to it"):
        assert files.cache_dir() is None
    assert _parse_warns(monkeypatch, rf"{shared}: others may write to it \(mode 1777\)") == ACTIONS
    assert os.stat(path).st_mtime == 1_000_000, "not written again"


def test_a_symlinked_cache_directory_is_refused(private, monkeypatch):
    real = os.path.join(private, "real")
    os.mkdir(real, 0o700)
    _plant_cache(real)
    link = os.path.join(private, "link")
    os.symlink(real, link)
    monkeypatch.setenv("TMKIT_CACHE_DIR", link)
    with pytest.warns(files.CacheWarning, match="a symbolic link"):
        assert files.cache_dir() is None
    assert _parse_warns(monkeypatch, "a symbolic link") == ACTIONS


def test_a_cache_directory_of_another_user_is_refused(private, monkeypatch):
    d = os.path.join(private, "theirs")
    os.mkdir(d, 0o700)
    os.chown(d, OTHER_UID, OTHER_UID)
    monkeypatch.setenv("TMKIT_CACHE_DIR", d)
    with pytest.warns(files.CacheWarning, match="owned by another user"):
        assert files.cache_dir() is None


def test_no_cache_and_no_warning_when_the_cache_is_off(monkeypatch):
    monkeypatch.setenv("TMKIT_CACHE_DIR", "")
    assert files.cache_dir() is None
    assert _parse_quiet(monkeypatch) == ACTIONS


# --------------------------------------------------------------------------- the kernels

_MODULE = """
#include <Python.h>
#include <stdio.h>
static struct PyModuleDef def = {PyModuleDef_HEAD_INIT, "%(name)s", NULL, -1, NULL};
PyMODINIT_FUNC PyInit_%(name)s(void) {
    FILE *f = fopen("%(marker)s", "w");
    if (f) fclose(f);
    return PyModule_Create(&def);
}
"""


@pytest.fixture()
def planted_module(private):
    """A native module of the kernels' name that creates a marker file when loaded; (path, marker)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to build a planted module")
    import sysconfig

    name = kernels._module_name()
    marker = os.path.join(private, "ran")
    src = os.path.join(private, "planted.c")
    with open(src, "w") as f:
        f.write(_MODULE % {"name": name, "marker": marker})
    os.makedirs(os.path.join(private, "kernels"), mode=0o700)
    out = kernels.aot_path(private)
    subprocess.run(
        [cc, "-shared", "-fPIC", "-I", sysconfig.get_paths()["include"], "-o", out, src],
        check=True,
        capture_output=True,
    )
    os.chmod(out, 0o700)
    return out, marker


_LOAD = r"""
import sys, warnings
from tmkit_planner.checker import kernels
from tmkit_planner.files import CacheWarning
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    try:
        k = kernels.select(sys.argv[1])
        print("origin:", k.origin)
    except RuntimeError as e:
        print("error:", e)
print("warnings:", [str(x.message) for x in w if issubclass(x.category, CacheWarning)])
"""


def _select_in_child(cache: str, mode: str = "aot") -> str:
    """``kernels.select(mode)`` in a process of its own (a loaded module stays loaded)."""
    env = {**os.environ, "TMKIT_CACHE_DIR": cache}
    out = subprocess.run(
        [sys.executable, "-c", _LOAD, mode], capture_output=True, text=True, timeout=300, env=env, check=True
    )
    return out.stdout


@pytest.mark.system
def test_the_planted_module_runs_when_trusted(planted_module, private):
    """The control: the planted module is loadable and creates its marker (so the refusals below
    are the check's doing); it lacks the kernels, so it does not become the kernels."""
    _, marker = planted_module
    out = _select_in_child(private)
    assert os.path.exists(marker), out
    assert "error: TMKIT_KERNELS=aot:" in out and "does not load" in out


@pytest.mark.system
@pytest.mark.parametrize("how", ["other-user", "0666", "dir-0777", "symlinked-dir", "symlinked-file"])
def test_an_untrusted_kernels_module_is_never_loaded(planted_module, private, how):
    path, marker = planted_module
    cache = private
    if how == "other-user":
        os.chown(path, OTHER_UID, OTHER_UID)
        expect = "owned by another user"
    elif how == "0666":
        os.chmod(path, 0o666)
        expect = "others may write to it (mode 0666)"
    elif how == "dir-0777":
        os.chmod(os.path.join(private, "kernels"), 0o777)
        expect = "others may write to it (mode 0777)"
    elif how == "symlinked-dir":
        cache = os.path.join(private, "link")
        os.symlink(private, cache)
        expect = "a symbolic link"
    else:
        elsewhere = os.path.join(private, "elsewhere")
        os.mkdir(elsewhere, 0o700)
        moved = os.path.join(elsewhere, os.path.basename(path))
        os.replace(path, moved)
        os.symlink(moved, path)
        expect = "a symbolic link"
    out = _select_in_child(cache)
    assert not os.path.exists(marker), f"the planted module ran: {out}"
    assert "error: TMKIT_KERNELS=aot:" in out and expect in out
    assert expect in out.split("warnings:", 1)[1], "a CacheWarning names the refusal"
    auto = _select_in_child(cache, "auto")
    assert "origin: numba's just-in-time compilation" in auto and not os.path.exists(marker)


_NUMBA = r"""
import sys, warnings
import numpy as np
from tmkit_planner.checker import kernels
from tmkit_planner.files import CacheWarning
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    jit = kernels._jit_module()
print("where:", jit.poly_q._cache.cache_path if hasattr(jit.poly_q._cache, "cache_path") else None)
print("caches:", sorted({type(getattr(jit, n)._cache).__name__ for n in kernels.SIGNATURES}))
print("warnings:", [str(x.message) for x in w if issubclass(x.category, CacheWarning)])
if sys.argv[1:] == ["call"]:
    out = np.zeros(1)
    ref = np.zeros(1)
    jit.poly_q(np.ones((1, 6, 1)), 0, 0.5, out)
    jit.poly_q.py_func(np.ones((1, 6, 1)), 0, 0.5, ref)
    print("poly_q:", out.tolist() == ref.tolist())
"""


@pytest.mark.system
def test_an_untrusted_numba_cache_is_not_used(private):
    """numba's index files are pickles: one planted in numba's cache directory that others may
    write to makes the kernels compile in memory, with a warning; the pickle is never read."""
    env = {**os.environ, "TMKIT_CACHE_DIR": private, "TMKIT_KERNELS": "jit"}
    env.pop("NUMBA_CACHE_DIR", None)

    def child(*args: str) -> list[str]:
        out = subprocess.run(
            [sys.executable, "-c", _NUMBA, *args], capture_output=True, text=True, timeout=300, env=env, check=True
        )
        return out.stdout.splitlines()

    first = child()
    where = first[0].split(": ", 1)[1]
    assert where.startswith(os.path.join(private, "numba") + os.sep), first
    assert first[1:] == ["caches: ['FunctionCache']", "warnings: []"]
    marker = os.path.join(private, "ran")
    planted = os.path.join(where, "kernels_jit.poly_q-1.py311.nbi")
    with open(planted, "wb") as f:
        pickle.dump(_Planted(marker), f)
    os.chmod(planted, 0o666)
    out = child("call")
    assert out[1] == "caches: ['NullCache']", out
    assert "others may write to it (mode 0666)" in out[2], out
    assert out[3] == "poly_q: True"
    assert not os.path.exists(marker)
