"""System test: a plan file crosses DDS as a TaskMotionPlan between two processes, losslessly."""

import numpy as np
import pytest
from sysproc import expect_line

from tmkit_planner import planfile as pf

pytestmark = pytest.mark.system


def test_plan_file_round_trips_through_dds(tmp_path, spawn):
    rng = np.random.default_rng(7)
    names = tuple(f"panda_joint{i}" for i in range(1, 8))
    plan = pf.Plan(
        [
            pf.Action("UNSTACK block_c block_a"),
            pf.MotionPlan(names, rng.uniform(-2.8, 2.8, size=(250, 7))),
            pf.Reparent("block_c", "panda_hand_tcp"),
            pf.Action("NOOP"),
            pf.MotionPlan(names[:3], np.array([[0.1, -1 / 3, 1e-300]])),
            pf.Reparent("block_c", "table"),
        ]
    )
    src = tmp_path / "sent.tmp"
    dst = tmp_path / "received.tmp"
    pf.write_file(plan, src)
    topic = "/tmkit_test/plan"
    sub = spawn("plan_subscriber", dst, topic)
    expect_line(sub, "ready")
    pub = spawn("plan_publisher", src, topic)
    sub_rc = sub.wait(timeout=60)
    pub_rc = pub.wait(timeout=60)
    assert sub_rc == 0, sub.stderr.read()
    assert pub_rc == 0, pub.stderr.read()
    assert dst.read_bytes() == src.read_bytes()
