"""Time parameterization: straight segments, limits respected, waypoints hit exactly."""

import numpy as np
import pytest

from tmkit_planner.timing import Limits, time_parameterize


def _limits(k=3):
    return Limits(np.full(k, 1.0), np.full(k, 2.0), np.full(k, 20.0))


def test_waypoints_are_reached_exactly_at_their_times_and_at_rest():
    w = np.array([[0, 0, 0], [1, 0.5, -0.2], [1, 1, 0], [0.2, 0.1, 0.3]], dtype=float)
    tp = time_parameterize(w, _limits())
    assert tp.times[0] == 0 and np.all(np.diff(tp.times) > 0)
    for i, t in enumerate(tp.times):
        q, qd, _ = tp.sample(float(t))
        assert np.allclose(q, w[i], atol=1e-12)
        assert np.allclose(qd, 0, atol=1e-9)


def test_segments_are_straight_and_within_limits():
    rng = np.random.default_rng(3)
    w = rng.uniform(-2, 2, size=(6, 4))
    lim = Limits(np.array([1.0, 0.5, 2.0, 1.5]), np.full(4, 3.0), np.full(4, 30.0))
    tp = time_parameterize(w, lim)
    ts, q, qd, qdd = tp.sample_uniform(0.005)
    assert np.all(np.abs(qd) <= lim.velocity + 1e-6)
    assert np.all(np.abs(qdd) <= lim.acceleration + 1e-6)
    for t, x in zip(ts, q):
        i = tp.segment_at(float(t))
        a, b = w[i], w[i + 1]
        s = np.dot(x - a, b - a) / np.dot(b - a, b - a)
        assert -1e-9 <= s <= 1 + 1e-9
        assert np.allclose(x, a + s * (b - a), atol=1e-7)  # on the straight segment


def test_slowest_joint_sets_the_duration_and_scaling_slows_it():
    w = np.array([[0.0, 0.0], [2.0, 0.1]])
    lim = Limits(np.array([1.0, 1.0]), np.array([100.0, 100.0]), np.array([1e5, 1e5]))
    t1 = time_parameterize(w, lim).duration
    assert 2.0 <= t1 < 2.1  # ~ distance / vmax for the long joint
    t_half = time_parameterize(w, lim.scaled(0.5)).duration
    assert t_half == pytest.approx(2 * t1, rel=1e-3)


def test_quantum_puts_every_waypoint_on_a_tick():
    w = np.array([[0, 0], [0.3, 0.1], [0.31, 0.1], [0.31, 0.1], [-1, 0.5]], dtype=float)
    dt = 0.004
    tp = time_parameterize(w, _limits(2), quantum=dt)
    ticks = tp.times / dt
    assert np.allclose(ticks, np.round(ticks), atol=1e-9)
    assert tp.times[3] == tp.times[2]  # repeated waypoint: zero-length segment
    ts, q, _, _ = tp.sample_uniform(dt)
    for i, t in enumerate(tp.times):
        j = int(np.argmin(np.abs(ts - t)))
        assert ts[j] == pytest.approx(t, abs=1e-12)
        assert np.array_equal(q[j], w[i])


def test_single_waypoint_and_errors():
    tp = time_parameterize(np.array([[1.0, 2.0]]), _limits(2))
    assert tp.duration == 0 and np.array_equal(tp.sample(3.0)[0], [1.0, 2.0])
    with pytest.raises(ValueError, match="limits are for 3 joints"):
        time_parameterize(np.zeros((2, 2)), _limits(3))
    with pytest.raises(ValueError, match="positive"):
        Limits(np.array([1.0, 0.0]), np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match="speed_scale"):
        _limits().scaled(1.5)
