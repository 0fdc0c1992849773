"""A pure task plan (``tmkit plan --domain/--problem``, ``tmkit tmsmt`` without a scene) imports
only what task planning needs, and writes the same action-only plan file the plan-file writer
writes."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

from tmkit_cli.plan_cmd import write_actions, write_actions_file
from tmkit_planner import planfile

ROOT = Path(__file__).resolve().parents[2]
SUSSMAN = ROOT / "examples" / "sussman.pddl"

#: What a pure task plan may import beyond the standard library and what the interpreter had
#: loaded before (site hooks): the command line, the PDDL parser, Fast Downward's translator.
ALLOWED = {"click", "lark", "pddl", "tmkit_cli", "tmkit_planner", "fast_downward", "interegular", "regex"}
#: tmkit's own parts a task plan never needs.
NOT_NEEDED = (
    "tmkit_planner.scene",
    "tmkit_planner.checker",
    "tmkit_planner.motion",
    "tmkit_planner.trajectory",
    "tmkit_planner.semantics",
    "tmkit_planner.tamp",
    "tmkit_planner.service",
    "tmkit_planner.planfile.parser",
    "tmkit_planner.planfile.writer",
    "tmkit_executor",
    "tmkit_ros",
)

_CHILD = r"""
import json, sys
before = set(sys.modules)
from tmkit_cli import main
try:
    main(sys.argv[1:], standalone_mode=False)
except SystemExit as e:
    code = e.code
else:
    code = 0
