"""The checker's kernels compiled ahead of time: the same answers as numba's just-in-time
compilation, arguments checked instead of a crash, loaded only when they are the current
sources' and safe, and a process that checks states without importing numba."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from tmkit_planner import files
from tmkit_planner.checker import Checker, MotionCertifier, kernels
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.skipif(
    shutil.which("cc") is None and shutil.which("gcc") is None,
    reason="no C compiler (cc or gcc) to compile the kernels ahead of time; tmkit then uses numba's JIT",
)


def _private_dir() -> Path:
    """A directory whose whole chain only this user (or root) may write to (a kernels module is
    loaded only from such a one: pytest's tmp_path lies under the world-writable /tmp)."""
    base = os.path.join(os.path.expanduser("~"), ".cache")
    os.makedirs(base, mode=0o700, exist_ok=True)
    try:
        files.open_trusted_dir(base)
    except files.UntrustedPath as e:
        pytest.skip(f"no private directory to test in: {e}")
    return Path(tempfile.mkdtemp(prefix="tmkit-test-", dir=base))


@pytest.fixture(scope="module")
def cache():
    """A cache directory of this module's own, with the kernels built into it once."""
    d = _private_dir()
    path = kernels.build(str(d))
    assert os.path.isfile(path) and path == kernels.aot_path(str(d))
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture()
def private():
    d = _private_dir()
    yield d
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture()
def both(cache, monkeypatch):
    monkeypatch.setenv("TMKIT_CACHE_DIR", str(cache))
    aot, jit = kernels.select("aot"), kernels.select("jit")
    assert aot.ahead_of_time and not jit.ahead_of_time
    return aot, jit


@pytest.fixture(scope="module", params=["panda_blocks", "ur5_blocks"])
def scene(request):
    return load_scene(request.param)


def _random_q(scene, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(scene.lower, scene.upper, size=(n, scene.nq))


def _fields(cert) -> dict:
    """A certificate's fields, its configuration as a list (comparable)."""
    out = {f.name: getattr(cert, f.name) for f in fields(cert)}
    out["q"] = None if out["q"] is None else np.asarray(out["q"]).tolist()
    return out


def test_the_prefilter_kernels_agree(both, scene):
    aot, jit = both
    flt = Checker(scene)._filter
    IT, FT, R, P, C = flt.tables()
    Q = _random_q(scene, 400, 1)
    answers = []
    for k in (aot, jit):
        out = np.zeros(len(Q), dtype=np.bool_)
        counts = np.zeros(flt.n_pairs, dtype=np.int64)
        k.run(Q, IT, FT, out, counts, R, P, C, False)
        k.run(Q, IT, FT, np.zeros(len(Q), dtype=np.bool_), counts, R, P, C, True)
        bounds = []
        for q in Q[:50]:
            lb = np.empty(flt.n_pairs)
            k.lower_bounds(np.ascontiguousarray(q).reshape(1, -1), IT, FT, lb, R, P, C, 0.1)
            bounds.append(lb)
        answers.append((out, counts, np.array(bounds)))
    (o1, c1, b1), (o2, c2, b2) = answers
    assert 0 < o1.mean() < 1, "the sample has states the covers pass and states they do not"
    assert np.array_equal(o1, o2) and np.array_equal(c1, c2)
    assert np.array_equal(b1, b2)


def test_the_polynomial_kernel_agrees(both):
    aot, jit = both
    coef = np.random.default_rng(2).normal(size=(3, 6, 7))
    outs = []
    for k in (aot, jit):
        out = np.empty(7)
        k.poly_q(coef, 1, 0.37, out)
        outs.append(out)
    assert np.array_equal(outs[0], outs[1])
    assert np.allclose(outs[0], [np.polynomial.polynomial.polyval(0.37, coef[1, :, j]) for j in range(7)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_certified_motions_agree(both, monkeypatch, seed):
    """The certified walk (its kernel and the covers' bounds inside it) gives the same
    certificates, collisions and clearances with either kernels."""
    scene = load_scene("panda_blocks")
    certs = []
    for k in both:
        monkeypatch.setattr(kernels, "_LOADED", k)
        cert = MotionCertifier(Checker(scene))
        rng = np.random.default_rng(seed)
        got = []
        for _ in range(6):
            a = scene.start_q + rng.normal(0, 0.3, scene.nq)
            b = a + rng.normal(0, 0.6, scene.nq)
            W = np.clip(np.stack([a, 0.5 * (a + b), b]), scene.lower, scene.upper)
            got.append(_fields(cert.certify_path(W, scene.initial_state)))
        certs.append(got)
    assert certs[0] == certs[1]
    assert any(c["ok"] for c in certs[0]) and not all(c["ok"] for c in certs[0]), "some motions collide, some not"


def test_wrong_arguments_raise_instead_of_crashing(both, panda_filter):
    aot, _ = both
    flt = panda_filter
    IT, FT, R, P, C = flt.tables()
    ok = np.zeros((2, flt.nq))
    out = np.zeros(2, dtype=np.bool_)
    counts = np.zeros(flt.n_pairs, dtype=np.int64)
    aot.run(ok, IT, FT, out, counts, R, P, C, False)
    with pytest.raises(TypeError, match=r"kernel run: argument 0 must be a C-contiguous 2-d float64 array"):
        aot.run(ok.astype(np.float32), IT, FT, out, counts, R, P, C, False)
    with pytest.raises(TypeError, match="argument 0 must be a C-contiguous"):
        aot.run(np.zeros((2, 2 * flt.nq))[:, ::2], IT, FT, out, counts, R, P, C, False)
    with pytest.raises(TypeError, match="argument 1 must be a C-contiguous 1-d int64"):
        aot.run(ok, IT.astype(np.int32), FT, out, counts, R, P, C, False)
    ro = out.copy()
    ro.flags.writeable = False
    with pytest.raises(TypeError, match="argument 3 must be a C-contiguous writeable 1-d bool"):
        aot.run(ok, IT, FT, ro, counts, R, P, C, False)
    with pytest.raises(TypeError, match="9 arguments expected, got 8"):
        aot.run(ok, IT, FT, out, counts, R, P, C)
    # an input the kernel only reads may be read-only (a caller's configuration)
    q = np.ascontiguousarray(ok[:1])
    q.flags.writeable = False
    lb = np.empty(flt.n_pairs)
    aot.lower_bounds(q, IT, FT, lb, R, P, C, 0.1)


@pytest.fixture(scope="module")
def panda_filter():
    return Checker(load_scene("panda_blocks"))._filter


def test_the_filter_takes_any_configuration_the_caller_has(both, panda_filter, monkeypatch):
    """What the checker passes on is made C-contiguous float64 first (a slice, integers)."""
    aot, _ = both
    scene = load_scene("panda_blocks")
    monkeypatch.setattr(kernels, "_LOADED", aot)
    flt = Checker(scene)._filter
    wide = np.zeros((3, 2 * scene.nq))
    wide[:, ::2] = scene.start_q
    assert flt.maybe_colliding_one(wide[0, ::2]) == flt.maybe_colliding_one(scene.start_q.copy())
    assert flt.maybe_colliding(wide[:, ::2]).tolist() == flt.maybe_colliding(np.tile(scene.start_q, (3, 1))).tolist()
    assert flt.maybe_colliding_one(np.zeros(scene.nq, dtype=np.int64)) in (True, False)
    # the kernels do not check bounds: a configuration of another length is refused before
    with pytest.raises(ValueError, match=f"a configuration of {scene.nq} values expected, got shape"):
        flt.maybe_colliding_one(scene.start_q[:-1])
    with pytest.raises(ValueError, match=f"a configuration of {scene.nq} values expected"):
        flt.lower_bounds(np.zeros(scene.nq + 1))
    with pytest.raises(ValueError, match=rf"configurations of shape \(N, {scene.nq}\) expected"):
        flt.maybe_colliding(np.zeros((2, scene.nq - 2)))


def test_only_the_current_and_safe_module_is_loaded(cache, private, monkeypatch):
    tmp_path = private
    monkeypatch.setenv("TMKIT_CACHE_DIR", str(tmp_path))
    os.chmod(tmp_path, 0o700)
    jit = kernels.select("auto")
    assert not jit.ahead_of_time and "no ahead-of-time module" in jit.origin and "make setup" in jit.origin
    with pytest.raises(RuntimeError, match="TMKIT_KERNELS=aot: no ahead-of-time module"):
        kernels.select("aot")
    with pytest.raises(ValueError, match="expected auto, aot or jit"):
        kernels.select("fast")
    # another key's module (older sources) is not this one
    os.makedirs(tmp_path / "kernels")
    built = kernels.aot_path(str(cache))
    stale = tmp_path / "kernels" / os.path.basename(built).replace("tmkit_kernels_", "tmkit_kernels_0")
    shutil.copy(built, stale)
    assert not kernels.select("auto").ahead_of_time
    # the current one, but others may write to it
    mine = kernels.aot_path(str(tmp_path))
    shutil.copy(built, mine)
    os.chmod(mine, 0o766)
    with pytest.warns(files.CacheWarning, match="others may write to it"):
        k = kernels.select("auto")
    assert not k.ahead_of_time and "others may write to it" in k.origin
    os.chmod(mine, 0o700)
    assert kernels.select("auto").ahead_of_time
    # the cache itself shared with others: nothing is loaded from it
    os.chmod(tmp_path, 0o777)
    with pytest.warns(files.CacheWarning, match="others may write to it"):
        k = kernels.select("auto")
    assert not k.ahead_of_time and "no usable cache directory" in k.origin
    os.chmod(tmp_path, 0o700)


def test_a_build_keeps_the_newest_other_keys_and_is_a_no_op_when_current(cache, tmp_path):
    d = tmp_path / "c"
    (d / "kernels").mkdir(parents=True)
    built = kernels.aot_path(str(cache))
    suffix = os.path.basename(built).split(".", 1)[1]
    olds = []
    for i in range(5):  # other checkouts' modules, the first the oldest
        old = d / "kernels" / f"tmkit_kernels_{i:016d}.{suffix}"
        old.write_bytes(b"another key's build")
        os.utime(old, (1_000_000 + i, 1_000_000 + i))
        olds.append(old)
    target = kernels.aot_path(str(d))
    shutil.copy(built, target)
    before = os.stat(target).st_mtime_ns
    assert kernels.build(str(d)) == target and os.stat(target).st_mtime_ns == before, "current: nothing built"
    assert all(o.exists() for o in olds), "a no-op build leaves the directory alone"
    os.remove(target)
    assert kernels.build(str(d)) == target and os.path.isfile(target)
    kept = [o.exists() for o in olds]
    assert kept == [False, False, True, True, True], "the newest other keys stay (other checkouts), the oldest go"
    assert len(list((d / "kernels").glob("tmkit_kernels_*"))) == kernels.KEEP_BUILDS


_CHILD = r"""
import sys
from tmkit_planner.checker import Checker, MotionCertifier, kernels
from tmkit_planner.scene import load_scene
import numpy as np
s = load_scene("panda_blocks")
ch = Checker(s)
ok = ch.is_valid(s.start_q, s.initial_state)
b = s.start_q.copy()
b[0] += 0.05  # a small turn of the first joint
c = MotionCertifier(ch).certify_path(np.stack([s.start_q, b]), s.initial_state)
print(kernels.load().ahead_of_time, ok, c.ok, "numba" in sys.modules)
"""


@pytest.mark.system
def test_a_process_checks_and_certifies_without_numba(cache):
    env = {**os.environ, "TMKIT_CACHE_DIR": str(cache)}
    env.pop("TMKIT_KERNELS", None)
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True", "True", "False"]
    env["TMKIT_KERNELS"] = "jit"
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True", "True", "True"]


def test_the_key_changes_with_the_sources(monkeypatch, tmp_path):
    src = tmp_path / "kernels_jit.py"
    src.write_text(kernels._SOURCE.read_text())
    monkeypatch.setattr(kernels, "_SOURCE", src)
    k1 = kernels.key()
    src.write_text(src.read_text() + "\n# a change\n")
    assert kernels.key() != k1 and len(k1) == 16


def test_the_candidate_kernels_agree(both, scene):
    """The candidate pairs: the same from both compilations, one state or a batch; a state has
    some exactly where the stop-at-first kernel flags it; -1 outside the limits."""
    aot, jit = both
    flt = Checker(scene)._filter
    IT, FT, R, P, C = flt.tables()
    Q = _random_q(scene, 300, 2)
    Q[:20, 0] = scene.upper[0] + 0.1  # outside the limits
    flags = np.zeros(len(Q), dtype=np.bool_)
    aot.run(Q, IT, FT, flags, np.zeros(flt.n_pairs, dtype=np.int64), R, P, C, False)
    m = flt.n_pairs
    answers = []
    for k in (aot, jit):
        X, K = flt._X.copy(), flt._K.copy()
        cand, count = np.empty(len(Q) * m, dtype=np.int64), np.empty(len(Q), dtype=np.int64)
        n = k.candidates(Q, IT, FT, X, K, cand, count)
        one = []
        for q in Q:
            c = k.candidates_one(np.ascontiguousarray(q), IT, FT, X, K)
            one.append((c, K[m : m + max(c, 0)].tolist()))
        answers.append((count, cand[:n], one))
    (c1, k1, o1), (c2, k2, o2) = answers
    assert np.array_equal(c1, c2) and np.array_equal(k1, k2) and o1 == o2
    assert (c1[:20] == -1).all() and (c1[20:] >= 0).all()
    assert np.array_equal(c1[20:] > 0, flags[20:])
    assert 0 < (c1[20:] > 0).mean() < 1
    # the batch lists each row's keys in turn, as the one-state kernel does
    assert k1.tolist() == [key for c, keys in o1 for key in keys]
    assert [c for c, _ in o1] == c1.tolist()
    with pytest.raises(TypeError, match="kernel candidates_one: argument 3"):
        aot.candidates_one(np.zeros(scene.nq), IT, FT, flt._X.astype(np.float32), flt._K)
