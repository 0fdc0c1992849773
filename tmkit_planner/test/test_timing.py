"""Timing through waypoints (TOPP-RA) and interpolation by ros2_control's rule."""

import itertools

import numpy as np
import pytest

from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import load_scene
from tmkit_planner.trajectory.limits import LimitError, Limits, joint_limits
from tmkit_planner.trajectory.timing import (
    DEFAULT_TOLERANCE,
    TimingError,
    densify,
    time_waypoints,
    toppra_duration,
)

FINE = 400  # samples per segment in the checks: far finer than the timing's own


def _limits(k=2, v=2.0, a=3.0):
    return Limits.from_velocity([v] * k, acceleration=a)


def _fine(tw):
    it = tw.interpolation()
    parts = [it.segment_samples(j, FINE) for j in range(it.n_segments)]
    t = np.concatenate([p[0] for p in parts])
    return (
        it,
        t,
        np.concatenate([p[1] for p in parts]),
        np.concatenate([p[2] for p in parts]),
        np.concatenate([p[3] for p in parts]),
    )


def _polyline_distance(q, w):
    best = np.full(len(q), np.inf)
    for a, b in itertools.pairwise(w):
        d = b - a
        u = np.clip((q - a) @ d / max(float(d @ d), 1e-300), 0, 1)
        best = np.minimum(best, np.linalg.norm(q - a - u[:, None] * d, axis=1))
    return best


def _assert_good(tw, w, lim, tol=DEFAULT_TOLERANCE):
    it, _t, q, qd, qdd = _fine(tw)
    # exactly through every waypoint, strictly increasing times, at rest at both ends
    assert np.array_equal(tw.waypoints, w)
    assert np.all(np.diff(tw.times) > 0) and tw.times[0] == 0
    assert np.all(tw.velocities[[0, -1]] == 0)
    # limits never exceeded on fine samples
    assert np.all(np.abs(qd) <= lim.velocity * (1 + 1e-6)), np.max(np.abs(qd) / lim.velocity)
    assert np.all(np.abs(qdd) <= lim.acceleration * (1 + 1e-6)), np.max(np.abs(qdd) / lim.acceleration)
    # within the tolerance of the polyline
    assert np.max(_polyline_distance(q, w)) <= tol + 1e-9
    # velocity continuous at interior waypoints: both adjacent segments end/start at the point's velocity
    for j in range(1, it.n_segments):
        _, _, v_left, _ = it.segment_samples(j - 1, 1)
        _, _, v_right, _ = it.segment_samples(j, 1)
        assert np.allclose(v_left[-1], v_right[0], atol=1e-9)
        assert np.allclose(v_left[-1], tw.velocities[j], atol=1e-9)
    return it


@pytest.mark.slow
def test_dense_straight_sweep_does_not_stop_and_matches_its_corner_twin():
    lim = Limits.from_velocity([2.175] * 7)
    w = np.zeros((201, 7))
    w[:, 0] = np.linspace(0.0, 1.0, 201)
    tw = time_waypoints(w, lim)
    _assert_good(tw, w, lim)
    assert tw.stops == (0, 200)
    assert np.all(np.abs(tw.velocities[1:-1, 0]) > 0)  # moving at every interior waypoint
    twin = time_waypoints(w[[0, -1]], lim)
    _assert_good(twin, w[[0, -1]], lim)
    assert tw.duration <= 1.2 * twin.duration
    # near TOPP-RA's own optimum on the same path
    assert tw.duration <= 1.1 * toppra_duration(w, lim)


@pytest.mark.slow
def test_curved_dense_path():
    th = np.linspace(0, np.pi, 200)
    w = np.stack([0.5 * np.cos(th), 0.5 * np.sin(th), 0.1 * th], axis=1)
    lim = _limits(3)
    tw = time_waypoints(w, lim)
    _assert_good(tw, w, lim)
    assert tw.stops == (0, 199)
    assert tw.duration <= 1.1 * toppra_duration(w, lim, tw.stops)


def test_coarse_corner_path_stops_at_sharp_corners_and_keeps_to_the_polyline():
    w = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.2]])
    lim = _limits()
    tw = time_waypoints(w, lim)
    _assert_good(tw, w, lim)
    assert tw.stops == (0, 1, 2, 3)  # 90 degree corners
    # densified, it is faster than rest-to-rest on the coarse one, still exact at corners
    d = densify(w, 0.05)
    td = time_waypoints(d, lim)
    _assert_good(td, d, lim)
    assert td.duration < tw.duration


def test_gentle_corner_blends_within_tolerance():
    w = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.1], [1.5, 0.25]])  # turns of 11 and 5.6 degrees
    lim = _limits()
    for tol in (0.01, 0.002):
        tw = time_waypoints(w, lim, tolerance=tol)
        _assert_good(tw, w, lim, tol)


