"""Every reparent is judged by geometry in the one walker: a grasp only where the object is
in the hand, a release only where it ends supported (real scene, Pinocchio and coal)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tmkit_planner import planfile
from tmkit_planner.checker import Checker, check_plan_with
from tmkit_planner.checker.walk import WalkError, walk
from tmkit_planner.planfile import MotionPlan, Plan, Reparent
from tmkit_planner.scene import load_scene

SUSSMAN = Path(__file__).resolve().parents[2] / "tmkit_executor" / "test" / "data" / "sussman_planned.tmp"
#: `tmkit plan --scene panda_blocks --goal "(and (on block_a block_b) (on block_b block_c))" --deterministic`:
#: the fingers close on each block before its grasp and open after its release
FINGERS = Path(__file__).resolve().parent / "data" / "sussman_fingers.tmp"


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def sussman():
    return planfile.parse_file(SUSSMAN)


def _distance(message: str) -> float:
    return float(re.search(r"(?: is| ends) (\d+\.\d+) m", message).group(1))


def test_a_grasp_from_afar_is_refused_naming_the_op_the_frame_and_the_distance(scene):
    rep = check_plan_with(Checker(scene), Plan([Reparent("block_a", "panda_hand_tcp")]))
    assert not rep.ok and rep.op_index == 0
    (msg,) = rep.violations
    assert msg.startswith("grasp of block_a by panda_hand_tcp from afar: block_a is ")
    assert "panda_leftfinger" in msg and "contact_tolerance 0.001 m" in msg
    assert 0.25 < _distance(msg) < 0.35  # the hand at the ready pose, about 30 cm from the block


def test_the_planned_plans_pass_every_judgement(scene, sussman):
    # the fingers open: every grasp is the tool point inside the block (a kinematic grasp)
    rep = check_plan_with(Checker(scene), sussman)
    assert rep.ok, rep.summary()
    assert len(sussman.reparents) == 6
    # the fingers closed on each block: every grasp is contact
    rep = check_plan_with(Checker(scene), planfile.parse_file(FINGERS))
    assert rep.ok, rep.summary()


def test_a_release_in_mid_air_is_refused_and_a_release_on_the_table_passes(scene, sussman):
    ops = sussman.ops
    grasp = next(i for i, op in enumerate(ops) if isinstance(op, Reparent) and op.new_parent == "panda_hand_tcp")
    carry = next(i for i in range(grasp + 1, len(ops)) if isinstance(ops[i], MotionPlan))
    release = carry + 1
    assert ops[release] == Reparent("block_c", "table")
    # let go of block_c half-way through the motion that carries it to the table: in the air
    half = MotionPlan(ops[carry].variables, ops[carry].waypoints[:2])
    mid_air = Plan([*ops[:carry], half, ops[release]])
    rep = check_plan_with(Checker(scene), mid_air)
    assert not rep.ok and rep.op_index == release
    (msg,) = rep.violations
    assert msg.startswith("release of block_c onto table in mid-air: it ends ")
    assert "from the nearest support" in msg and _distance(msg) > 0.05
    # the plan's own release, at the end of that motion, passes
    assert check_plan_with(Checker(scene), Plan(ops[: release + 1])).ok


def test_the_walker_raises_the_judgement_as_a_walk_error_of_the_op(scene):
    with pytest.raises(WalkError) as e:
        list(walk(scene, Plan([Reparent("block_b", "panda_hand_tcp")])))
    assert e.value.op_index == 0 and "grasp of block_b" in str(e.value)
    # frames without geometry are not judged; walking without the judge walks anything
    assert len(list(walk(scene, Plan([Reparent("block_b", "panda_hand_tcp")]), judge=False))) == 1
