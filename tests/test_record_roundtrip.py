"""The bag round trip over real DDS, and one set of counts for one plan file.

``replay --record`` -> ``bag2plan`` -> ``check`` -> ``replay --record`` -> ``bag2plan``
gives the same plan again; ``plan``, ``check``, ``replay`` and ``bag2plan`` report the
same counts for it (:meth:`Plan.summary`: a start header is not a motion of the plan).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from sysproc import proc_env, tmkit_cmd

from tmkit_executor import bag as bags
from tmkit_planner import planfile as pf
from tmkit_planner.planfile.start import start_header, with_start_header
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system

DATA = Path(__file__).resolve().parents[1] / "tmkit_planner" / "test" / "data"
SCENE = "panda_blocks"
COUNTS = re.compile(
    r"(\d+) ops: (\d+) actions, (\d+) motions, (\d+) waypoints, (\d+) reparents(, after a start header)?"
)


def tmkit(*args: object, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(tmkit_cmd(*args), env=proc_env(), capture_output=True, text=True, timeout=timeout)


def counts_in(text: str) -> tuple:
    m = COUNTS.search(text)
    assert m, f"no counts in {text!r}"
    *nums, header = m.groups()
    return (*map(int, nums), header is not None)


def summary_tuple(plan: pf.Plan) -> tuple:
    s = plan.summary()
    return (s.ops, s.actions, s.motion_plans, s.waypoints, s.reparents, s.start_header)


def events(plan: pf.Plan) -> list:
    """The actions and reparents of a plan, in order."""
    return [op for op in plan if not isinstance(op, pf.MotionPlan)]


def replay_record(plan: Path, bag: Path) -> tuple[int, str]:
    """Stream ``plan`` and record it; the states streamed and the outcome line."""
    r = tmkit("replay", plan, "--scene", SCENE, "--rate", 250, "--wait-timeout", 60, "--record", bag)
    assert r.returncode == 0, r.stdout + r.stderr
    streamed = int(re.search(r"(\d+) states streamed", r.stdout).group(1))
    # every streamed state reached the bag: nothing below depends on what a loaded machine dropped
    assert bags.bag_info(bag).counts()["/joint_states"] == streamed
    (executed,) = [line for line in r.stdout.splitlines() if ": executed " in line]
    return streamed, executed


def bag2plan(bag: Path, out: Path) -> tuple[pf.Plan, str]:
    r = tmkit("bag2plan", bag, "-o", out)
    assert r.returncode == 0, r.stderr
    return pf.parse_file(out), r.stderr


def test_record_bag2plan_check_replay_record_gives_the_same_plan(tmp_path):
    scene = load_scene(SCENE)
    original = with_start_header(pf.parse_file(DATA / "panda_unstack_c.tmp"), scene.joint_names, scene.start_q)
    p0 = tmp_path / "p0.tmp"
    pf.write_file(original, p0)

    replay_record(p0, tmp_path / "bag1")
    a, _ = bag2plan(tmp_path / "bag1", tmp_path / "a.tmp")
    assert start_header(a) == start_header(original)
    assert a.summary() == original.summary()
    assert events(a) == events(original)
    c = tmkit("check", tmp_path / "a.tmp", "--scene", SCENE)
    assert c.returncode == 0, c.stdout + c.stderr  # joins within the checker's 1e-6 jump tolerance

    replay_record(tmp_path / "a.tmp", tmp_path / "bag2")
    b, _ = bag2plan(tmp_path / "bag2", tmp_path / "b.tmp")
    assert [type(op) for op in b] == [type(op) for op in a]
    assert events(b) == events(a)
    assert b.summary() == a.summary()
    for ma, mb in zip(a.motion_plans, b.motion_plans, strict=True):
        assert ma.variables == mb.variables
        np.testing.assert_allclose(mb.waypoints, ma.waypoints, rtol=0, atol=bags.DEFAULT_TOLERANCE)


def test_plan_check_replay_and_bag2plan_give_one_set_of_counts(tmp_path):
    out = tmp_path / "c.tmp"
    r = tmkit("plan", "--scene", SCENE, "--goal", "(on block_c block_b)", "--deterministic", "-o", out)
    assert r.returncode == 0, r.stderr
    plan = pf.parse_file(out)
    want = summary_tuple(plan)
    # a start header, then per action the arm's motion and the fingers' (before the reparent)
    assert want[-1] and want[2] == 2 * want[1]
    # tmkit plan's table: the counts of the plan (header not counted)
    rows = re.findall(r"│ (ops|actions|motions|waypoints|reparents)\s*│\s*(\d+)", r.stderr)
    names = ["ops", "actions", "motions", "waypoints", "reparents"]
    assert {k: int(v) for k, v in rows} == dict(zip(names, want[:5], strict=True))
    (found,) = re.findall(r"found a plan with (\d+) actions, (\d+) motions and (\d+) waypoints", out.read_text())
    assert tuple(map(int, found)) == want[1:4]

    c = tmkit("check", out, "--scene", SCENE)
    assert c.returncode == 0, c.stdout
    assert counts_in(c.stdout) == want
    _, executed = replay_record(out, tmp_path / "bag")
    assert counts_in(executed) == want
    v = tmkit("validate", out)
    assert v.returncode == 0 and f"ok: {want[0]} ops, {want[1]} actions, {want[2]} motion plans" in v.stdout

    rebuilt, said = bag2plan(tmp_path / "bag", tmp_path / "back.tmp")
    assert counts_in(said) == summary_tuple(rebuilt)
    assert summary_tuple(rebuilt)[:3] == want[:3] and summary_tuple(rebuilt)[4:] == want[4:]
