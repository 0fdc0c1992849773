"""Plan files this project writes begin with a start header (TMKit's form): the planning
service's plan_file text, and ``tmkit plan``'s output; the ops after it are the plan."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from tmkit_planner import planfile
from tmkit_planner.checker import check_plan
from tmkit_planner.planfile import Plan
from tmkit_planner.planfile.start import start_header
from tmkit_planner.scene import load_scene
from tmkit_planner.service import PlanningService, TaskRequest
from tmkit_planner.tamp import TampOptions


@pytest.fixture(scope="module")
def service():
    return PlanningService(seed=0, options=TampOptions(deterministic=True))


def test_the_service_plan_file_is_the_start_header_then_the_plan(service):
    scene = load_scene("panda_blocks")
    ans = service.plan(TaskRequest(goal="(holding block_c)", seed=0))
    assert ans.success, ans.message
    parsed = planfile.parse_string(ans.plan_file)
    assert start_header(parsed) == dict(zip(scene.joint_names, scene.start_q.tolist(), strict=True))
    # a plan file holds paths (no times): the same ops, the same waypoints, after the header
    assert parsed == ans.file_plan.geometry()
    assert Plan(list(parsed.ops)[1:]) == ans.result.plan.geometry()
    assert start_header(ans.result.plan) is None  # the message form carries the ops alone
    assert check_plan(scene, parsed).ok


def test_the_header_is_the_requested_start(service):
    scene = load_scene("panda_blocks")
    ans = service.plan(TaskRequest(goal="(holding block_c)", seed=0, start={"panda_joint1": 0.3}))
    assert ans.success, ans.message
    header = start_header(planfile.parse_string(ans.plan_file))
    want = scene.start_q.copy()
    want[scene.joint_names.index("panda_joint1")] = 0.3
    assert header == dict(zip(scene.joint_names, want.tolist(), strict=True))


@pytest.mark.system  # runs the tmkit command as a process
def test_tmkit_plan_writes_a_start_header(tmp_path):
    out = tmp_path / "p.tmp"
    r = subprocess.run(
        [
            shutil.which("tmkit"),
            "plan",
            "--scene",
            "panda_blocks",
            "--goal",
            "(holding block_c)",
            "--seed",
            "0",
            "--deterministic",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    plan = planfile.parse_file(out)
    scene = load_scene("panda_blocks")
    header = start_header(plan)
    assert header is not None and list(header) == list(scene.joint_names)
    assert np.array_equal(np.array(list(header.values())), scene.start_q)
    assert [a.text for a in plan.actions] == ["UNSTACK block_c block_a"]
    # every consumer starts from it: the checker accepts the file as written
    r = subprocess.run(
        [shutil.which("tmkit"), "check", str(out), "--scene", "panda_blocks"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
