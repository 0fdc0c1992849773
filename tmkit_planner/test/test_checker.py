"""The checker: single states, grasp/contact allowances, reparents, motions and plans."""

from __future__ import annotations

import importlib.util
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tmkit_planner.checker import Checker, check_plan, check_plan_with, start_configuration
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent, parse_file
from tmkit_planner.scene import ConfigurationError, ReparentError, load_scene

DATA = Path(__file__).resolve().parent / "data"
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))

_spec = importlib.util.spec_from_file_location("make_plans", DATA / "make_plans.py")
make_plans = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(make_plans)


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def ur5():
    return load_scene("ur5_blocks")


@pytest.fixture()
def checker(panda):
    return Checker(panda)


@pytest.fixture(scope="module")
def at(panda):
    """IK configurations (TCP positions, hand pointing down) used by several tests."""
    q0 = panda.start_q
    targets = {
        "grasp_c": [0.5, 0.15, 0.275],
        "lift_c": [0.5, 0.15, 0.42],
        "into_table": [0.5, 0.0, 0.21],  # held block 15 mm into the table
        "touch_table": [0.5, 0.0, 0.2245],  # held block 0.5 mm into the table (within 1 mm)
        "press_table": [0.5, 0.0, 0.222],  # held block 3 mm into the table
    }
    return {k: make_plans.ik(panda, t, q0) for k, t in targets.items()}


def tcp(checker, q, state=None):
    return checker.frame_pose("panda_hand_tcp", q, state)


def grasp_c(checker, at):
    return checker.reparent(checker.scene.initial_state, at["grasp_c"], "block_c", "panda_hand_tcp")


# ------------------------------------------------------------------ single states


@pytest.mark.parametrize("name", ["panda_blocks", "ur5_blocks"])
def test_bundled_start_configurations_are_collision_free(name):
    s = load_scene(name)
    c = Checker(s)
    r = c.check(s.start_q, distance=True)
    assert r.ok, r.violations
    assert c.is_valid(s.start_q)
    assert r.min_distance > 0.005 and r.closest_pair is not None


def test_known_self_collision_is_named(checker, panda):
    q = panda.start_q.copy()
    q[3], q[5] = -3.0, 0.925
    r = checker.check(q)
    assert not r.ok and not checker.is_valid(q)
    assert "collision panda_link1 <-> panda_hand" in r.violations
    assert all(v.startswith("collision panda_") for v in r.violations)


def test_known_world_collision_is_named(checker, panda):
    q = panda.start_q.copy()
    q[1] = 1.3  # lean forward into the table
    r = checker.check(q)
    assert not r.ok and not checker.is_valid(q)
    assert any("table" in v for v in r.violations), r.violations


def test_joint_limit_violation(checker, panda):
    q = panda.start_q.copy()
    q[3] = 0.1
    r = checker.check(q)
    assert r.violations == ["panda_joint4 above upper limit -0.0698 (value 0.1)"]
    assert not checker.is_valid(q)
    q[3] = -3.2  # folded that far, the hand also hits link1: limits come first, then collisions
    v = checker.check(q).violations
    assert v[0] == "panda_joint4 below lower limit -3.0718 (value -3.2)"
    assert all(x.startswith("collision ") for x in v[1:])


def test_fast_path_agrees_with_full_report(panda):
    c = Checker(panda)
    rng = np.random.default_rng(7)
    Q = panda.random_q(rng, 400)
    for q in Q:
        fast = c.is_valid(q)
        assert fast == c.check(q).ok
        # and the broad phase agrees with checking every active pair exhaustively
        exhaustive = not pin.computeCollisions(
            panda.model, panda.model.createData(), c.geometry_model, c.geometry_data, q, False
        )
        assert fast == exhaustive
    assert 0.2 < np.mean([c.is_valid(q) for q in Q]) < 1.0  # both outcomes are exercised


def test_clearance_is_smaller_near_an_obstacle(checker, at, panda):
    far = checker.clearance(panda.start_q)
    near = checker.clearance(at["grasp_c"])
    assert near.distance < far.distance
    assert 0 < near.distance < 0.03 and "block_c" in near.pair


