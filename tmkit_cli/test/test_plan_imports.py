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
