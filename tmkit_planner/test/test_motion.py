"""Motion planning (OMPL + checker), failures, timing and the benchmark's shape."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pytest

from tmkit_planner.checker import Checker
from tmkit_planner.motion import (
    FAILURE_REASONS,
    MotionPlanner,
    MotionPlanningError,
    UnknownPlannerError,
    available_planners,
)
from tmkit_planner.planfile import MotionPlan
from tmkit_planner.scene import load_scene
from tmkit_planner.semantics.grasps import top_down_rotation, top_grasps

RES = 0.01
#: the tool 4 cm off block_b's centre, fingers along x: one finger inside block_b
BAD_POSE = pin.SE3(top_down_rotation(0.0), np.array([0.54, -0.15, 0.24]))


@pytest.fixture(scope="module")
def panda():
    scene = load_scene("panda_blocks")
    return scene, MotionPlanner(scene, timeout=5.0)


@pytest.fixture(scope="module")
def around(panda):
    """Two configurations on either side of the block_a/block_c stack, hand low:
    the straight line between them hits block_c."""
    scene, mp = panda
    R = top_down_rotation(0.0)
    qa = mp.solve_ik(pin.SE3(R, np.array([0.5, 0.07, 0.23])), scene.start_q).q
    qb = mp.solve_ik(pin.SE3(R, np.array([0.5, 0.23, 0.23])), qa).q
    direct = mp.checker.check_path(np.stack([qa, qb]), scene.initial_state, resolution=RES)
    assert not direct.ok and any("block_c" in v for v in direct.violations)
    return qa, qb


def in_collision(scene, mp, pose):
    """A configuration placing the tool at ``pose`` regardless of collisions."""
    return mp.ik.solve(pose, scene.start_q, collision_free=False).q


def test_around_obstacle_path_is_valid(panda, around):
    scene, mp = panda
    qa, qb = around
    res = mp.plan_to_configuration(qa, qb, seed=1)
    assert res.ok, res.message
    assert not res.direct and res.planner == "RRTConnect"
    W = res.path
    assert W is not None and W.shape[1] == scene.nq and W.shape[0] >= 3
    assert np.array_equal(W[0], qa) and np.array_equal(W[-1], qb)
    # the checker accepts it at 0.01 rad, as a path and as the plan-file motion
    checker = Checker(scene)
    assert checker.check_path(W, resolution=RES).ok
    assert isinstance(res.motion, MotionPlan)
    assert res.motion.variables == scene.group
    assert checker.check_motion(res.motion, qa, resolution=RES).ok
    assert np.array_equal(res.motion.waypoints, W[:, scene.group_indices])
    st = res.stats
    assert st.checker_calls > 0 and st.recheck_states > 0 and st.motion_checks > 0
    assert res.path_length > 0
    d = res.to_dict()
    assert d["ok"] and d["stats"]["checker_calls"] == st.checker_calls


def test_same_seed_same_path(panda, around):
    scene, mp = panda
    qa, qb = around
    a = mp.plan_to_configuration(qa, qb, seed=7)
    b = mp.plan_to_configuration(qa, qb, seed=7)
    other = MotionPlanner(scene).plan_to_configuration(qa, qb, seed=7)
    assert a.ok and b.ok and other.ok
    assert np.array_equal(a.path, b.path)
    assert np.array_equal(a.path, other.path)


def test_memo_changes_no_answer(panda, around):
    """Certified search: OMPL's simplifier asks about the same edges again and again: each is
    judged once a query, the rest answered from the memo (or from the edge a line lies on):
    the path is the one certifying every edge afresh gives."""
    scene, mp = panda
    qa, qb = around
    certified = MotionPlanner(scene, mp.checker, timeout=5.0, lazy=False)
    res = certified.plan_to_configuration(qa, qb, seed=1)
    assert res.ok and not res.direct
    st = res.stats
    assert st.motion_reused > 0 and st.sampled_motions == 0 and st.recheck_failures == 0
    assert st.motion_states == st.motion_checks - st.motion_reused  # one certification per edge judged
    fresh = MotionPlanner(scene, mp.checker, timeout=5.0, lazy=False)
    fresh._edge_valid = fresh._judge_motion  # every edge certified afresh
    ref = fresh.plan_to_configuration(qa, qb, seed=1)
    assert ref.ok and ref.stats.motion_reused == 0 and ref.stats.sampled_motions == 0
    assert np.array_equal(res.path, ref.path)


def test_refused_shortcuts_fall_back_to_less_simplified(panda, around):
    """Certified search: a shortcut path the re-check refuses gives way to the path of the
    simplifier's first stage."""
    scene, mp = panda
    qa, qb = around
    certified = MotionPlanner(scene, mp.checker, timeout=5.0, lazy=False)
    judge = certified._path_ok
    calls = []

    def refuse_first(W):
        calls.append(W.shape[0])
        if len(calls) == 1:
            return False, 1, "refused"
        return judge(W)

    certified._path_ok = refuse_first
    res = certified.plan_to_configuration(qa, qb, seed=1)
    assert res.ok and not res.direct
    assert res.stats.recheck_failures == 1 and len(calls) == 2
    assert Checker(scene).check_path(res.path, resolution=RES).ok
    assert mp.certifier.path_valid(res.path, scene.initial_state).ok


