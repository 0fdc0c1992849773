"""``tmkit plan`` without a scene: pure task planning to an action-only plan file."""

import shutil
import subprocess
from pathlib import Path

import pytest

from tmkit_planner import planfile

pytestmark = pytest.mark.system  # every test here runs the tmkit command as a process

ROOT = Path(__file__).resolve().parents[2]


def run(*args):
    return subprocess.run([shutil.which("tmkit"), *args], capture_output=True, text=True)


def test_pure_task_plan_writes_action_only_plan(tmp_path):
    out = tmp_path / "out.tmp"
    r = run("plan", "--domain", "blocks", "--problem", str(ROOT / "examples" / "sussman.pddl"), "-o", str(out))
    assert r.returncode == 0, r.stderr
    plan = planfile.parse_file(out)
    assert [a.text for a in plan.actions] == [
        "UNSTACK c a",
        "PUT-DOWN c",
        "PICK-UP b",
        "STACK b c",
        "PICK-UP a",
        "STACK a b",
    ]
    assert plan.summary().motion_plans == 0


def test_broken_pddl_names_the_file(tmp_path):
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (problem p) (:domain blocks) (:objects a - block) (:init (ontable a) (:goal (holding a)))")
    r = run("plan", "--domain", "blocks", "--problem", str(bad))
    assert r.returncode == 2
    assert f"{bad}: cannot parse the PDDL problem" in r.stderr


def test_infeasible_and_usage_errors(tmp_path):
    p = tmp_path / "imp.pddl"
    p.write_text(
        "(define (problem p) (:domain blocks) (:objects a b - block)"
        " (:init (ontable a) (ontable b) (clear a) (clear b) (handempty)) (:goal (and (on a b) (on b a))))"
    )
    r = run("plan", "--domain", "blocks", "--problem", str(p), "--max-horizon", "6")
    assert r.returncode == 1 and "infeasible" in r.stderr and "6" in r.stderr
    r = run("plan", "--problem", str(p))
    assert r.returncode == 2 and "--domain and --problem" in r.stderr
