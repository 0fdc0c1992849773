"""``tmkit scene init``: the xArm7 of example-robot-data (no scene of it is bundled) goes from
its URDF to a checked pick-up plan without a hand-written scene or robray."""

import shutil
import subprocess

import pytest
import yaml

from tmkit_planner import planfile

pytestmark = pytest.mark.system  # every test here runs the tmkit command as a process

XARM7 = "package://xarm_description/urdf/xarm7.urdf"


def run(*args, cwd=None):
    return subprocess.run([shutil.which("tmkit"), *args], capture_output=True, text=True, cwd=cwd)


def test_xarm7_from_its_urdf_to_a_checked_pick(tmp_path):
    scene = tmp_path / "xarm7.yaml"
    r = run("scene", "init", XARM7, "-o", str(scene))
    assert r.returncode == 0, r.stderr
    assert "planning group joint1, joint2, joint3, joint4, joint5, joint6, joint7" in r.stderr
    doc = yaml.safe_load(scene.read_text())
    assert doc["robot"]["urdf"] == "example-robot-data:xarm_description/urdf/xarm7.urdf"
    assert doc["robot"]["end_effector"] == "end_effector_grasp"
    assert doc["robot"]["tool_frames"][0]["parent"] == "link_eef"
    assert [f["name"] for f in doc["frames"]] == ["floor", "table", "block_a"]
    plan_file = tmp_path / "pick.tmp"
    r = run("plan", "-s", str(scene), "--goal", "(holding block_a)", "--deterministic", "-o", str(plan_file))
    assert r.returncode == 0, r.stderr
    plan = planfile.parse_file(plan_file)
    assert [a.text.split()[0] for a in plan.actions] == ["PICK-UP"]
    assert plan.ops[-1] == planfile.Reparent("block_a", "end_effector_grasp")
    r = run("check", "-s", str(scene), str(plan_file))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "plan valid" in r.stdout
    # a second init does not overwrite the scene unless told to
    r = run("scene", "init", XARM7, "-o", str(scene))
    assert r.returncode == 2 and "exists; pass --force" in r.stderr


def test_bad_urdfs_and_unknown_tips_are_clear_errors(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="a">\n  <link name="x">\n</robot>\n')
    r = run("scene", "init", str(bad))
    assert r.returncode == 2
    assert r.stderr.startswith(f"error: {bad}:3:3: not a readable URDF: mismatched tag"), r.stderr
    assert "Traceback" not in r.stderr
    r = run("scene", "init", XARM7, "--tip", "link77")
    assert r.returncode == 2
    assert "--tip: no link 'link77' in the URDF; did you mean link7?" in r.stderr
    r = run("scene", "init", str(tmp_path / "missing.urdf"))
    assert r.returncode == 2 and "URDF file not found" in r.stderr


def test_a_draft_is_written_exits_1_and_names_what_to_fill_in(tmp_path):
    scene = tmp_path / "pendulum.yaml"
    r = run("scene", "init", "package://double_pendulum_description/urdf/double_pendulum.urdf", "-o", str(scene))
    assert r.returncode == 1, r.stderr
    assert f"{scene} is a draft: 1 thing to fill in" in r.stderr
    assert "FILL IN robot.configurations: the URDF gives joint1, joint2 no range" in r.stderr
    assert "Traceback" not in r.stderr and "unexpected" not in r.stderr
    assert "# FILL IN:" in scene.read_text() and yaml.safe_load(scene.read_text())["robot"]["group"]


def test_z1_from_its_urdf_to_a_pick_with_kinematic_grasps_named_by_the_failure(tmp_path):
    scene = tmp_path / "z1.yaml"
    r = run("scene", "init", "package://z1_description/urdf/z1.urdf", "-o", str(scene))
    assert r.returncode == 0, r.stderr
    assert "planning group joint1, joint2, joint3, joint4, joint5, joint6;" in r.stderr  # not the jaw
    # its one jaw closes short of the block: the failure gives the gap and names the option
    pick = tmp_path / "pick.tmp"
    r = run("plan", "-s", str(scene), "--goal", "(holding block_a)", "--deterministic", "-o", str(pick))
    assert r.returncode != 0 and "closes on nothing" in r.stderr and "--kinematic-grasps" in r.stderr, r.stderr
    r = run(
        "plan",
        "-s",
        str(scene),
        "--goal",
        "(holding block_a)",
        "--deterministic",
        "--kinematic-grasps",
        "-o",
        str(pick),
    )
    assert r.returncode == 0, r.stderr
    r = run("check", "-s", str(scene), str(pick))
    assert r.returncode == 0 and "plan valid" in r.stdout, r.stdout + r.stderr