def test_lazy_search_certifies_the_path_found(panda, around):
    """The default search samples its edges and certifies only the path it returns; here
    that is the path the search certifying every edge finds."""
    scene, mp = panda
    qa, qb = around
    assert mp.lazy
    res = mp.plan_to_configuration(qa, qb, seed=1)
    assert res.ok and not res.direct and res.stats.lazy_refused == 0
    assert res.stats.motion_states == 0 and res.stats.sampled_motions > 0  # no edge certified alone
    assert mp.certifier.path_valid(res.path, scene.initial_state).ok
    assert Checker(scene, prefilter=False).check_path(res.path, resolution=RES).ok
    ref = MotionPlanner(scene, mp.checker, timeout=5.0, lazy=False).plan_to_configuration(qa, qb, seed=1)
    assert np.array_equal(res.path, ref.path)


def test_refused_lazy_path_is_planned_again_certified(panda, around):
    """Seed 3: the lazy search's path passes block_c closer than its samples show and the
    re-check refuses it; here its own path does not certify either, and the search runs
    again with every edge certified, same seed: the certified search's path."""
    scene, mp = panda
    qa, qb = around
    res = mp.plan_to_configuration(qa, qb, seed=3)
    assert res.ok and not res.direct
    assert res.stats.lazy_refused == 1 and res.stats.lazy_recertified == 0
    assert mp.certifier.path_valid(res.path, scene.initial_state).ok
    ref = MotionPlanner(scene, mp.checker, timeout=5.0, lazy=False).plan_to_configuration(qa, qb, seed=3)
    assert ref.ok and ref.stats.lazy_refused == 0
    assert np.array_equal(res.path, ref.path)


def test_refused_lazy_path_recertified_from_its_own_edges(panda):
    """The benchmark's query from a grasp of block_c (a finger in contact with it): the
    shortcut from the start sinks the finger into the block between samples and the
    re-check refuses it; the lazy search's own edges certify, and that path, simplified
    with certified shortcuts, is the answer (no second search)."""
    from tmkit_planner.bench.motion import make_queries

    scene, mp = panda
    q = make_queries(mp, 0, 50)[38]
    assert q.start_label.startswith("grasp:block_c")
    res = mp.plan_to_configuration(q.start, q.goal, seed=38)
    assert res.ok and not res.direct
    assert res.stats.lazy_refused == 1 and res.stats.lazy_recertified == 1
    assert mp.certifier.path_valid(res.path, scene.initial_state).ok
    assert Checker(scene, prefilter=False).check_path(res.path, resolution=RES).ok