# ------------------------------------------------------------------ reparent and held objects


def test_reparent_keeps_world_pose_and_object_moves_with_the_hand(checker, at, panda):
    q = at["grasp_c"]
    st0 = panda.initial_state
    before = checker.frame_pose("block_c", q, st0)
    st1 = checker.reparent(st0, q, "block_c", "panda_hand_tcp")
    after = checker.frame_pose("block_c", q, st1)
    assert np.allclose(before.homogeneous, after.homogeneous, atol=1e-12)
    assert st1.parent("block_c") == "panda_hand_tcp" and st1.held_from("block_c") == "block_a"
    assert st0.parent("block_c") == "block_a"
    # moving the robot carries the block: its pose relative to the TCP is constant
    q2 = at["lift_c"]
    rel1 = tcp(checker, q, st1).inverse() * checker.frame_pose("block_c", q, st1)
    rel2 = tcp(checker, q2, st1).inverse() * checker.frame_pose("block_c", q2, st1)
    assert np.allclose(rel1.homogeneous, rel2.homogeneous, atol=1e-9)
    assert checker.frame_pose("block_c", q2, st1).translation[2] > before.translation[2] + 0.1
    # ... while in the initial state it stays on block_a
    assert np.allclose(checker.frame_pose("block_c", q2, st0).homogeneous, before.homogeneous)
    # placing it back keeps the world pose too, and ends the grasp
    st2 = checker.reparent(st1, q2, "block_c", "table")
    assert np.allclose(
        checker.frame_pose("block_c", q2, st2).homogeneous,
        checker.frame_pose("block_c", q2, st1).homogeneous,
        atol=1e-12,
    )
    assert st2.held_from("block_c") is None


def test_carried_block_collides_with_the_table(checker, at, panda):
    q = at["into_table"]
    assert checker.is_valid(q, panda.initial_state)  # the empty hand stays above the table
    held = grasp_c(checker, at)
    r = checker.check(q, held)
    assert not r.ok and not checker.is_valid(q, held)
    assert r.violations == ["collision table <-> block_c"]


def test_contact_tolerance_for_setting_a_held_object_down(checker, at):
    held = grasp_c(checker, at)
    assert checker.is_valid(at["touch_table"], held)  # 0.5 mm < contact_tolerance 1 mm
    r = checker.check(at["press_table"], held)  # 3 mm
    assert r.violations == ["collision table <-> block_c"]


def test_gripper_may_touch_the_held_object_only(checker, at, panda):
    closed = at["grasp_c"].copy()
    closed[7] = closed[8] = 0.01  # fingers 2 cm apart: inside the 5 cm block
    r = checker.check(closed, panda.initial_state)
    assert not r.ok and any("finger <-> block_c" in v or "block_c <-> panda_" in v for v in r.violations), r.violations
    assert not checker.is_valid(closed, panda.initial_state)
    held = grasp_c(checker, at)
    assert checker.check(closed, held).ok and checker.is_valid(closed, held)


def test_held_object_may_leave_its_support_but_not_sink_into_it(checker, at):
    held = grasp_c(checker, at)
    assert checker.is_valid(at["grasp_c"], held)  # still touching block_a: allowed
    low = make_plans.ik(checker.scene, [0.5, 0.15, 0.265], at["grasp_c"])  # 10 mm into block_a
    r = checker.check(low, held)
    assert "collision block_a <-> block_c" in r.violations


