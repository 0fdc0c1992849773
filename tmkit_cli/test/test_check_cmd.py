"""``tmkit check`` through click's CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from tmkit_cli.check_cmd import check

DATA = Path(__file__).resolve().parents[2] / "tmkit_planner" / "test" / "data"


def run(*args: str):
    return CliRunner().invoke(check, [str(a) for a in args])


def test_valid_plan_exits_0_with_summary():
    r = run(DATA / "panda_unstack_c.tmp", "--scene", "panda_blocks")
    assert r.exit_code == 0, r.output
    assert "plan valid: 6 ops: 1 actions, 3 motions, 9 waypoints, 2 reparents;" in r.stdout
    assert "every motion certified collision-free between its waypoints" in r.stdout
    assert "configurations evaluated" in r.stdout and "certified clearance >= " in r.stdout


def test_the_counts_are_the_plans_with_or_without_a_start_header(tmp_path):
    from tmkit_planner import planfile
    from tmkit_planner.planfile.start import with_start_header
    from tmkit_planner.scene import load_scene

    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    scene = load_scene("panda_blocks")
    headed = tmp_path / "headed.tmp"
    planfile.write_file(with_start_header(plan, scene.joint_names, scene.start_q), headed)
    r = run(headed, "--scene", "panda_blocks")
    assert r.exit_code == 0, r.output
    assert f"plan valid: {plan.summary()}, after a start header;" in r.stdout
    d = json.loads(run(headed, "--scene", "panda_blocks", "--json").stdout)
    assert (d["ops"], d["motions"], d["start_header"]) == (6, 3, True)


def test_collision_exits_1_naming_op_waypoint_and_pair():
    r = run(DATA / "panda_carry_into_table.tmp", "--scene", "panda_blocks")
    assert r.exit_code == 1
    assert "op 2, waypoint 2" in r.stdout
    assert "collision table <-> block_c" in r.stdout


def test_limit_violation_and_json():
    r = run(DATA / "panda_joint_limit.tmp", "--scene", "panda_blocks", "--json")
    assert r.exit_code == 1
    d = json.loads(r.stdout)
    assert d["ok"] is False and d["op_index"] == 0 and d["waypoint_index"] == 0
    assert d["violations"][0].startswith("panda_joint4 above upper limit -0.0698")
    assert d["states_checked"] >= 1 and d["scene"] == "panda_blocks"


def test_json_of_a_valid_plan():
    r = run(DATA / "panda_unstack_c.tmp", "-s", "panda_blocks", "--json", "--resolution", "0.05")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["ok"] is True and d["op_index"] is None and d["violations"] == []
    assert d["motions"] == 3 and d["resolution"] == 0.05 and d["min_distance"] > 0
    assert d["certified"] is True and set(d["clearance_at"]) == {"op", "segment", "fraction"}
    # certified, the resolution (the sampled fallback's) does not change the proof
    fine = json.loads(run(DATA / "panda_unstack_c.tmp", "-s", "panda_blocks", "--json").stdout)
    assert fine["states_checked"] == d["states_checked"] and fine["min_distance"] == d["min_distance"]


def test_start_file(tmp_path):
    plan = DATA / "panda_q0.tmp"
    # the q0 file itself as a plan: valid from itself, a jump from another start
    assert run(plan, "--scene", "panda_blocks", "--start", plan).exit_code == 0
    other = tmp_path / "other_q0.tmp"
    other.write_text("m panda_joint1\np 0.0\n")
    r = run(plan, "--scene", "panda_blocks", "--start", other)
    assert r.exit_code == 1 and "jump: panda_joint1" in r.stdout


def test_start_header_is_the_start_when_none_is_given(tmp_path):
    from tmkit_planner import planfile
    from tmkit_planner.planfile.start import start_header, with_start_header

    q0 = planfile.parse_file(DATA / "panda_q0.tmp")
    body = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    # the body starts at the scene's start, so it jumps when it starts at q0's configuration
    assert run(DATA / "panda_unstack_c.tmp", "--scene", "panda_blocks").exit_code == 0
    assert run(DATA / "panda_unstack_c.tmp", "--scene", "panda_blocks", "--start", DATA / "panda_q0.tmp").exit_code == 1
    # a leading one-waypoint motion is the plan's own start: a plan beginning at q0 ...
    mp = q0[0]
    headed = with_start_header(body, mp.variables, mp.waypoints[0])
    assert start_header(headed) == start_header(q0)
    path = tmp_path / "headed.tmp"
    planfile.write_file(headed, path)
    r = run(path, "--scene", "panda_blocks")
    assert r.exit_code == 1 and "jump" in r.stdout  # ... starts from q0, and the body's first motion jumps
    # the same body under a header at the scene's start is valid with no --start
    from tmkit_planner.scene import load_scene

    sc = load_scene("panda_blocks")
    good = tmp_path / "good.tmp"
    planfile.write_file(with_start_header(body, sc.joint_names, sc.start_q), good)
    assert run(good, "--scene", "panda_blocks").exit_code == 0


def test_plan_parse_error_exits_1_with_location(tmp_path):
    bad = tmp_path / "bad.tmp"
    bad.write_text("m panda_joint1\np 0 1\n")
    r = run(bad, "--scene", "panda_blocks")
    assert r.exit_code == 1
    assert r.stderr.startswith(f"{bad}:2:1: error: ")
    r = run(tmp_path / "missing.tmp", "--scene", "panda_blocks")
    assert r.exit_code == 1 and "missing.tmp: error:" in r.stderr


def test_bad_start_file_exits_1(tmp_path):
    start = tmp_path / "q0.tmp"
    start.write_text("m elbow\np 0\n")
    r = run(DATA / "panda_unstack_c.tmp", "--scene", "panda_blocks", "--start", start)
    assert r.exit_code == 1 and "elbow" in r.stderr


def test_scene_error_exits_2(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text("robot: {urdf: example-robot-data:panda}\nfrobs: 1\n")
    r = run(DATA / "panda_unstack_c.tmp", "--scene", scene)
    assert r.exit_code == 2
    assert f"{scene}: frobs: unknown key" in r.stderr
    r = run(DATA / "panda_unstack_c.tmp", "--scene", "no_such_scene")
    assert r.exit_code == 2 and "no bundled scene" in r.stderr


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_bad_resolution_is_a_usage_error(value):
    r = run(DATA / "panda_unstack_c.tmp", "--scene", "panda_blocks", "--resolution", value)
    assert r.exit_code == 2 and "resolution" in r.stderr.lower()
