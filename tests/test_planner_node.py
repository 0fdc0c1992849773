"""System tests of the planner node: a real node process, real clients over DDS."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest
from sysproc import expect_line, start_planner, start_tmkit, stop_proc

from tmkit_planner import planfile
from tmkit_planner.checker import check_plan
from tmkit_planner.planfile import Plan
from tmkit_planner.planfile.start import start_header
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system

SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"
TMKIT = shutil.which("tmkit")


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    out = tmp_path_factory.mktemp("plans")
    proc = start_planner("-p", "scene:=panda_blocks", "-p", f"output_dir:={out}", "-p", "timeout:=60.0")
    yield proc, out
    stop_proc(proc)


def request(*args, timeout=180):
    return subprocess.run([TMKIT, "request", "--wait", "30", *args], capture_output=True, text=True, timeout=timeout)


def test_sussman_request_succeeds_and_the_plan_passes_the_checker(planner, tmp_path):
    _proc, out = planner
    dst = tmp_path / "sussman.tmp"
    r = request("--goal", SUSSMAN, "-o", str(dst))
    assert r.returncode == 0, r.stderr
    plan = planfile.parse_file(dst)
    assert [a.text.split()[0] for a in plan.actions] == ["UNSTACK", "PUT-DOWN", "PICK-UP", "STACK", "PICK-UP", "STACK"]
    assert check_plan(load_scene("panda_blocks"), plan).ok
    scene = load_scene("panda_blocks")
    assert start_header(plan) == dict(zip(scene.joint_names, scene.start_q.tolist(), strict=True))
    # the node wrote it to its output directory too
    assert any(planfile.parse_file(p) == plan for p in out.glob("plan-*.tmp"))


@pytest.mark.parametrize(
    "goal,fragment",
    [
        ("(and (on block_a block_b)", "cannot parse the goal formula"),
        ("(on block_a block_q)", "unknown object 'block_q'"),
        ("(onn block_a block_b)", "unknown predicate 'onn'"),
    ],
)
def test_bad_requests_fail_with_a_message_and_the_node_keeps_serving(planner, goal, fragment):
    r = request("--goal", goal)
    assert r.returncode == 1
    assert fragment in r.stderr
    assert planner[0].poll() is None


def test_bad_scene_yaml_is_named(planner):
    r = request("--goal", "(holding block_a)", "--scene", "robot: {urdf: nowhere}\nframes: [\n")
    assert r.returncode == 1 and "bad scene" in r.stderr


def test_five_concurrent_requests_are_all_answered(planner):
    goals = [SUSSMAN, "(on block_c block_b)", "(holding block_b)", "(on block_a block_q)", "(on block_b block_a)"]
    procs = [start_tmkit("request", "--wait", "30", "--goal", g, "-o", os.devnull) for g in goals]
    results = [p.communicate(timeout=300) for p in procs]
    codes = [p.returncode for p in procs]
    assert codes == [0, 0, 0, 1, 0], results
    assert "unknown object 'block_q'" in results[3][1]


def test_late_subscriber_gets_the_last_plan(planner, tmp_path):
    r = request("--goal", "(on block_c block_b)", "-o", str(tmp_path / "sent.tmp"))
    assert r.returncode == 0, r.stderr
    # a subscriber that starts after the plan was published (transient local)
    sub = subprocess.run(
        [
            sys.executable,
            os.path.join(os.path.dirname(__file__), "procs", "plan_subscriber.py"),
            str(tmp_path / "got.tmp"),
            "/tmkit/plan",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert sub.returncode == 0, sub.stderr
    got = planfile.parse_file(tmp_path / "got.tmp")
    sent = planfile.parse_file(tmp_path / "sent.tmp")
    assert [a.text for a in got.actions] == [a.text for a in sent.actions]
    assert got.reparents == sent.reparents
    # the plan file begins with its start header (where the plan starts: the scene's start);
    # the message carries the ops alone: the same waypoints, no resampling
    scene = load_scene("panda_blocks")
    assert start_header(sent) == dict(zip(scene.joint_names, scene.start_q.tolist(), strict=True))
    assert got == Plan(list(sent.ops)[1:])


def _action(*args):
    import json

    r = subprocess.run(
        [sys.executable, os.path.join(os.path.dirname(__file__), "procs", "plan_action_client.py"), *args],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_planning_action_gives_feedback(planner):
    from action_msgs.msg import GoalStatus

    res = _action(SUSSMAN)
    assert res["success"] and res["goal_status"] == GoalStatus.STATUS_SUCCEEDED
    # the default task planner (Fast Downward) reports no horizons; the phases come all the same
    assert res["feedback"] >= 3 and "task" in res["phases"] and "motion" in res["phases"]
    assert "a STACK block_a block_b" in res["plan_file"]


def test_planning_action_can_be_canceled(planner):
    from action_msgs.msg import GoalStatus

    res = _action(SUSSMAN, "cancel")
    assert res["goal_status"] == GoalStatus.STATUS_CANCELED
    assert res["result_status"] == "canceled" and not res["success"]


def test_the_readme_example_client_node_works(planner, tmp_path):
    example = os.path.join(os.path.dirname(__file__), "..", "examples", "plan_client_node.py")
    out = tmp_path / "from_example.tmp"
    r = subprocess.run(
        [sys.executable, example, "(on block_c block_b)", str(out)], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    plan = planfile.parse_file(out)
    assert [a.text for a in plan.actions] == ["UNSTACK block_c block_a", "STACK block_c block_b"]


def _check(path, scene=""):
    import json

    r = subprocess.run(
        [sys.executable, os.path.join(os.path.dirname(__file__), "procs", "check_plan_client.py"), str(path), scene],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_check_plan_service(planner, tmp_path):
    data = os.path.join(os.path.dirname(__file__), "..", "tmkit_planner", "test", "data")
    good = _check(os.path.join(data, "panda_unstack_c.tmp"))
    assert good["ok"] and good["states_checked"] > 0
    bad = _check(os.path.join(data, "panda_carry_into_table.tmp"))
    assert not bad["ok"] and bad["op_index"] >= 0 and any("collision" in v for v in bad["violations"])
    broken = tmp_path / "broken.tmp"
    broken.write_text("a X\nm j1\np 1 2\n")
    res = _check(broken)
    assert not res["ok"] and "<plan_file>:3:1:" in res["message"]
    res = _check(os.path.join(data, "panda_unstack_c.tmp"), "no_such_scene")
    assert not res["ok"] and "bad scene" in res["message"]


def test_a_client_that_gives_up_does_not_break_the_node(planner, tmp_path):
    goal = "(and (on block_b block_c) (on block_a block_b))"  # Sussman, written as no other test here does
    quitter = start_tmkit("request", "--wait", "30", "--goal", goal, "-o", os.devnull)
    # the client goes away while its request is being planned
    expect_line(planner[0], f"planning: goal {goal} ", timeout=60, contains=True)
    quitter.kill()
    quitter.wait()
    r = request("--goal", "(on block_c block_b)", "-o", str(tmp_path / "after.tmp"))
    assert r.returncode == 0, r.stderr
    assert planner[0].poll() is None
