"""``tmkit demo --sim`` end to end: planner, MuJoCo robot, executor in controller mode, monitor and
recorder on the Sussman anomaly; the tower must stand in physics where the plan put it."""

from __future__ import annotations

import json
import subprocess

import pytest
from sysproc import proc_env, tmkit_cmd

from tmkit_executor.sim.compare import POSITION_TOLERANCE, TILT_TOLERANCE_DEG

pytestmark = pytest.mark.system


def test_the_sussman_tower_stands_in_physics_where_the_plan_put_it(tmp_path):
    env = proc_env()  # this run's ROS_DOMAIN_ID
    p = subprocess.run(
        tmkit_cmd("demo", "--sim", "--json", "--no-pictures", "--out-dir", tmp_path / "demo"),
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