def test_line_on_a_certified_edge_is_not_judged_again(panda):
    """The simplifier's shortcuts between points on one certified edge take its answer."""
    scene, mp = panda
    mp.checker.set_state(scene.initial_state)
    mp._base[:] = scene.start_q
    mp._memo.clear()
    mp._edges.clear()
    mp._simplifying = True
    a = scene.start_q[scene.group_indices].copy()
    b = a.copy()
    b[0] += 0.3
    b[1] -= 0.2
    mp._counts[:] = [0] * len(mp._counts)
    assert mp._edge_valid(a, b)
    assert mp._counts[2] == 1  # certified
    assert mp._edge_valid(a + 0.25 * (b - a), a + 0.75 * (b - a))
    assert mp._edge_valid(b, a + 0.5 * (b - a))
    assert mp._counts[2] == 1 and mp._counts[3] == 2  # both taken from the certified edge
    off = a + 0.5 * (b - a)
    off[2] += 1e-3  # not on the edge: judged
    assert mp._edge_valid(a, off)
    assert mp._counts[2] == 2
    mp._simplifying = False
    mp._memo.clear()
    mp._edges.clear()


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs /proc")
def test_search_starts_no_thread(panda, around):
    """OMPL's solve(seconds) watches a limit of 1 s or more from a thread it starts and joins
    every query; the planner's termination condition reads the clock in the search instead."""
    _, mp = panda
    qa, qb = around
    assert mp.timeout >= 1.0
    seen = []
    judge = mp._edge_valid

    def counting(a, b):
        seen.append(len(os.listdir("/proc/self/task")))
        return judge(a, b)

    before = len(os.listdir("/proc/self/task"))
    mp._edge_valid = counting
    try:
        res = mp.plan_to_configuration(qa, qb, seed=1)
    finally:
        del mp._edge_valid
    assert res.ok and not res.direct and seen
    assert max(seen) == before


def test_direct_connection_first(panda):
    scene, mp = panda
    g = top_grasps(mp.checker, "block_b", scene.start_q, standoff=0.1)
    res = mp.plan_to_pose(scene.start_q, [x.pregrasp for x in g])
    assert res.ok and res.direct and res.planner == "direct"
    assert res.path.shape[0] == 2
    assert res.stats.state_checks == 0 and res.stats.direct_states > 0
    pose = mp.ik.frame_pose(res.q_goal)
    target = g[0].pregrasp
    assert np.linalg.norm(pose.translation - target.translation) < 1e-3


def test_plan_to_pose_and_grasp(panda):
    scene, mp = panda
    q0 = scene.start_q
    g = top_grasps(mp.checker, "block_c", q0, depth=0.02, standoff=0.1)
    pre = mp.plan_to_pose(q0, [x.pregrasp for x in g]).raise_if_failed()
    down = mp.plan_to_pose(pre.q_goal, [x.pose for x in g]).raise_if_failed()
    assert Checker(scene).check_path(np.vstack([pre.path, down.path]), resolution=RES).ok


def test_start_in_collision_names_the_pair(panda):
    scene, mp = panda
    q_bad = in_collision(scene, mp, BAD_POSE)
    res = mp.plan_to_configuration(q_bad, scene.start_q)
    assert not res.ok and res.reason == "start_invalid"
    assert res.pair is not None and "block_b" in res.pair
    assert "block_b" in res.message and "start" in res.message
    with pytest.raises(MotionPlanningError) as ei:
        res.raise_if_failed()
    assert ei.value.reason == "start_invalid"


def test_goal_in_collision_names_the_pair(panda):
    scene, mp = panda
    q_bad = in_collision(scene, mp, BAD_POSE)
    res = mp.plan_to_configuration(scene.start_q, q_bad)
    assert res.reason == "goal_invalid" and "block_b" in res.pair and "goal" in res.message


