"""The gripper's own motions (tmkit_planner.semantics.gripper): which joints are fingers, how far they
close on an object (measured with coal on the scene's geometry), and the errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.planfile import MotionPlan
from tmkit_planner.scene import load_scene
from tmkit_planner.semantics.gripper import CLOSE_CLEARANCE, GripError, gripper_of, holds
from tmkit_planner.tamp import TampOptions, plan_tamp

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def at_grasp(panda):
    """The Panda with its open hand around block_c (the end of the first motion of a TMKit-layout plan)."""
    plan = planfile.parse_string((DATA / "panda_unstack_c.tmp").read_text())
    first = next(op for op in plan.ops if isinstance(op, MotionPlan))
    return panda.q_from_group(first.waypoints[-1], base=panda.start_q)


def test_the_pandas_finger_joint_is_the_gripper_and_robots_without_fingers_have_none(panda):
    g = gripper_of(panda)
    assert g is not None
    assert g.variables == ("panda_finger_joint1",)  # panda_finger_joint2 mimics it
    assert g.links == {"panda_leftfinger", "panda_rightfinger"}
    assert g.open_q.tolist() == [0.04] and g.closed_q.tolist() == [0.0]
    assert gripper_of(load_scene("ur5_blocks")) is None


def test_the_fingers_close_to_the_objects_width_measured_on_the_geometry(panda, at_grasp):
    g = gripper_of(panda)
    ck = Checker(panda)
    st = panda.initial_state
    assert ck.distance_between(at_grasp, g.links, frozenset(["block_c"]), st) > 0.01  # open: 1.5 cm each side
    q = g.close_on(ck, at_grasp, st, "block_c")
    d = ck.distance_between(q, g.links, frozenset(["block_c"]), st)
    assert CLOSE_CLEARANCE < d < CLOSE_CLEARANCE + 1e-6  # stopped just short of the block
    assert 0.025 < q[7] < 0.0265 and q[8] == q[7]  # half the 5 cm block (the pads sit a hair outside)
    assert np.array_equal(q[:7], at_grasp[:7])  # the arm does not move
    m = g.motion(at_grasp, q)
    assert m.variables == ("panda_finger_joint1",) and m.waypoints[:, 0].tolist() == [0.04, q[7]]
    assert g.motion(q, q) is None
    assert g.opened(q)[7] == 0.04


def test_closing_on_nothing_or_on_an_object_wider_than_the_hand_is_an_error(panda, at_grasp):
    g = gripper_of(panda)
    ck = Checker(panda)
    with pytest.raises(GripError, match=r"closes on nothing: .* from block_b") as err:
        g.close_on(ck, at_grasp, panda.initial_state, "block_b")  # block_b is 30 cm away
    # the message gives the measured gap of the closed fingers and names the way out
    (gap_mm,) = re.findall(r"its fingers are ([0-9.]+) mm from block_b", str(err.value))
    closed = at_grasp.copy()
    closed[g.indices] = g.closed_q
    closed = panda.apply_mimics(closed, g.indices)
    gap = ck.distance_between(closed, g.links, frozenset(["block_b"]), panda.initial_state)
    assert float(gap_mm) == pytest.approx(gap * 1000, abs=0.05) and gap > 0.2
    assert "--kinematic-grasps" in str(err.value) and "panda_finger_joint1" in str(err.value)
    q = at_grasp.copy()
    q[7] = q[8] = 0.0235  # the fingers already inside the block
    with pytest.raises(GripError, match="touch block_c before closing"):
        g.close_on(ck, q, panda.initial_state, "block_c")


def test_holds_follows_the_chain_to_the_robot(panda, at_grasp):
    st = panda.initial_state
    assert holds(panda, st, "panda_hand_tcp") and not holds(panda, st, "table")
    assert not holds(panda, st, "block_c")
    held = Checker(panda).reparent(st, at_grasp, "block_c", "panda_hand_tcp")
    assert holds(panda, held, "block_c")


def test_without_gripper_motions_the_plan_is_tmkits_kinematic_layout(panda):
    res = plan_tamp(panda, goal="(on block_c block_b)", options=TampOptions(timeout=60, seed=1, gripper_motions=False))
    assert res.ok, res.message
    motions = [op for op in res.plan.ops if isinstance(op, MotionPlan)]
    assert motions and all(m.variables == panda.group for m in motions)