def test_checkers_are_independent(panda, at):
    a, b = Checker(panda), Checker(panda)
    held = grasp_c(a, at)
    a.set_state(held)
    q = at["into_table"]
    assert not a.is_valid(q) and b.is_valid(q)
    assert Checker(panda).is_valid(q)  # the shared model was not changed
    assert all(g.parentJoint == 0 for g in panda.geometry_model.geometryObjects[panda.n_robot_geometries :])
    results = {}

    def work(name, state):
        c = Checker(panda, state)
        results[name] = [c.is_valid(q) for _ in range(200)]

    threads = [
        threading.Thread(target=work, args=("held", held)),
        threading.Thread(target=work, args=("free", panda.initial_state)),
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert set(results["held"]) == {False} and set(results["free"]) == {True}


def test_reparent_errors(checker, panda):
    q = panda.start_q
    st = panda.initial_state
    with pytest.raises(ReparentError, match="unknown frame 'block_x'"):
        checker.reparent(st, q, "block_x", "table")
    with pytest.raises(ReparentError, match="unknown parent frame 'shelf'"):
        checker.reparent(st, q, "block_a", "shelf")
    with pytest.raises(ReparentError, match="not moveable"):
        checker.reparent(st, q, "table", "world")
    with pytest.raises(ReparentError, match="cycle"):
        checker.reparent(st, q, "block_a", "block_c")
    with pytest.raises(ReparentError, match="robot frame"):
        checker.reparent(st, q, "panda_hand", "world")


def test_frame_pose(checker, panda):
    assert np.allclose(checker.frame_pose("world", panda.start_q).homogeneous, np.eye(4))
    np.testing.assert_allclose(checker.frame_pose("block_c", panda.start_q).translation, [0.5, 0.15, 0.275], atol=1e-12)
    np.testing.assert_allclose(
        checker.frame_pose("panda_hand_tcp", panda.start_q).translation, [0.307, 0, 0.487], atol=2e-3
    )


# ------------------------------------------------------------------ motions and plans


def test_valid_plan_with_grasp_and_place(panda):
    plan = parse_file(DATA / "panda_unstack_c.tmp")
    r = check_plan(panda, plan)
    assert r.ok, r.summary()
    assert r.motions == 3 and r.op_index is None and r.violations == []
    assert r.states_checked > 100
    assert 0 < r.min_distance < 0.05
    assert r.final_state.parent("block_c") == "table" and r.final_state.held_from("block_c") is None
    np.testing.assert_allclose(
        Checker(panda).frame_pose("block_c", r.final_q, r.final_state).translation, [0.5, 0.0, 0.2252], atol=1e-6
    )
    d = r.to_dict()
    assert {"ok", "op_index", "waypoint_index", "violations", "states_checked", "min_distance", "motions"} <= set(d)


def test_plan_carrying_block_into_table(panda):
    r = check_plan(panda, parse_file(DATA / "panda_carry_into_table.tmp"))
    assert not r.ok
    assert (r.op_index, r.waypoint_index) == (2, 2)
    assert 0 < r.parameter < 1
    assert r.violations[0].startswith("collision table <-> block_c (depth ")
    assert r.motions == 1


def test_plan_self_collision_and_limit(panda):
    r = check_plan(panda, parse_file(DATA / "panda_self_collision.tmp"))
    assert not r.ok and r.op_index == 0 and r.waypoint_index == 0 and 0 < r.parameter < 1
    assert all(v.startswith("collision panda_") for v in r.violations)
    r = check_plan(panda, parse_file(DATA / "panda_joint_limit.tmp"))
    assert not r.ok and r.op_index == 0 and r.waypoint_index == 0
    assert r.violations[0].startswith("panda_joint4 above upper limit -0.0698")
    # the first state beyond the limit is reported: parameter = where joint4 crosses -0.0698 (within one step)
    q0 = panda.start_q[3]
    crossing = (-0.0698 - q0) / (0.1 - q0)
    assert crossing <= r.parameter < crossing + 0.01 / (0.1 - q0) + 1e-9


def test_jump_between_motions(panda):
    r = check_plan(panda, parse_file(DATA / "panda_jump.tmp"))
    assert not r.ok and r.op_index == 1 and r.waypoint_index == 0 and r.parameter == 0.0
    assert r.violations[0].startswith("jump: panda_joint1")
    # a looser tolerance does not hide a real jump, a tiny offset within tolerance is fine
    m = MotionPlan(ARM, np.array([panda.start_q[:7] + 5e-7, panda.start_q[:7] + 0.05]))
    assert check_plan(panda, Plan([m])).ok
    assert not check_plan(panda, Plan([m]), jump_tolerance=1e-7).ok


def test_start_from_q0_file(panda):
    q0plan = parse_file(DATA / "panda_q0.tmp")
    q = start_configuration(panda, q0plan)
    assert q[0] == 0.3 and q[1] == panda.start_q[1]
    m = Plan([MotionPlan(("panda_joint1",), np.array([[0.3], [0.0]]))])
    assert not check_plan(panda, m).ok  # starts at 0.3, but the scene start has 0
    r = check_plan(panda, m, start=q0plan)
    assert r.ok and r.motions == 1
    assert r.final_q[0] == 0.0
    with pytest.raises(ConfigurationError, match="exactly one"):
        start_configuration(panda, parse_file(DATA / "panda_unstack_c.tmp"))
    with pytest.raises(ConfigurationError, match="wrist"):
        start_configuration(panda, {"wrist": 0.0})


def test_motions_over_some_joints_keep_the_others(panda):
    plan = Plan(
        [
            MotionPlan(("panda_joint1",), np.array([[0.0], [0.5], [-0.5]])),
            MotionPlan(("panda_finger_joint1",), np.array([[0.04], [0.0]])),  # close the hand; joint2 follows
            Action("done"),
        ]
    )
    r = check_plan(panda, plan)
    assert r.ok and r.motions == 2
    expected = panda.start_q.copy()
    expected[0], expected[7], expected[8] = -0.5, 0.0, 0.0
    np.testing.assert_allclose(r.final_q, expected)


def test_unknown_variables_are_a_violation_naming_them(panda):
    r = check_plan(panda, Plan([MotionPlan(("panda_joint1", "elbow", "wrist"), np.zeros((2, 3)))]))
    assert not r.ok and r.op_index == 0
    assert "elbow, wrist" in r.violations[0] and "panda_joint1" not in r.violations[0]


@pytest.mark.parametrize(
    "op, message",
    [
        (Reparent("block_x", "panda_hand_tcp"), "unknown frame 'block_x'"),
        (Reparent("block_c", "gripper"), "unknown parent frame 'gripper'"),
        (Reparent("table", "panda_hand_tcp"), "not moveable"),
        (Reparent("block_a", "block_c"), "cycle"),
    ],
)
def test_bad_reparent_in_plan(panda, op, message):
    plan = Plan([MotionPlan(ARM, panda.start_q[None, :7]), Action("x"), op])
    r = check_plan(panda, plan)
    assert not r.ok and r.op_index == 2 and r.waypoint_index is None
    assert message in r.violations[0]


def test_resolution_controls_the_number_of_states_of_the_sampled_fallback(panda):
    m = MotionPlan(("panda_joint1",), np.array([[0.0], [1.0]]))
    fine = check_plan(panda, Plan([m]), resolution=0.01, clearance="none", certify=False)
    coarse = check_plan(panda, Plan([m]), resolution=0.1, clearance="none", certify=False)
    assert fine.ok and coarse.ok and not fine.certified
    assert fine.states_checked == 1 + 1 + 100 and coarse.states_checked == 1 + 1 + 10
    # certified, the same free motion needs a few evaluations, whatever the resolution
    cert = check_plan(panda, Plan([m]), resolution=0.01, clearance="none")
    assert cert.ok and cert.certified and cert.states_checked < 30
    assert cert.min_distance is not None and cert.min_distance > 0


def test_violation_between_free_waypoints_is_found(panda):
    start = {"panda_joint1": -2.8, "panda_joint2": 0.6}  # leaning forward, turned to the back
    c = Checker(panda)
    q_a = panda.q_from_dict(start)
    q_b = panda.q_from_dict({"panda_joint1": 2.8}, base=q_a)
    assert c.is_valid(q_a) and c.is_valid(q_b)  # both ends free, the sweep passes the table
    r = check_plan_with(c, Plan([MotionPlan(("panda_joint1",), np.array([[-2.8], [2.8]]))]), start=start)
    assert not r.ok and (r.op_index, r.waypoint_index) == (0, 0)
    assert 0.2 < r.parameter < 0.8
    assert any("table" in v for v in r.violations)
    assert r.configuration["panda_joint2"] == 0.6


# ------------------------------------------------------------------ UR5


def test_ur5_plan_with_held_block(ur5):
    c = Checker(ur5)
    q = ur5.start_q
    assert c.is_valid(q)
    bad = q.copy()
    bad[2] = 3.5
    assert c.check(bad).violations == ["elbow_joint above upper limit 3.14159 (value 3.5)"]
    st = c.reparent(ur5.initial_state, q, "block_b", "tool0")  # a (far away) held block: moves with the tool
    before = c.frame_pose("block_b", q, st)
    q2 = q.copy()
    q2[0] = 0.5
    assert not np.allclose(c.frame_pose("block_b", q2, st).translation, before.translation)
    plan = Plan(
        [
            MotionPlan(("shoulder_pan_joint",), np.array([[0.0], [0.3]])),
            MotionPlan(("wrist_3_joint",), np.array([[0.0], [1.0]])),
        ]
    )
    r = check_plan_with(Checker(ur5), plan)
    assert r.ok and r.motions == 2 and r.final_q[0] == 0.3 and r.final_q[5] == 1.0
    down = Plan(
        [MotionPlan(("shoulder_lift_joint",), np.array([[q[1]], [0.0]]))]
    )  # swing the arm down to the floor/table
    r = check_plan_with(Checker(ur5), down)
    assert not r.ok and any(("floor" in v) or ("table" in v) or ("block" in v) for v in r.violations)


@pytest.mark.slow
def test_bench_check_reports_all_rates():
    from tmkit_planner.bench import check as bench_check

    r = bench_check.run(seed=1, n_states=200)
    for key in (
        "states_per_s",
        "full_report_states_per_s",
        "trajectory_states_per_s",
        "baseline_states_per_s",
        "ratio",
        "batch_states_per_s",
        "batch_ratio",
        "ratio_cpu",
    ):
        assert r[key] > 0, key
    assert r["n_states"] == 200 and r["trajectory_states"] >= 200
    assert 0 < r["valid_fraction"] < 1


# ------------------------------------------------------------------ check_plan walks with the one walker


def test_check_plan_ends_where_the_walker_says(panda):
    """After every prefix of a grasp-and-place plan, check_plan's final configuration and
    scene state are exactly the walker's state after that op."""
    from tmkit_planner.checker.walk import walk_list

    plan = parse_file(DATA / "panda_unstack_c.tmp")
    steps = walk_list(panda, plan)
    assert len(steps) == len(plan.ops) and any(isinstance(s.op, Reparent) for s in steps)
    for k in range(1, len(plan.ops) + 1):
        r = check_plan(panda, Plan(list(plan.ops[:k])), clearance="none")
        assert r.ok, r.summary()
        assert np.array_equal(r.final_q, steps[k - 1].q_after)
        assert r.final_state == steps[k - 1].state_after


def test_walk_errors_are_reported_as_the_underlying_error(panda):
    """A bad reparent or unknown variables: the violation is the error's own text (no op prefix),
    and the report's final state is the one before the bad op."""
    bad = Reparent("table", "panda_hand_tcp")
    with pytest.raises(ReparentError) as want:
        Checker(panda).reparent(panda.initial_state, panda.start_q, bad.frame, bad.new_parent)
    r = check_plan(panda, Plan([Action("x"), bad]))
    assert not r.ok and r.op_index == 1 and r.violations == [str(want.value)]
    assert r.final_state == panda.initial_state and np.array_equal(r.final_q, panda.start_q)
    names = ("panda_joint1", "elbow")
    with pytest.raises(ConfigurationError) as want:
        panda.variable_indices(names)
    r = check_plan(panda, Plan([Action("y"), MotionPlan(names, np.zeros((2, 2)))]))
    assert not r.ok and r.op_index == 1 and r.waypoint_index is None and r.violations == [str(want.value)]
