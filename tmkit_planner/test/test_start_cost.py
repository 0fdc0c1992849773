"""What a planning process's start avoids: the PDDL grammars load from an on-disk cache
(test_cache_trust.py), toppra is imported without matplotlib and scipy.optimize, Z3 waits for an SMT planner."""

import subprocess
import sys
from importlib import resources

import pytest

from tmkit_planner import files
from tmkit_planner.task import parsing

DOMAIN = (resources.files("tmkit_planner") / "domains" / "tm-blocks.pddl").read_text()


def _fresh_parse(monkeypatch) -> list[str]:
    """The tm-blocks domain's action names, parsed by parsers built anew (from the cache if any)."""
    monkeypatch.setattr(parsing, "_PARSERS", {})
    dom = parsing.parse_domain(DOMAIN, "tm-blocks.pddl")
    return sorted(str(a.name) for a in dom.actions)


def test_no_cache_when_the_cache_dir_is_off(tmp_path, monkeypatch):
    monkeypatch.setenv("TMKIT_CACHE_DIR", "")
    assert files.cache_dir() is None
    assert _fresh_parse(monkeypatch) == ["pick-up", "put-down", "stack", "unstack"]
    blocked = tmp_path / "file"
    blocked.write_text("a file where the directory would be")
    monkeypatch.setenv("TMKIT_CACHE_DIR", str(blocked / "sub"))
    assert files.cache_dir() is None
    assert _fresh_parse(monkeypatch) == ["pick-up", "put-down", "stack", "unstack"]
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)  # others may write there: nothing is read from there (test_cache_trust.py)
    monkeypatch.setenv("TMKIT_CACHE_DIR", str(shared))
    with pytest.warns(files.CacheWarning, match="others may write to it"):
        assert files.cache_dir() is None
        assert _fresh_parse(monkeypatch) == ["pick-up", "put-down", "stack", "unstack"]
    assert list(shared.iterdir()) == []


_CHILD = r"""
import sys
from tmkit_planner.trajectory.timing import _import_toppra
import tmkit_planner.task
toppra = _import_toppra()
names = ("matplotlib", "matplotlib.pyplot", "scipy.optimize", "z3")
print("after toppra:", sorted(m for m in names if m in sys.modules))
import numpy as np
import scipy.interpolate as si
spline = si.make_smoothing_spline(np.linspace(0, 1, 20), np.linspace(0, 1, 20) ** 2)  # calls minimize_scalar
print("smoothing spline:", round(float(spline(0.5)), 2))
opt = sys.modules["scipy.optimize"]
print("scipy.optimize real:", type(opt).__name__, hasattr(opt, "__path__"))
import matplotlib
matplotlib.use("Agg")
import matplotlib.patches
import matplotlib.pyplot as plt
import toppra.algorithm.algorithm as alg
print("pyplot:", alg.plt.figure is plt.figure, hasattr(sys.modules["matplotlib"], "__path__"))
print("z3:", tmkit_planner.task.SmtPlanner.__name__, "z3" in sys.modules)
"""


@pytest.mark.system
def test_toppra_imports_without_matplotlib_and_scipy_optimize_and_they_work_later():
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.splitlines() == [
        "after toppra: []",
        "smoothing spline: 0.25",
        "scipy.optimize real: module True",
        "pyplot: True True",
        "z3: SmtPlanner False",
    ]


@pytest.mark.system
def test_z3_is_imported_by_the_first_smt_planner():
    child = (
        "import sys; from tmkit_planner import task; print('z3' in sys.modules);"
        "d = task.parse_domain(open(sys.argv[1]).read(), 'tm-blocks.pddl');"
        "p = task.make_problem(d, {'a': 'block', 'b': 'block', 'l': 'location'},"
        " {('ontable', 'a', 'l'), ('ontable', 'b', 'l'), ('clear', 'a'), ('clear', 'b'), ('handempty',)}, '(on a b)');"
        "plan = task.SmtPlanner(p).next_plan(); print('z3' in sys.modules, [a.text for a in plan.actions])"
    )
    path = resources.files("tmkit_planner") / "domains" / "tm-blocks.pddl"
    out = subprocess.run(
        [sys.executable, "-c", child, str(path)], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.splitlines() == ["False", "True ['PICK-UP a l', 'STACK a b']"]
