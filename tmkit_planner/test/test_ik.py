"""IK and grasp/place target poses on the bundled scenes."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from tmkit_planner.checker import Checker
from tmkit_planner.motion.ik import IKOptions, IKSolver, MotionPlanningError
from tmkit_planner.scene import load_scene
from tmkit_planner.semantics.grasps import (
    GripperSpec,
    gripper_for,
    object_top,
    place_poses,
    top_down_rotation,
    top_grasps,
)

BLOCKS = ("block_a", "block_b", "block_c")
POS_TOL = 1e-3
ROT_TOL = 1e-3


@pytest.fixture(scope="module")
def panda():
    scene = load_scene("panda_blocks")
    checker = Checker(scene)
    return scene, checker, IKSolver(scene, checker)


@pytest.fixture(scope="module")
def ur5():
    scene = load_scene("ur5_blocks")
    checker = Checker(scene)
    return scene, checker, IKSolver(scene, checker)


def pose_error(ik: IKSolver, q: np.ndarray, target: pin.SE3) -> tuple[float, float]:
    T = ik.frame_pose(q)
    return (
        float(np.linalg.norm(T.translation - target.translation)),
        float(np.linalg.norm(pin.log3(T.rotation.T @ target.rotation))),
    )


def assert_good_solution(scene, checker, ik, q, target):
    pe, re = pose_error(ik, q, target)
    assert pe <= POS_TOL and re <= ROT_TOL, (pe, re)
    assert np.all(q >= scene.lower) and np.all(q <= scene.upper)
    assert scene.limit_violations(q) == []
    sc = checker.check(q)
    assert sc.ok, sc.violations


@pytest.mark.parametrize("block", BLOCKS)
def test_pregrasp_above_each_block(panda, block):
    scene, checker, ik = panda
    q0 = scene.start_q
    grasps = top_grasps(checker, block, q0, standoff=0.1)
    sol = ik.solve([g.pregrasp for g in grasps], q0)
    target = grasps[sol.target_index].pregrasp
    assert_good_solution(scene, checker, ik, sol.q, target)
    # approach axis (tcp +z) points down, above the block's top
    T = ik.frame_pose(sol.q)
    assert T.rotation[:, 2] == pytest.approx([0, 0, -1], abs=1e-3)
    top = object_top(checker, block, q0)
    assert T.translation == pytest.approx(top.center + np.array([0.0, 0.0, 0.1]), abs=1e-3)
    # fingers untouched
    assert sol.q[7:] == pytest.approx(q0[7:])


@pytest.mark.parametrize("block", ["block_b", "block_c"])
def test_grasp_of_clear_blocks(panda, block):
    scene, checker, ik = panda
    grasps = top_grasps(checker, block, scene.start_q, depth=0.02)
    assert len(grasps) == 4  # 5 cm cube, 8 cm opening: both face pairs, both ways
    for g in grasps[:2]:
        sol = ik.solve(g.pose, scene.start_q)
        assert_good_solution(scene, checker, ik, sol.q, g.pose)


def test_grasp_of_covered_block_is_goal_invalid_naming_the_pair(panda):
    scene, checker, ik = panda
    grasps = top_grasps(checker, "block_a", scene.start_q, depth=0.02)
    with pytest.raises(MotionPlanningError) as ei:
        ik.solve([g.pose for g in grasps], scene.start_q)
    assert ei.value.reason == "goal_invalid"
    assert ei.value.pair is not None and "block_c" in ei.value.pair
    assert "block_c" in str(ei.value)


def test_unreachable_pose(panda):
    scene, _checker, ik = panda
    far = pin.SE3(top_down_rotation(0.0), np.array([2.0, 0.0, 0.5]))
    with pytest.raises(MotionPlanningError) as ei:
        ik.solve(far, scene.start_q)
    assert ei.value.reason == "unreachable_pose"
    assert "2.0000" in ei.value.message and "panda_hand_tcp" in ei.value.message


def test_seeded_and_near_the_seed(panda):
    scene, checker, ik = panda
    g = top_grasps(checker, "block_b", scene.start_q, standoff=0.1)[0]
    a = ik.solve(g.pregrasp, scene.start_q, seed=3)
    b = ik.solve(g.pregrasp, scene.start_q, seed=3)
    assert np.array_equal(a.q, b.q)
    # from a seed next to a solution, IK stays next to it
    near = a.q.copy()
    near[:7] += 0.02
    c = ik.solve(g.pregrasp, near)
    assert c.attempts == 1
    assert float(np.max(np.abs(c.q - a.q))) < 0.1


def test_random_restarts_when_the_seed_is_poor(panda):
    scene, checker, ik = panda
    g = top_grasps(checker, "block_b", scene.start_q, standoff=0.1)[0]
    bad_seed = scene.start_q.copy()
    bad_seed[:7] = scene.lower[:7] + 1e-3  # folded against every lower limit
    sol = ik.solve(g.pregrasp, bad_seed, seed=1)
    assert_good_solution(scene, checker, ik, sol.q, g.pregrasp)


def test_solve_many_distinct_sorted(panda):
    scene, checker, ik = panda
    g = top_grasps(checker, "block_b", scene.start_q, standoff=0.1)[0]
    sols = ik.solve_many(g.pregrasp, scene.start_q, count=3, seed=0)
    assert 1 <= len(sols) <= 3
    d = [float(np.linalg.norm(s.q[:7] - scene.start_q[:7])) for s in sols]
    assert d == sorted(d)


def test_ik_respects_attached_objects(panda):
    scene, checker, ik = panda
    q0 = scene.start_q
    g = top_grasps(checker, "block_c", q0, depth=0.02)[0]
    qg = ik.solve(g.pose, q0).q
    held = checker.reparent(scene.initial_state, qg, "block_c", scene.end_effector)
    # place it on block_b: every solution is checked with block_c in the hand
    poses = place_poses(checker, "block_c", "block_b", qg, held)
    sol = ik.solve(poses, qg, state=held)
    assert checker.check(sol.q, held).ok
    T = checker.frame_pose("block_c", sol.q, held)
    top_b = object_top(checker, "block_b", q0, scene.initial_state)
    assert T.translation == pytest.approx(top_b.center + np.array([0.0, 0.0, 0.025]), abs=1e-3)
    assert T.rotation[:, 2] == pytest.approx([0, 0, 1], abs=1e-3)
    # a pose that puts the held block into the table is refused, naming it
    inside = pin.SE3(poses[0].rotation, poses[0].translation - np.array([0, 0, 0.07]))
    with pytest.raises(MotionPlanningError) as ei:
        ik.solve(inside, qg, state=held)
    assert ei.value.reason == "goal_invalid"


def test_place_needs_a_held_object(panda):
    scene, checker, _ik = panda
    with pytest.raises(ValueError, match="not held"):
        place_poses(checker, "block_c", "block_b", scene.start_q, scene.initial_state)


def test_gripper_spec(panda, ur5):
    assert gripper_for(panda[0]).max_opening == pytest.approx(0.08)
    assert gripper_for(ur5[0]).max_opening is None
    scene, checker, _ = panda
    narrow = GripperSpec(max_opening=0.03)
    with pytest.raises(ValueError, match="wider"):
        top_grasps(checker, "block_b", scene.start_q, gripper=narrow)
    with pytest.raises(ValueError):
        GripperSpec(approach_axis=(0.0, 0.0, 1.0), closing_axis=(0.0, 0.0, 1.0))


def test_top_down_rotation():
    for yaw in (0.0, 0.7, -2.0):
        R = top_down_rotation(yaw)
        assert pytest.approx([0, 0, -1]) == R @ [0, 0, 1]
        assert pytest.approx([math.cos(yaw), math.sin(yaw), 0]) == R @ [0, 1, 0]
        assert np.linalg.det(R) == pytest.approx(1.0)


@pytest.mark.parametrize("block", BLOCKS)
def test_ur5_pregrasp(ur5, block):
    scene, checker, ik = ur5
    grasps = top_grasps(checker, block, scene.start_q, standoff=0.1)
    sol = ik.solve([g.pregrasp for g in grasps], scene.start_q)
    assert_good_solution(scene, checker, ik, sol.q, grasps[sol.target_index].pregrasp)


def test_options_validated():
    with pytest.raises(ValueError):
        IKOptions(position_tolerance=0)
    with pytest.raises(ValueError):
        IKOptions(attempts=0)
