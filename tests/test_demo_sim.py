"""``tmkit demo --sim`` end to end: planner, MuJoCo robot, executor in controller mode (through the
controller's FollowJointTrajectory action and through its topic), monitor and recorder on the
Sussman anomaly; the tower must stand in physics where the plan put it."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
import yaml
from sysproc import cpu_bound, proc_env, tmkit_cmd

from tmkit_executor.sim.compare import POSITION_TOLERANCE, TILT_TOLERANCE_DEG

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[1]


# the action's run beside two CPU-bound processes: on the sim's clock (use_sim_time), a sim
# slower than real time is slower for every node, not a fault
@pytest.mark.parametrize(("interface", "hogs"), [("action", 2), ("topic", 0)])
def test_the_sussman_tower_stands_in_physics_where_the_plan_put_it(tmp_path, interface, hogs):
    env = proc_env()  # this run's ROS_DOMAIN_ID
    args = ("--sim", "--json", "--no-pictures", "--controller-interface", interface, "--out-dir", tmp_path / "demo")
    with cpu_bound(hogs):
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
    # the monitor's numbers are its own (its final report), as its log says, beside the robot's stream
    mon = summary["monitor"]
    log = (tmp_path / "demo" / "monitor.log").read_text().splitlines()
    line = next(x for x in reversed(log) if x.startswith("monitor counts:"))
    logged = json.loads(line.removeprefix("monitor counts: "))
    for key in ("received", "checked", "skipped", "unchecked", "left", "lost", "uncertified_steps", "violations"):
        assert mon[key] == logged[key], key
    assert mon["max_lag_s"] == logged["max_lag_s"] and summary["streamed"] > 0
    assert mon["checked"] + mon["skipped"] + mon["unchecked"] + mon["left"] == mon["received"]
    assert mon["uncertified_steps"] <= 0.01 * mon["received"]
    assert summary["objects_max_error_m"] < POSITION_TOLERANCE
    assert summary["objects_max_tilt_deg"] < TILT_TOLERANCE_DEG
    assert set(summary["objects"]) == {"block_a", "block_b", "block_c"}
    assert 0 < summary["tracking_error_max_rad"] < 0.05  # under the default path tolerance
    assert summary["controller_interface"] == interface  # as the executor says it drove the arm
    assert summary["gripper_interface"] == "trajectory"  # panda_blocks: the fingers go with the arm
    assert summary["sim_time"] is True and 0 < summary["sim_real_time_factor"] <= 1.05


def test_a_gripper_with_its_own_controller_is_driven_through_its_action(tmp_path):
    """The scene says the gripper has its own controller (robot.gripper_controller): the plan's
    finger motions go to the sim's GripperCommand action, the arm's to FollowJointTrajectory."""
    d = yaml.safe_load((ROOT / "tmkit_planner" / "tmkit_planner" / "scenes" / "panda_blocks.yaml").read_text())
    d["robot"]["gripper_controller"] = {"action": "hand/gripper_cmd", "max_effort": 40.0}
    scene = tmp_path / "panda_blocks_hand.yaml"
    scene.write_text(yaml.safe_dump(d))
    args = ("--sim", "--json", "--no-pictures", "-s", scene, "--controller-interface", "action", "--out-dir", tmp_path)
    p = subprocess.run(tmkit_cmd("demo", *args), env=proc_env(), capture_output=True, text=True, timeout=900)
    summary = json.loads(p.stdout.strip().splitlines()[-1])
    assert p.returncode == 0, f"{summary.get('message')}\n{p.stderr[-3000:]}"
    assert summary["success"] is True and summary["violations"] == 0
    assert summary["controller_interface"] == "action"
    assert summary["gripper_interface"] == "action /hand/gripper_cmd"
    assert summary["objects_max_error_m"] < POSITION_TOLERANCE
    assert summary["objects_max_tilt_deg"] < TILT_TOLERANCE_DEG