def test_invalid_blend_becomes_the_straight_line():
    w = densify(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 0.1)
    lim = _limits()
    seen = []

    def valid(j, q):  # "collides" wherever the motion leaves the polyline by more than 1e-9
        seen.append(j)
        return bool(np.all(_polyline_distance(q, w) <= 1e-9))

    tw = time_waypoints(w, lim, corner_angle=179.0, valid=valid)
    _assert_good(tw, w, lim)
    _, _, q, _, _ = _fine(tw)
    assert np.max(_polyline_distance(q, w)) <= 1e-9
    assert set(seen) == set(range(len(w) - 1))
    assert 10 in tw.stops  # the corner

    with pytest.raises(TimingError, match="segment 0 -> 1 is invalid even as the straight line"):
        time_waypoints(w, lim, valid=lambda j, q: j != 0)


def test_speed_scale_slows_uniformly():
    w = densify(np.array([[0.0, 0.0], [1.0, 0.5]]), 0.05)
    lim = _limits()
    t1 = time_waypoints(w, lim).duration
    t_half = time_waypoints(w, lim.scaled(0.5)).duration
    assert t_half == pytest.approx(2 * t1, rel=1e-6)


def test_single_waypoint_and_repeats_and_bad_input():
    tw = time_waypoints(np.array([[1.0, 2.0]]), _limits())
    assert tw.duration == 0.0
    w = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [1.0, 0.0]])
    tw = time_waypoints(w, _limits())
    _assert_good(tw, w, _limits())
    with pytest.raises(TimingError, match="limits are for 3 joints"):
        time_waypoints(np.zeros((2, 2)), _limits(3))
    with pytest.raises(TimingError, match="finite"):
        time_waypoints(np.array([[0.0, 0.0], [np.nan, 1.0]]), _limits())


def test_interpolation_follows_the_controller_rule():
    t = np.array([0.0, 1.0, 3.0])
    p = np.array([[0.0], [1.0], [0.0]])
    v = np.array([[0.0], [0.5], [0.0]])
    a = np.array([[0.0], [-0.2], [0.0]])
    lin = Interpolation(t, p)
    assert lin.kind == "linear"
    assert lin.sample(0.5)[0][0] == pytest.approx(0.5) and lin.sample(2.0)[0][0] == pytest.approx(0.5)
    cub = Interpolation(t, p, v)
    assert cub.kind == "cubic"
    qu = Interpolation(t, p, v, a)
    assert qu.kind == "quintic"
    assert Interpolation(t, p, None, a).kind == "linear"  # accelerations without velocities: linear
    for it, nd in ((cub, 2), (qu, 3)):
        # end conditions of each segment: the points' values (and derivatives)
        for j in range(2):
            ts, q, qd, qdd = it.segment_samples(j, 1)
            assert q[0] == pytest.approx(p[j]) and q[1] == pytest.approx(p[j + 1])
            assert qd[0] == pytest.approx(v[j]) and qd[1] == pytest.approx(v[j + 1])
            if nd == 3:
                assert qdd[0] == pytest.approx(a[j]) and qdd[1] == pytest.approx(a[j + 1])
    # numeric derivative agrees with the analytic one
    ts = np.linspace(0.01, 2.99, 300)
    q, qd, qdd = qu.sample(ts)
    h = 1e-6
    assert np.allclose((qu.sample(ts + h)[0] - qu.sample(ts - h)[0]) / (2 * h), qd, atol=1e-5)
    # the fast scalar evaluation (what the executor streams) agrees, including at the points
    for it in (lin, cub, qu):
        for tt in [*list(np.linspace(0.0, 3.0, 61)), 1.0]:
            a_q, a_qd, _ = it.sample(float(tt))
            b_q, b_qd, j, exact = it.sample_at(float(tt))
            assert np.allclose(a_q, b_q, atol=1e-12) and np.allclose(a_qd, b_qd, atol=1e-9), (it.kind, tt)
            assert exact == (float(tt) in (0.0, 1.0, 3.0))
    # outside: hold the end points
    assert qu.sample(-1.0)[0][0] == 0.0 and qu.sample(10.0)[0][0] == 0.0
    # dense samples never step farther than the resolution
    for _, _, dq in qu.iter_dense(0.01):
        assert np.max(np.abs(np.diff(dq, axis=0))) <= 0.01


def test_joint_limits_one_source():
    panda = load_scene("panda_blocks")
    lim = joint_limits(panda, ["panda_joint1", "panda_joint7"])
    assert lim.velocity.tolist() == [2.175, 2.61]
    assert lim.acceleration.tolist() == [3.0, 3.0]
    with pytest.raises(LimitError, match="no joint 'nope'"):
        joint_limits(panda, ["nope"])
