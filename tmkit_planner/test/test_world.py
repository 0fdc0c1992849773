"""The world model (ROS-free) and its message adapter."""

import math
from dataclasses import replace

import numpy as np
import pytest

from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldError, WorldModel, WorldState
from tmkit_planner.service import PlanningService, TaskRequest


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


def test_initial_world_is_the_scene_file_start(scene):
    w = WorldState.initial(scene)
    assert w.version == 1 and w.scene == "panda_blocks" and not w.held
    q, st = w.check(scene)
    assert np.array_equal(q, scene.start_q) and st == scene.initial_state


def test_every_change_gets_the_next_version_and_no_change_keeps_it(scene):
    m = WorldModel.start(scene)
    same = m.update(scene, scene.start_q, scene.initial_state)
    assert same.version == 1
    q = scene.start_q.copy()
    q[0] = 0.3
    assert m.update(scene, q, scene.initial_state).version == 2
    # grasp block_c: it now hangs from the hand, taken from block_a
    chk = Checker(scene)
    w = m.apply_reparent(scene, chk, "block_c", scene.end_effector)
    assert w.version == 3 and w.parent("block_c") == scene.end_effector
    assert w.held == (("block_c", "block_a"),)
    q3, st3 = w.check(scene)
    assert st3.held_from("block_c") == "block_a" and q3[0] == 0.3


def test_dict_and_message_round_trips_are_lossless(scene):
    from tmkit_ros.worldmsg import msg_to_world, world_to_msg

    chk = Checker(scene)
    m = WorldModel.start(scene)
    w = m.apply_reparent(scene, chk, "block_c", scene.end_effector, stamp_ns=1_500_000_007)
    assert WorldState.from_dict(w.to_dict()) == w
    back = msg_to_world(world_to_msg(w))
    assert back == w and back.stamp_ns == 1_500_000_007


@pytest.mark.parametrize(
    "change,fragment",
    [
        (
            lambda w: replace(w, joint_names=(*w.joint_names[:-1], "elbow")),
            "joints not in the robot of scene panda_blocks: elbow",
        ),
        (
            lambda w: replace(w, frames=w.frames[:-1], parents=w.parents[:-1], poses=w.poses[:-1]),
            "frames missing from the world: block_c",
        ),
        (
            lambda w: replace(w, parents=(*w.parents[:2], "nowhere", *w.parents[3:])),
            "frame 'block_a' has unknown parent 'nowhere'",
        ),
        (
            lambda w: replace(w, parents=(*w.parents[:2], "block_c", *w.parents[3:])),
            "cycle: block_a -> block_c -> block_a",
        ),
        (lambda w: replace(w, parents=("table", *w.parents[1:])), "frame 'floor' is not moveable"),
        (lambda w: replace(w, poses=(*w.poses[:2], (0, 0, 0, 0, 0, 0, 0), *w.poses[3:])), "quaternion has norm 0"),
        (
            lambda w: replace(w, held=(("block_a", "table"),)),
            "'block_a' is listed as held but does not hang from the robot",
        ),
    ],
)
def test_a_world_that_does_not_fit_the_scene_is_named(scene, change, fragment):
    bad = change(WorldState.initial(scene))
    with pytest.raises(WorldError) as e:
        bad.check(scene)
    assert fragment in str(e.value)


def test_misaligned_world_is_refused():
    with pytest.raises(WorldError, match="2 joint names but 1 positions"):
        WorldState(1, "s", ("a", "b"), (0.0,), (), (), ())


@pytest.mark.slow
def test_the_planner_plans_from_a_given_world_and_derives_the_symbolic_state(scene):
    """From the world after Sussman (a on b on c), 'c on b' needs the tower taken apart first."""
    svc = PlanningService()
    tower = WorldState.initial(scene)
    # place the blocks as Sussman leaves them: c on the table at a's old place, b on c, a on b
    first = svc.plan(
        TaskRequest(goal="(and (on block_a block_b) (on block_b block_c))", timeout=60.0, seed=1, deterministic=True)
    )
    assert first.success and first.world_version == 0
    from tmkit_planner.checker import Checker as _C

    chk = _C(scene)
    q, st = scene.start_q.copy(), scene.initial_state
    for op in first.result.plan.ops:
        if hasattr(op, "waypoints"):
            q = scene.q_from_dict(dict(zip(op.variables, op.waypoints[-1], strict=True)), base=q)
        elif hasattr(op, "new_parent"):
            st = chk.reparent(st, q, op.frame, op.new_parent)
    after = WorldState.of(scene, q, st, version=7)
    assert {f: after.parent(f) for f in ("block_a", "block_b")} == {"block_a": "block_b", "block_b": "block_c"}
    ans = svc.plan(TaskRequest(goal="(on block_c block_b)", timeout=60.0, seed=1, world=after, deterministic=True))
    assert ans.success, ans.message
    assert ans.world_version == 7
    actions = [op.text for op in ans.result.plan.ops if hasattr(op, "text")]
    assert actions[0] == "UNSTACK block_a block_b"
    # the plan starts at the world's configuration, not the scene file's
    assert ans.result.start_q is not None and np.allclose(ans.result.start_q, q)
    assert tower.version == 1


def test_a_world_of_another_scene_is_refused(scene):
    svc = PlanningService()
    w = replace(WorldState.initial(scene), scene="ur5_blocks")
    ans = svc.plan(TaskRequest(goal="(holding block_a)", world=w))
    assert not ans.success and ans.status == "invalid_request"
    assert "a world of scene 'ur5_blocks'" in ans.message


def test_a_world_round_trip_gives_back_the_exact_scene_state(scene):
    """The planner must see the executor's scene graph bit for bit (contacts are checked to the last ulp)."""
    from tmkit_ros.worldmsg import msg_to_world, world_to_msg

    chk = Checker(scene)
    q = scene.start_q.copy()
    q[0], q[5] = 0.4123456789, 1.234567
    st = chk.reparent(scene.initial_state, q, "block_c", scene.end_effector)
    q[0] = -0.3
    st = chk.reparent(st, q, "block_c", "table")
    # a unit quaternion that dividing by its computed norm would change in the last digit
    z, w = 0.14943813247359924, 0.9887710779360422
    n = math.sqrt(z * z + w * w)
    assert (z / n, w / n) != (z, w)
    st = st.with_parent("block_b", "table", (0.1, 0.2, 0.125, 0.0, 0.0, z, w))
    back = msg_to_world(world_to_msg(WorldState.of(scene, q, st))).scene_state(scene)
    assert back == st
