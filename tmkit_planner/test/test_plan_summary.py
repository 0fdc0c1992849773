"""``Plan.summary()``: the one definition of a plan's counts (a start header is not counted)."""

from __future__ import annotations

import numpy as np

from tmkit_planner import planfile as pf
from tmkit_planner.planfile.start import with_start_header

BODY = """a PICK-UP block_a
m j1 j2
p 0 0
p 1 1
p 2 0
r block_a hand
a PUT block_a
m j2
p 0
p 1
"""


def test_a_start_header_is_not_counted():
    plain = pf.parse_string(BODY)
    headed = with_start_header(plain, ["j1", "j2", "j3"], [0.0, 0.0, 0.5])
    s, h = plain.summary(), headed.summary()
    assert s == pf.PlanSummary(ops=5, actions=2, motion_plans=2, waypoints=5, reparents=1, start_header=False)
    assert (h.ops, h.actions, h.motion_plans, h.waypoints, h.reparents) == (5, 2, 2, 5, 1) and h.start_header
    assert str(s) == "5 ops: 2 actions, 2 motions, 5 waypoints, 1 reparents"
    assert str(h) == "5 ops: 2 actions, 2 motions, 5 waypoints, 1 reparents, after a start header"
    # the same counts through the file
    assert pf.parse_string(pf.dumps(headed)).summary() == h


def test_only_a_leading_one_waypoint_motion_is_a_header():
    one = pf.MotionPlan(["j1"], np.array([[0.5]]))
    later = pf.Plan([pf.Action("GO"), one])  # a one-waypoint motion later on is a motion
    assert later.summary() == pf.PlanSummary(2, 1, 1, 1, 0, False)
    q0 = pf.Plan([one])  # TMKit's q0.tmp: nothing but its start
    assert q0.summary() == pf.PlanSummary(0, 0, 0, 0, 0, True)
    assert pf.Plan().summary() == pf.PlanSummary(0, 0, 0, 0, 0, False)
