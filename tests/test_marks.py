"""Every test that starts a process carries the ``system`` mark, so that
``pytest -m "not system"`` runs no test whose outcome can depend on the machine's load.

Read from the source (no test is run): a test starts processes when it calls, directly,
through a function of its module or through one of its module's fixtures, ``subprocess``,
``Popen`` or the process helpers of ``tests/sysproc.py``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEST_DIRS = ["tests", "tmkit_planner/test", "tmkit_executor/test", "tmkit_cli/test"]
#: modules whose every call starts a process (``subprocess.run``, ``sysproc.start_tmkit``, ...)
STARTER_MODULES = {"subprocess", "sysproc"}


def _called(fn: ast.AST) -> set[str]:
    """Names a function calls: ``f(...)`` as ``f``, ``m.f(...)`` as ``m.f`` (and ``Popen``)."""
    out: set[str] = set()
    for node in ast.walk(fn):
        if isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Name):
                out.add(f.id)
            elif isinstance(f, ast.Attribute):
                if f.attr == "Popen":
                    out.add("Popen")
                if isinstance(f.value, ast.Name):
                    out.add(f"{f.value.id}.{f.attr}")
    return out


def _marked_system(decorators: list[ast.expr]) -> bool:
    return any("mark.system" in ast.unparse(d) for d in decorators)


def _starts_processes(path: Path, ignore_marks: bool = False) -> list[str]:
    """Names of the tests in ``path`` that start processes and lack the system mark
    (``ignore_marks``: whether marked or not)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    module_marked = any(
        isinstance(n, ast.Assign)
        and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in n.targets)
        and "mark.system" in ast.unparse(n.value)
        for n in tree.body
    )
    imported = [n for n in tree.body if isinstance(n, ast.ImportFrom) and n.module == "sysproc"]
    sysproc_names = {a.asname or a.name for n in imported for a in n.names}
    funcs = {n.name: n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)}
    calls = {name: _called(fn) for name, fn in funcs.items()}

    def direct(name: str) -> bool:
        c = calls[name]
        return bool(
            "Popen" in c
            or c & sysproc_names
            or any("." in x and x.split(".")[0] in STARTER_MODULES for x in c)
            or "spawn" in [a.arg for a in funcs[name].args.args]  # the conftest fixture that starts processes
        )

    starting = {n for n in funcs if direct(n)}
    changed = True
    while changed:  # through the module's own functions and fixtures
        changed = False
        for name, fn in funcs.items():
            if name in starting:
                continue
            uses = calls[name] | {a.arg for a in fn.args.args}
            if uses & starting:
                starting.add(name)
                changed = True
    if module_marked and not ignore_marks:
        return []
    return [
        name
        for name, fn in funcs.items()
        if name.startswith("test_") and name in starting and (ignore_marks or not _marked_system(fn.decorator_list))
    ]


def _test_files() -> list[Path]:
    return sorted(p for d in TEST_DIRS for p in (ROOT / d).glob("test_*.py"))


def test_the_scan_sees_processes():
    """The rule is not vacuous: known process-starting files are seen as such, in-process ones not."""
    seen = {p.name for p in _test_files() if _starts_processes(p, ignore_marks=True)}
    assert {"test_record_stop.py", "test_tmsmt.py", "test_replay_record.py", "test_plan_file_header.py"} <= seen
    assert not {"test_planfile.py", "test_bag2plan.py", "test_bag_roundtrip.py", "test_marks.py"} & seen


@pytest.mark.parametrize("path", _test_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_tests_that_start_processes_are_marked_system(path):
    unmarked = _starts_processes(path)
    assert not unmarked, (
        f"{path.relative_to(ROOT)}: {', '.join(unmarked)} start processes but lack @pytest.mark.system "
        "(they would run in `pytest -m 'not system'`, where the machine's load must not matter)"
    )


def _slow_tests(path: Path) -> list[str]:
    """Names of the tests in ``path`` that carry ``@pytest.mark.slow`` (or whose module does)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    module_slow = any(
        isinstance(n, ast.Assign)
        and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in n.targets)
        and "mark.slow" in ast.unparse(n.value)
        for n in tree.body
    )
    return [
        n.name
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
        and n.name.startswith("test_")
        and (module_slow or any("mark.slow" in ast.unparse(d) for d in n.decorator_list))
    ]


def test_test_fast_leaves_out_the_system_and_the_slow_tests():
    """``slow`` is registered next to ``system``, and ``make test-fast`` deselects both."""
    ini = (ROOT / "pytest.ini").read_text(encoding="utf-8")
    markers = [line.split(":")[0].strip() for line in ini.split("markers =", 1)[1].splitlines()[1:] if ":" in line]
    assert {"system", "slow"} <= set(markers), markers
    make = (ROOT / "Makefile").read_text(encoding="utf-8")
    recipe = make.split("\ntest-fast:", 1)[1].split("\n\n", 1)[0]
    assert '-m "not system and not slow"' in recipe, recipe
    assert any(_slow_tests(p) for p in _test_files()), "no test is marked slow: test-fast would be the unit subset"


@pytest.mark.parametrize("path", _test_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_slow_marks_cost_not_processes(path):
    """A test that starts processes is ``system`` (its time depends on the machine's load); ``slow``
    is for in-process tests that cost much, so a test carries one or the other, not ``slow`` alone
    for a process it starts."""
    both = set(_slow_tests(path)) & set(_starts_processes(path, ignore_marks=True))
    assert not both, f"{path.relative_to(ROOT)}: {', '.join(sorted(both))} start processes: mark them system, not slow"