def test_goal_outside_limits(panda):
    scene, mp = panda
    q = scene.start_q.copy()
    q[3] = 0.5  # panda_joint4 upper limit is -0.0698
    res = mp.plan_to_configuration(scene.start_q, q)
    assert res.reason == "goal_invalid" and "panda_joint4" in res.message


def test_unreachable_pose(panda):
    scene, mp = panda
    res = mp.plan_to_pose(scene.start_q, pin.SE3(top_down_rotation(0.0), np.array([2.0, 0.0, 0.4])))
    assert not res.ok and res.reason == "unreachable_pose"
    assert "2.0000" in res.message


def test_tiny_timeout(panda, around):
    _scene, mp = panda
    qa, qb = around
    res = mp.plan_to_configuration(qa, qb, timeout=1e-5)
    assert not res.ok and res.reason in ("timeout", "no_path")
    assert res.reason in FAILURE_REASONS and res.message


def test_planner_by_name(panda, around):
    scene, mp = panda
    qa, qb = around
    assert "RRTConnect" in available_planners() and "PRM" in available_planners()
    for name in ("PRM", "LBKPIECE1"):
        res = mp.plan_to_configuration(qa, qb, seed=2, planner=name, timeout=10.0)
        assert res.ok and res.planner == name, res.message
        assert Checker(scene).check_path(res.path, resolution=RES).ok
    with pytest.raises(UnknownPlannerError) as ei:
        mp.plan_to_configuration(qa, qb, planner="NoSuchPlanner")
    assert "RRTConnect" in str(ei.value) and "NoSuchPlanner" in str(ei.value)
    with pytest.raises(UnknownPlannerError, match="did you mean 'RRTConnect'"):
        MotionPlanner(scene, planner="rrtconnect")


def test_only_group_joints_move(panda):
    scene, mp = panda
    q = scene.start_q.copy()
    q[7] = 0.01  # a finger
    with pytest.raises(ValueError, match="panda_finger_joint1"):
        mp.plan_to_configuration(scene.start_q, q)


def test_holding_an_object(panda):
    """Planning with block_c in the hand checks the held block too."""
    scene, mp = panda
    q0 = scene.start_q
    checker = mp.checker
    g = top_grasps(checker, "block_c", q0, depth=0.02, standoff=0.1)[0]
    qg = mp.solve_ik(g.pose, q0).q
    held = checker.reparent(scene.initial_state, qg, "block_c", scene.end_effector)
    R = top_down_rotation(g.yaw)
    q_lift = mp.solve_ik(pin.SE3(R, g.pose.translation + np.array([0.0, 0.0, 0.15])), qg, state=held).q
    target = pin.SE3(R, np.array([0.5, -0.15, 0.33]))  # block_c just above block_b
    res = mp.plan_to_pose(q_lift, target, state=held)
    assert res.ok, res.message
    assert Checker(scene, held).check_path(res.path, resolution=RES).ok
    # the held block may not go into the table
    low = pin.SE3(R, np.array([0.6, -0.3, 0.21]))
    res = mp.plan_to_pose(q_lift, low, state=held)
    assert res.reason == "goal_invalid" and "block_c" in res.message


