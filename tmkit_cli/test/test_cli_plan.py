"""``tmkit plan`` without a scene: pure task planning to an action-only plan file; and ``tmkit bench e2e``."""

import json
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
    assert f"{bad}:1:" in r.stderr and ": cannot parse the PDDL problem: unexpected" in r.stderr


def test_infeasible_and_usage_errors(tmp_path):
    p = tmp_path / "imp.pddl"
    p.write_text(
        "(define (problem p) (:domain blocks) (:objects a b - block)"
        " (:init (ontable a) (ontable b) (clear a) (clear b) (handempty)) (:goal (and (on a b) (on b a))))"
    )
    r = run("plan", "--domain", "blocks", "--problem", str(p), "--max-horizon", "6")
    assert r.returncode == 1 and "infeasible" in r.stderr and "proven" in r.stderr
    r = run("plan", "--domain", "blocks", "--problem", str(p), "--max-horizon", "6", "--optimal")
    assert r.returncode == 1 and "infeasible" in r.stderr and "6" in r.stderr
    r = run("plan", "--problem", str(p))
    assert r.returncode == 2 and "--domain and --problem" in r.stderr


# ---------------------------------------------------------------- bounded reads, no tracebacks
def _one_line_error(r, code=2):
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr and r.stderr.strip(), r.stderr
    return r.stderr.strip().splitlines()[-1]


def test_dev_zero_is_refused_at_once_by_every_command(tmp_path):
    # each would read until memory runs out without the bound (the subprocess timeout guards the test)
    for args in (
        ("plan", "--domain", "/dev/zero", "--problem", str(ROOT / "examples" / "sussman.pddl")),
        ("plan", "--scene", "panda_blocks", "--domain", "/dev/zero", "--goal", "(on block_a block_b)"),
        ("request", "--start-world", "/dev/zero", "--goal", "(on block_a block_b)"),
        ("request", "--problem", "/dev/zero"),
        ("replay", "/dev/zero"),
    ):
        r = subprocess.run([shutil.which("tmkit"), *args], capture_output=True, text=True, timeout=120)
        line = _one_line_error(r)
        assert "/dev/zero: not a regular file" in line, (args, line)


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    import os

    fifo = tmp_path / "domain.fifo"
    os.mkfifo(fifo)
    r = subprocess.run(
        [shutil.which("tmkit"), "plan", "--domain", str(fifo), "--problem", str(fifo)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert f"{fifo}: not a regular file" in _one_line_error(r)


def test_empty_and_binary_domains_are_located_errors(tmp_path):
    empty = tmp_path / "empty.tmp"
    empty.write_bytes(b"")
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(bytes(range(256)) * 8)  # ASCII up to 0x7f, a line feed at 0x0a, then 0x80
    control = tmp_path / "control.pddl"
    control.write_bytes(b"(define (domain x)\n \x01\x02)")
    sussman = str(ROOT / "examples" / "sussman.pddl")
    for path, where in (
        (empty, ":1:1: the PDDL domain is empty"),
        (garbage, ":2:118: not UTF-8 text (byte 0x80)"),
        (control, ":2:2: the PDDL domain holds the control character U+0001"),
    ):
        for extra in (["--problem", sussman], ["--scene", "panda_blocks", "--goal", "(on block_a block_b)"]):
            r = run("plan", "--domain", str(path), *extra)
            assert f"{path}{where}" in _one_line_error(r), (path, extra, r.stderr)


def test_a_domain_over_the_size_limit_is_refused(tmp_path):
    big = tmp_path / "big.pddl"
    big.write_text("; " + "x" * (2 * 1024 * 1024) + "\n(define (domain x))\n")
    r = run("plan", "--domain", str(big), "--problem", str(ROOT / "examples" / "sussman.pddl"))
    assert "larger than the maximum of 1048576 bytes" in _one_line_error(r)


def test_a_start_world_nested_too_deeply_is_one_line(tmp_path):
    # JSON nested deeper than the JSON reader goes: reported with the file, never a traceback
    deep = tmp_path / "world.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    r = subprocess.run(
        [shutil.which("tmkit"), "request", "--start-world", str(deep), "--goal", "(on a b)"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert str(deep) in _one_line_error(r)


def test_bench_e2e_splits_the_wall_time_into_phases():
    r = run("bench", "e2e", "--runs", "1", "--deterministic", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    phases = {p["phase"]: p["median (s)"] for p in d["phases"]}
    assert list(phases) == [
        "start + imports",
        "scene build",
        "set-up",
        "task",
        "motion",
        "check",
        "other planning",
        "write",
        "summary + exit",
    ]
    assert all(v >= 0 for v in phases.values())
    # the phases account for the whole wall time of the process, nothing twice
    assert sum(phases.values()) == pytest.approx(d["wall, median (s)"], rel=1e-3)
    assert d["command"].endswith("--deterministic") and d["runs"] == 1 and d["cpus"] >= 1
    assert d["cpu (user + system), median (s)"] > 0
    assert 0 < d["speed probe (s)"] < 30
    assert d["checker kernels"].startswith(("compiled ahead of time", "numba's just-in-time")), d["checker kernels"]


def test_first_plan_keeps_the_first_task_plan(tmp_path):
    """Without --deterministic the loop searches for a shorter task plan; --first-plan keeps the
    first: the detour goal's 14 actions from lama-first stay 14 (docs/planning.md, Anytime)."""
    goal = "(and (ontable block_a table_0_0) (on block_b block_c))"
    out, timings = tmp_path / "p.tmp", tmp_path / "t.json"
    args = ["--goal", goal, "--first-plan", "-o", str(out), "--timings", str(timings)]
    r = run("plan", "--scene", "panda_blocks", *args)
    assert r.returncode == 0, r.stderr
    st = json.loads(timings.read_text())["stats"]
    assert st["improve_attempts"] == 0 and st["improvements"] == 0 and st["candidates"] == 1
    assert sum(1 for op in planfile.parse_file(str(out)).ops if type(op).__name__ == "Action") == 14
