"""``tmkit demo --sim`` end to end: planner, MuJoCo robot, executor in controller mode (through the
controller's FollowJointTrajectory action and through its topic), monitor and recorder on the
Sussman anomaly; the tower must stand in physics where the plan put it."""

from __future__ import annotations

import json
import subprocess

import pytest
from sysproc import proc_env, tmkit_cmd

from tmkit_executor.sim.compare import POSITION_TOLERANCE, TILT_TOLERANCE_DEG

pytestmark = pytest.mark.system


@pytest.mark.parametrize("interface", ["action", "topic"])
def test_the_sussman_tower_stands_in_physics_where_the_plan_put_it(tmp_path, interface):
    env = proc_env()  # this run's ROS_DOMAIN_ID
    args = ("--sim", "--json", "--no-pictures", "--controller-interface", interface, "--out-dir", tmp_path)
    p = subprocess.run(
        tmkit_cmd("demo", *args),
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    summary = json.loads(p.stdout.strip().splitlines()[-1])  # one JSON object, last
    assert p.returncode == 0, f"{summary.get('message')}\n{p.stderr[-3000:]}"
    assert summary["success"] is True
    assert summary["states_from_robot"] is True  # the sim published joint_states, not the executor
    assert summary["violations"] == 0 and summary["monitor_states"] > 0
    assert summary["objects_max_error_m"] < POSITION_TOLERANCE
    assert summary["objects_max_tilt_deg"] < TILT_TOLERANCE_DEG
    assert set(summary["objects"]) == {"block_a", "block_b", "block_c"}
    assert 0 < summary["tracking_error_max_rad"] < 0.05  # under the default path tolerance
    assert summary["controller_interface"] == interface  # as the executor says it drove the arm
    assert summary["gripper_interface"] == "trajectory"  # panda_blocks: the fingers go with the arm
