"""Requests cannot reach the file system or exhaust the planner (issue 14, items 2 and 3)."""

from __future__ import annotations

import os
from importlib import resources

import numpy as np
import pytest

from tmkit_planner import planfile as pf
from tmkit_planner import scene as sc
from tmkit_planner.service import PlanningService, TaskRequest
from tmkit_planner.service.guard import RequestGuard, RequestLimits, RequestRefused, nesting_depth, nul_refusal

PANDA = (resources.files("tmkit_planner") / "scenes" / "panda_blocks.yaml").read_text()


@pytest.fixture(scope="module")
def service():
    return PlanningService()


def plan_msg(service, **kw) -> str:
    ans = service.plan(TaskRequest(**{"goal": "(on block_a block_b)", **kw}))
    assert not ans.success
    return ans.message


# ------------------------------------------------------------------ files


@pytest.mark.parametrize("field", ["domain", "scene"])
def test_a_file_outside_the_roots_gets_one_answer_whether_or_not_it_exists(service, tmp_path, field):
    there = tmp_path / "there.pddl"
    there.write_text("SECRETCONTENT:x:0:0\n")
    a = plan_msg(service, **{field: str(there)})
    b = plan_msg(service, **{field: str(tmp_path / "missing.pddl")})
    assert a.replace("there", "X") == b.replace("missing", "X")
    assert "outside the directories the planner may read" in a
    assert "SECRETCONTENT" not in a  # never the file's contents


def test_etc_passwd_as_a_domain_is_not_read(service):
    msg = plan_msg(service, domain="/etc/passwd")
    assert "outside the directories" in msg and "Token" not in msg


@pytest.mark.parametrize("key", ["urdf", "mesh"])
def test_files_named_inside_a_request_scene_are_checked_before_they_are_looked_at(service, tmp_path, key):
    real = tmp_path / "real.stl"
    real.write_bytes(b"solid x\nendsolid x\n")
    answers = []
    for path in (real, tmp_path / "missing.stl"):
        if key == "urdf":
            text = PANDA.replace("example-robot-data:panda", str(path))
        else:
            text = PANDA.replace("type: box, size: [2.0, 2.0, 0.02]", f"type: mesh, file: {path}", 1)
        answers.append(plan_msg(service, scene=text).replace(path.name, "X"))
    assert answers[0] == answers[1] and "outside the directories" in answers[0]


def test_symlinks_and_dotdot_do_not_lead_out_of_a_root(tmp_path):
    root = tmp_path / "root"
    root.mkdir()
    (root / "ok.yaml").write_text("x")
    os.symlink("/etc/passwd", root / "link.yaml")
    g = RequestGuard([str(root)])
    assert g.allows(root / "ok.yaml")
    assert not g.allows(root / "link.yaml")
    assert not g.allows(f"{root}/../root2/x")
    assert not g.allows(str(tmp_path / "rootx" / "a"))  # a sibling sharing the prefix
    with pytest.raises(RequestRefused, match="outside"):
        g.file("scene", root / "link.yaml")


def test_bundled_names_and_the_parameters_own_files_are_allowed(tmp_path):
    scene_file = tmp_path / "mine.yaml"
    scene_file.write_text(PANDA)
    s = PlanningService(scene=str(scene_file))
    assert s.scene(str(scene_file)).name
    assert s.scene("ur5_blocks").name == "ur5_blocks"
    other = tmp_path / "other.yaml"
    other.write_text(PANDA)
    with pytest.raises(sc.SceneError, match="outside"):
        s.scene(str(other))
    s2 = PlanningService(allowed_roots=str(tmp_path))
    assert s2.scene(str(other)).name


def test_request_scene_yaml_uses_the_duplicate_key_checking_loader(service):
    msg = plan_msg(service, scene=PANDA + "\nname: again\n")
    assert "duplicate key 'name'" in msg


def test_mesh_size_is_bounded(tmp_path, monkeypatch):
    mesh = tmp_path / "big.stl"
    mesh.write_bytes(b"x" * 2000)
    monkeypatch.setattr(sc.yamlio, "MAX_MESH_BYTES", 1000)
    text = PANDA.replace("type: box, size: [2.0, 2.0, 0.02]", f"type: mesh, file: {mesh}", 1)
    with pytest.raises(sc.SceneError, match="more than the maximum of 1000"):
        sc.parse_scene_text(text, "<t>")


def test_a_mesh_that_is_a_device_is_refused(tmp_path):
    text = PANDA.replace("type: box, size: [2.0, 2.0, 0.02]", "type: mesh, file: /dev/zero", 1)
    with pytest.raises(sc.SceneError, match="not a regular file"):
        sc.parse_scene_text(text, "<t>")


# ------------------------------------------------------------------ bounds


@pytest.mark.parametrize("timeout", [float("inf"), float("nan"), 1e18, -1.0, 601.0])
def test_planning_timeouts_are_finite_and_bounded(service, timeout):
    assert plan_msg(service, timeout=timeout).startswith("timeout: ")


def test_deep_formulas_are_refused_not_recursion_errors(service):
    msg = plan_msg(service, goal="(and " * 5000 + "(on block_a block_b)" + ")" * 5000)
    assert msg.startswith("goal: nests parentheses 5001 deep")


def test_text_sizes_are_bounded():
    g = RequestGuard(limits=RequestLimits(max_goal_chars=10))
    with pytest.raises(RequestRefused, match=r"^goal: is 11 characters long"):
        g.plan_request("", "", "(" + "x" * 9 + ")", "", {}, 0.0)


def test_nul_in_any_string_is_refused(service):
    assert plan_msg(service, goal="(on block_a\0 block_b)").startswith("goal: contains a NUL")
    assert service.check("a X\0\n").message.startswith("plan_file: contains a NUL")


@pytest.mark.parametrize("res", [3e-5, float("nan"), float("inf"), -0.5])
def test_check_resolution_has_a_minimum(service, res):
    ans = service.check("m panda_joint1\np 0\np 1\n", resolution=res)
    assert not ans.ok and ans.message.startswith("resolution: ")


def test_states_per_check_are_budgeted(service):
    w = np.zeros((3, 7))
    w[1, 0] = 2.8
    plan = pf.Plan([pf.MotionPlan(tuple(f"panda_joint{i}" for i in range(1, 8)), np.tile(w, (200, 1)))])
    ans = service.check(pf.dumps(plan), resolution=1e-3)
    assert not ans.ok and ans.message.startswith("plan_file: checking it at 0.001 rad takes more than 200000 states")


def test_speed_scale_range():
    g = RequestGuard()
    g.speed_scale(0.0)
    g.speed_scale(0.5)
    for bad in (1e-300, 2.0, float("inf"), float("nan"), -1.0):
        with pytest.raises(RequestRefused, match=r"^speed_scale: "):
            g.speed_scale(bad)


def test_nesting_depth():
    assert nesting_depth("") == 0
    assert nesting_depth("(a (b) (c (d)))") == 3
    assert nesting_depth("(a) (b) ; (c)") == 1


def test_clients_name_the_field_holding_a_nul():
    assert nul_refusal({"goal": "ok", "problem": "x\0y"}).startswith("problem contains a NUL character at offset 1")
    assert nul_refusal({"goal": "ok"}) is None