new = sorted(set(sys.modules) - before)
print(json.dumps({"code": code, "modules": new}), file=sys.stderr)
"""


def _imports(*args: str, cwd: Path) -> tuple[int, list[str], str]:
    out = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, timeout=300, cwd=cwd)
    report = json.loads(out.stderr.strip().splitlines()[-1])
    return report["code"], report["modules"], out.stdout


def _third_party(modules: list[str]) -> set[str]:
    tops = {m.split(".")[0] for m in modules}
    return {t for t in tops if t not in sys.stdlib_module_names and not t.startswith("_")}


@pytest.mark.system
@pytest.mark.parametrize("how", ["plan", "tmsmt"])
def test_a_pure_task_plan_imports_only_task_planning(how, tmp_path):
    domain = ROOT / "tmkit_planner" / "tmkit_planner" / "domains" / "blocks.pddl"
    if how == "plan":
        args = ("plan", "--domain", str(domain), "--problem", str(SUSSMAN))
    else:
        args = ("tmsmt", str(domain), str(SUSSMAN))
    code, modules, stdout = _imports(*args, cwd=tmp_path)
    assert code == 0, stdout
    assert [ln for ln in stdout.splitlines() if ln.startswith("a ")] == [
        "a UNSTACK c a",
        "a PUT-DOWN c",
        "a PICK-UP b",
        "a STACK b c",
        "a PICK-UP a",
        "a STACK a b",
    ]
    assert _third_party(modules) <= ALLOWED, sorted(_third_party(modules) - ALLOWED)
    for heavy in ("numpy", "rich", "scipy", "z3", "pinocchio", "coal", "ompl", "rclpy", "toppra", "numba"):
        assert heavy not in modules, heavy
    assert not [m for m in modules if m.startswith(NOT_NEEDED)]
    assert "tmkit_planner.task.fd" in modules and "tmkit_planner.task.grounding" in modules


@pytest.mark.parametrize(
    "texts,header",
    [
        (["UNSTACK c a", "PUT-DOWN c"], "task plan for p.pddl (domain blocks)"),
        (["  PICK-UP a\t", "x"], None),
        ([], "two\nlines\r\n"),
        (["MOVE ä ö"], ""),
    ],
)
def test_the_action_only_writer_writes_what_the_plan_file_writer_writes(texts, header, tmp_path):
    buf = io.StringIO()
    write_actions(texts, buf, header)
    plan = planfile.Plan([planfile.Action(t) for t in texts])
    assert buf.getvalue() == planfile.dumps(plan, header=header)
    path = tmp_path / "out.tmp"
    write_actions_file(texts, str(path), header)
    assert path.read_text(encoding="utf-8") == planfile.dumps(plan, header=header)
    assert [a.text for a in planfile.parse_file(path).actions] == [a.text for a in plan.actions]


@pytest.mark.parametrize(
    "texts,header", [(["a # b"], None), (["two\nlines"], None), (["  "], None), (["ok"], "bad\x00header")]
)
def test_the_action_only_writer_refuses_what_the_plan_file_cannot_hold(texts, header, tmp_path):
    with pytest.raises(ValueError) as ours:
        write_actions(texts, io.StringIO(), header)
    with pytest.raises(ValueError) as theirs:
        planfile.dumps(planfile.Plan([planfile.Action(t) for t in texts]), header=header)
    assert str(ours.value) == str(theirs.value)
    path = tmp_path / "out.tmp"
    path.write_text("before\n")
    with pytest.raises(ValueError):
        write_actions_file(texts, str(path), header)
    assert path.read_text() == "before\n" and list(tmp_path.iterdir()) == [path]


@pytest.mark.system
def test_bench_task_process_times_both_as_processes():
    args = ("bench", "task", "--process", "--families", "on", "--sizes", "4", "--problems", "1", "--json")
    out = subprocess.run(
        [sys.executable, "-m", "tmkit_cli", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["mode"] == "process" and res["families"] == ["on"]
    (row,) = res["on"]
    assert row["blocks"] == 4 and row["solved"] == "1/1"
    assert row["tmkit_s"] > 0 and row["fd_s"] > 0 and row["ratio"] > 0 and row["cpu_ratio"] > 0
    assert 0 < row["tmkit_first_output_s"] <= row["tmkit_s"]
    assert row["len_diff"] is not None and row["len_diff"] <= 0, "never longer than Fast Downward's plan"
    assert 0 < res["startup_first_output_median_s"] <= res["startup_first_output_s"]


# --------------------------------------------------------------------------- the command's own start

#: What the ``tmkit`` process of a pure task plan imports beyond the standard library (its domain
#: from the cache, a plain problem): tmkit and Fast Downward's translator, nothing else.
START_ALLOWED = {"tmkit_cli", "tmkit_planner", "fast_downward"}
#: Modules the command's start does without (each a few ms; Fast Downward's translator imports
#: none of them either: its own imports, shutil among them, are the same in its driver).
START_NOT_NEEDED = ("click", "lark", "pddl", "tempfile", "hashlib", "inspect", "dataclasses")


@pytest.fixture
def private_cache(monkeypatch):
    """A cache directory whose whole chain only this user can write to (pytest's tmp_path lies
    under the world-writable /tmp, which the cache refuses)."""
    import os
    import shutil
    import tempfile

    from tmkit_planner import files

    base = os.path.join(os.path.expanduser("~"), ".cache")
    os.makedirs(base, mode=0o700, exist_ok=True)
    try:
        files.open_trusted_dir(base)
    except files.UntrustedPath as e:
        pytest.skip(f"no private directory to test in: {e}")
    d = tempfile.mkdtemp(prefix="tmkit-test-", dir=base)
    monkeypatch.setenv("TMKIT_CACHE_DIR", d)
    yield d
    shutil.rmtree(d, ignore_errors=True)


def _tmkit_imports(*args: str, cwd: Path) -> tuple[subprocess.CompletedProcess, set[str]]:
    """``tmkit ARGS`` (the command's script, as a user runs it) under ``python -X importtime``:
    its result and the modules it imported."""
    import os
    import shutil

    script = shutil.which("tmkit")
    assert script, "the tmkit command is not on PATH (source env.sh)"
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    out = subprocess.run(
        [sys.executable, "-X", "importtime", script, *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env=env,
    )
    names = [ln.rsplit("|", 1)[1] for ln in out.stderr.splitlines() if ln.startswith("import time:") and "|" in ln]
    # what the interpreter's start imported (site and the environment's .pth hooks) is not the command's
    starts = [i for i, n in enumerate(names) if n == " site"]
    return out, {n.strip() for n in names[starts[-1] + 1 if starts else 1 :]}


PLAN = ["a UNSTACK c a", "a PUT-DOWN c", "a PICK-UP b", "a STACK b c", "a PICK-UP a", "a STACK a b"]


@pytest.mark.system
def test_the_command_plans_a_task_without_the_heavy_modules(tmp_path, private_cache):
    domain = ROOT / "tmkit_planner" / "tmkit_planner" / "domains" / "blocks.pddl"
    args = ("plan", "--domain", str(domain), "--problem", str(SUSSMAN))
    first, _ = _tmkit_imports(*args, cwd=tmp_path)  # parses the domain, fills the cache
    assert first.returncode == 0, first.stderr
    out, mods = _tmkit_imports(*args, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert [ln for ln in out.stdout.splitlines() if ln.startswith("a ")] == PLAN
    assert out.stdout == first.stdout
    assert "tmkit_planner.task.fd" in mods and "tmkit_cli.taskplan" in mods
    # (org: the copy module's probe for Jython's org.python.core)
    third = {m.split(".")[0] for m in mods} - set(sys.stdlib_module_names) - {"org"}
    assert {t for t in third if not t.startswith("_")} <= START_ALLOWED
    for heavy in (*START_NOT_NEEDED, "numpy", "rich", "z3", "pinocchio", "coal", "ompl", "rclpy"):
        assert heavy not in mods, heavy
    assert not [m for m in mods if m.startswith(NOT_NEEDED)]
    assert "tmkit_cli.plan_cmd" not in mods


@pytest.mark.system
@pytest.mark.parametrize(
    "extra",
    [
        (),
        ("-o", "-"),
        ("--timeout=30", "--max-horizon", "20"),
        ("--fast",),
        ("--timings", "t.json"),  # not a plain command line: click's path
        ("--goal", "(on a b)"),  # click's path, and its error
    ],
)
def test_the_plain_start_and_clicks_path_plan_the_same(extra, tmp_path, private_cache):
    import os
    import shutil

    from tmkit_cli.taskplan import plain_plan_args

    domain = ROOT / "tmkit_planner" / "tmkit_planner" / "domains" / "blocks.pddl"
    args = ["plan", "--domain", str(domain), "--problem", str(SUSSMAN), *extra]
    plain = plain_plan_args(args)
    assert (plain is not None) == (extra[:1] not in (("--timings",), ("--goal",)))
    env = dict(os.environ)
    ours = subprocess.run([shutil.which("tmkit"), *args], capture_output=True, text=True, cwd=tmp_path, env=env)
    # the same command line through click (python -m: the plain start is the tmkit script's only)
    theirs = subprocess.run(
        [sys.executable, "-m", "tmkit_cli", *args], capture_output=True, text=True, cwd=tmp_path, env=env
    )
    assert (ours.returncode, ours.stdout) == (theirs.returncode, theirs.stdout)
    assert ours.stderr.splitlines()[:1] == theirs.stderr.splitlines()[:1]


@pytest.mark.parametrize(
    "args,expected",
    [
        (["plan", "--domain", "d", "--problem", "p"], {"domain_path": "d", "problem_path": "p"}),
        (["plan", "--problem=p", "--domain=d", "-o", "-", "--optimal"], {"output": "-", "optimal": True}),
        (["plan", "--domain", "d", "--problem", "p", "--timeout", "1.5", "--max-horizon=7"], {"max_horizon": 7}),
        (["plan", "--domain", "d"], None),
        (["plan", "--domain", "d", "--problem"], None),
        (["plan", "--domain", "d", "--problem", "p", "--fast", "--optimal"], None),
        (["plan", "--domain", "d", "--domain", "e", "--problem", "p"], None),
        (["plan", "--domain", "d", "--problem", "p", "--timeout", "x"], None),
        (["plan", "--domain", "d", "--problem", "p", "--timeout", "-1"], None),
        (["plan", "--domain", "d", "--problem", "p", "--scene", "s"], None),
        (["plan", "--domain", "d", "--problem", "p", "-h"], None),
        (["plan", "--domain", "d", "--problem", "-"], None),
        (["plan", "--domain", "d", "--problem", "p", "-ofile"], None),
        (["--namespace", "x", "plan", "--domain", "d", "--problem", "p"], None),
        (["check", "--domain", "d", "--problem", "p"], None),
        ([], None),
    ],
)
def test_plain_command_lines(args, expected):
    from tmkit_cli.taskplan import plain_plan_args

    got = plain_plan_args(args)
    if expected is None:
        assert got is None
    else:
        assert got is not None and expected.items() <= got.items()
        assert set(got) >= {"domain_path", "problem_path", "timeout", "max_horizon"}