def test_joint_trajectory_limits_and_waypoints(panda, around):
    pytest.importorskip("trajectory_msgs.msg")
    from tmkit_planner.planfile.interp import Interpolation
    from tmkit_ros.planmsg import trajectory_to_motion

    scene, mp = panda
    qa, qb = around
    res = mp.plan_to_configuration(qa, qb, seed=1)
    for scale in (1.0, 0.5):
        timed = mp.time_parameterize(res, speed_scale=scale, max_step=0.05)
        lim = mp.limits.scaled(scale)
        assert timed.timed and np.all(np.diff(timed.times) > 0) and timed.times[0] == 0.0
        # the polyline's waypoints are kept, points are only added on it
        for w in res.motion.waypoints:
            assert np.any(np.all(timed.waypoints == w, axis=1))
        # limits hold on a fine sampling of the interpolation, which a controller executes
        it = Interpolation(timed.times, timed.waypoints, timed.velocities, timed.accelerations)
        ts = np.linspace(0, timed.duration, 20001)
        _, qd, qdd = it.sample(ts)
        assert np.all(np.abs(qd) <= lim.velocity * (1 + 1e-3))
        assert np.all(np.abs(qdd) <= lim.acceleration * (1 + 1e-3))
        # it does not stop at every waypoint
        assert np.count_nonzero(np.linalg.norm(timed.velocities, axis=1) > 1e-3) > len(timed) // 2
        msg = mp_to_msg(timed)
        assert list(msg.joint_names) == list(scene.group)
        assert trajectory_to_motion(msg) == timed  # the message is the same points, lossless
    slow = mp.time_parameterize(res.motion, speed_scale=0.5, max_step=0.05)
    fast = mp.time_parameterize(res.motion, max_step=0.05)
    assert slow.duration == pytest.approx(2 * fast.duration, rel=2e-2)


def mp_to_msg(timed):
    from tmkit_ros.planmsg import motion_to_trajectory

    return motion_to_trajectory(timed)


def test_ur5(around):
    scene = load_scene("ur5_blocks")
    mp = MotionPlanner(scene, timeout=5.0)
    q0 = scene.start_q
    checker = Checker(scene)
    for block in ("block_b", "block_c"):
        g = top_grasps(mp.checker, block, q0, depth=0.0, standoff=0.1)
        res = mp.plan_to_pose(q0, [x.pregrasp for x in g], seed=3)
        assert res.ok, res.message
        assert checker.check_path(res.path, resolution=RES).ok
        down = mp.plan_to_pose(res.q_goal, [x.pose for x in g]).raise_if_failed()
        assert checker.check_path(down.path, resolution=RES).ok
        timed = mp.time_parameterize(down)
        assert timed.duration > 0
    # around block_c: tool over block_b to over the far side
    R = top_down_rotation(0.0)
    qa = mp.solve_ik(pin.SE3(R, np.array([0.15, 0.40, 0.26])), q0).q
    qb = mp.solve_ik(pin.SE3(R, np.array([0.15, 0.62, 0.26])), qa).q
    res = mp.plan_to_configuration(qa, qb, seed=0)
    assert res.ok, res.message
    assert checker.check_path(res.path, resolution=RES).ok


def test_bench_shape():
    from tmkit_planner.bench import motion as bench_motion

    out = bench_motion.run(seed=0, n_queries=4, planners=("RRTConnect", "BiTRRT"), verbose=False)
    assert out["n_queries"] == 4
    row = out["planners"]["RRTConnect"]
    for key in ("success_rate", "median_ms", "p95_ms", "mean_path_length", "checker_calls_per_plan", "direct_share"):
        assert key in row
    assert len(out["rows"]["RRTConnect"]) == 4
    if "BiTRRT" not in available_planners():
        assert out["planners"]["BiTRRT"]["available"] is False
    text = bench_motion.format_table(out)
    assert "RRTConnect" in text


def test_bench_certified_baseline():
    from tmkit_planner.bench import motion as bench_motion

    out = bench_motion.run(seed=0, n_queries=4, planners=("RRTConnect",), verbose=False, certified_baseline=True)
    assert set(out["planners"]) == {"RRTConnect", "RRTConnect/certified"}
    for row in out["planners"].values():
        assert row["success_rate"] == 1.0 and row["paths_valid_full_mesh"] == 1.0
        assert "ompl_mean_path_length" in row and row["lazy_refused"] >= 0
    assert out["planners"]["RRTConnect/certified"]["lazy_refused"] == 0
    assert "RRTConnect/certified" in bench_motion.format_table(out)
