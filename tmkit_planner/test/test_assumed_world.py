"""A plan states the world it was made for: its header, its reading, and what differs.

Real scene (Pinocchio + coal), real plan files; the executor's side is in
tmkit_executor/test/test_execution.py and the nodes' in tests/test_plan_world.py."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from tmkit_planner import planfile
from tmkit_planner.checker import Checker, check_plan_with
from tmkit_planner.planfile import Action, Plan, PlanFileError, Reparent
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.assumed import (
    assumed_world,
    header_text,
    read_header,
    touched_frames,
    world_mismatches,
)
from tmkit_planner.scene.spec import xyzquat_to_pose

SUSSMAN = Path(__file__).resolve().parents[2] / "tmkit_executor" / "test" / "data" / "sussman_planned.tmp"


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def sussman():
    return planfile.parse_file(SUSSMAN)


def _moved(state, frame: str, dx: float):
    """``state`` with ``frame`` moved ``dx`` m along x in its parent."""
    pose = list(state.poses[state.index(frame)])
    pose[0] += dx
    return state.with_parent(frame, state.parent(frame), xyzquat_to_pose(pose))


def test_a_plan_touches_the_frames_it_reparents_their_new_parents_and_the_parents_above(scene):
    plan = Plan([Action("PUT c on table"), Reparent("block_c", "table")])
    # block_c hangs from block_a on the table on the floor; the table is the new parent
    assert touched_frames(scene, plan, scene.initial_state) == ["floor", "table", "block_a", "block_c"]
    assert touched_frames(scene, Plan([Action("noop")]), scene.initial_state) == []


def test_the_header_round_trips_through_a_plan_file_and_tmkit_still_reads_the_plan(scene, sussman):
    w = assumed_world(scene, sussman, scene.initial_state, 7)
    assert set(w.frames) == {"floor", "table", "block_a", "block_b", "block_c"}
    assert w.version == 7 and w.scene == "panda_blocks" and not w.joint_names
    text = planfile.dumps(sussman, header="a plan\n" + header_text(w))
    assert text.startswith("# a plan\n# tmkit-world 7 panda_blocks\n# tmkit-frame floor world 0 0 -0.01 0 0 0 1\n")
    back = read_header(text)
    assert back is not None
    assert (back.version, back.scene, back.frames, back.parents) == (w.version, w.scene, w.frames, w.parents)
    assert back.poses == w.poses  # shortest round-trip numbers: bit-exact
    # the header is comments: the plan parses as before (TMKit's reader skips them too)
    assert planfile.parse_string(text).ops == sussman.ops


@pytest.mark.parametrize(
    "text",
    [
        "a move\n",  # no comments at all
        "# a TMKit plan\n# written by tmsmt\na move\n",  # comments that state no world
        "a move\n# tmkit-world 3 panda_blocks\n",  # only the leading comment block counts
    ],
)
def test_a_plan_that_states_no_world_has_none(text):
    assert read_header(text) is None


@pytest.mark.parametrize(
    ("text", "line", "what"),
    [
        ("# tmkit-world\n", 1, "needs a world version"),
        ("# tmkit-world -3 s\n", 1, "needs a world version"),
        ("# tmkit-frame block_a table 0 0 0 0 0 0 1\n", 1, "before the 'tmkit-world' line"),
        ("# tmkit-world 1 s\n# tmkit-world 2 s\n", 2, "a second 'tmkit-world' line"),
        ("# tmkit-world 1 s\n\n# tmkit-frame block_a table 0 0 0\n", 3, "got 5 fields"),
        ("# tmkit-world 1 s\n# tmkit-frame block_a table 0 0 x 0 0 0 1\n", 2, "7 numbers"),
        ("# tmkit-world 1 s\n# tmkit-frame block_a table 0 0 nan 0 0 0 1\n", 2, "finite"),
        ("# tmkit-world 1 s\n# tmkit-frame block_a table 0 0 0 0 0 0 2\n", 2, "norm 2"),
        ("# tmkit-world 1 s\n# tmkit-frame a t 0 0 0 0 0 0 1\n# tmkit-frame a t 0 0 0 0 0 0 1\n", 3, "twice"),
    ],
)
def test_a_malformed_header_is_a_located_error(text, line, what):
    with pytest.raises(PlanFileError) as e:
        read_header(text + "a move\n", filename="plan.tmp")
    assert (e.value.filename, e.value.line) == ("plan.tmp", line)
    assert what in e.value.message


def test_the_15_cm_off_world_is_named_frame_by_frame(scene, sussman):
    w = assumed_world(scene, sussman, scene.initial_state, 1)
    assert world_mismatches(w, scene, scene.initial_state) == []
    held = _moved(_moved(scene.initial_state, "block_a", 0.15), "block_c", 0.15)
    off = world_mismatches(w, scene, held)
    assert len(off) == 2
    assert off[0].startswith("frame block_a on table: the plan assumes it at (-0.0500, 0.1500, 0.1250)")
    assert "150.0 mm away (tolerance 1 mm)" in off[0]
    assert off[1].startswith("frame block_c on block_a")
    # within the tolerance: the same world
    assert world_mismatches(w, scene, _moved(scene.initial_state, "block_a", 0.0009)) == []
    assert len(world_mismatches(w, scene, _moved(scene.initial_state, "block_a", 0.0011))) == 1


def test_another_parent_a_turn_and_a_missing_frame_are_named(scene, sussman):
    w = assumed_world(scene, sussman, scene.initial_state, 1)
    on_table = Checker(scene).reparent(scene.initial_state, scene.start_q, "block_c", "table")
    (msg,) = world_mismatches(w, scene, on_table)
    assert msg == "frame block_c: the plan assumes it on block_a, the world has it on table"
    i = scene.initial_state.index("block_b")
    turned = list(scene.initial_state.poses[i])
    turned[5], turned[6] = math.sin(0.05 / 2), math.cos(0.05 / 2)  # 0.05 rad about z
    st = scene.initial_state.with_parent("block_b", "table", xyzquat_to_pose(turned))
    (msg,) = world_mismatches(w, scene, st)
    assert "frame block_b on table" in msg and "turned 0.050 rad (tolerance 0.01 rad)" in msg
    ghost = replace(w, frames=(*w.frames, "block_z"), parents=(*w.parents, "table"), poses=(*w.poses, w.poses[0]))
    assert world_mismatches(ghost, scene, scene.initial_state)[-1].startswith(
        "frame block_z: the plan assumes it (on table) but scene panda_blocks has no such frame"
    )


def test_tmkit_check_holds_a_plan_to_its_world(scene, sussman):
    w = assumed_world(scene, sussman, scene.initial_state, 1)
    ck = Checker(scene)
    assert check_plan_with(ck, sussman, world=w).ok
    rep = check_plan_with(ck, sussman, world=w, state=_moved(scene.initial_state, "block_a", 0.15))
    assert not rep.ok and rep.op_index is None
    assert rep.violations[0].startswith("the plan was made for another world (world version 1): frame block_a on table")
