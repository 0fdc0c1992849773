"""Continuous joints over DDS: a Kinova Jaco 2 motion across +pi and past a whole turn is
streamed by ``tmkit replay`` as unbounded angles in ``sensor_msgs/JointState``, recorded,
read back from the bag, rebuilt by ``bag2plan`` and checked again."""

import math
import shutil
import subprocess

import numpy as np
import pytest

from tmkit_executor.bag.execution import read_execution
from tmkit_planner import planfile
from tmkit_planner.planfile.start import with_start_header
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system  # every test here runs the tmkit command as a process

ARM = [f"j2s6s200_joint_{i}" for i in range(1, 7)]


def test_unbounded_angles_stream_record_and_come_back(tmp_path):
    tmkit = shutil.which("tmkit")
    scene = load_scene("kinova_blocks")
    a = scene.start_q.tolist()
    b = list(a)
    b[0] = a[0] + 2 * math.pi + 0.3  # joint 1: more than a whole turn
    b[5] = math.pi + 0.25  # joint 6: across +pi
    plan = with_start_header(planfile.Plan([planfile.MotionPlan(tuple(ARM), [a, b])]), ARM, a)
    path = tmp_path / "turn.tmp"
    planfile.write_file(plan, path)
    bag = tmp_path / "bag"
    r = subprocess.run(
        [tmkit, "replay", str(path), "--scene", "kinova_blocks", "--rate", "100", "--record", str(bag)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    ex = read_execution(bag)
    assert ex.samples is not None and ex.samples.names == tuple(ARM)
    Q = ex.samples.positions
    assert Q.shape[0] > 10
    # what went over DDS is the angle, unbounded and without jumps of a turn
    assert Q[-1, 0] == pytest.approx(b[0], abs=1e-9) and Q[-1, 5] == pytest.approx(b[5], abs=1e-9)
    assert float(np.max(np.abs(np.diff(Q, axis=0)))) < 0.5
    back = tmp_path / "back.tmp"
    r = subprocess.run([tmkit, "bag2plan", str(bag), "-o", str(back)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    rebuilt = planfile.parse_file(back)
    last = rebuilt.motion_plans[-1]
    assert last.column("j2s6s200_joint_1")[-1] == pytest.approx(b[0], abs=1e-6)
    r = subprocess.run([tmkit, "check", "-s", "kinova_blocks", str(back)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
