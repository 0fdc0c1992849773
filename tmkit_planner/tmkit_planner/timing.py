"""Time parameterization of piecewise-linear joint-space paths with Ruckig.

The checked geometry of a motion is the polyline through its waypoints (the
checker interpolates linearly between them), so the timed motion must follow
exactly that polyline.  Each segment is parameterized by its arc length s, and s(t)
is a time-optimal, jerk-limited, rest-to-rest Ruckig profile under the tightest
joint limits projected onto the segment direction, so every joint stays on the
straight segment and within its own limits.  Every waypoint is reached exactly,
at rest, at a known time.

With ``quantum`` set (the executor passes its stream period), segment durations
are rounded up to whole multiples of it (Ruckig's discrete duration mode), so
every waypoint falls exactly on a stream tick.

Limits: velocities from the URDF, accelerations and jerks from the scene or the
defaults below, all multiplied by a speed scale in (0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import ruckig

__all__ = ["Limits", "TimedPath", "time_parameterize", "DEFAULT_ACCELERATION", "DEFAULT_JERK"]

#: Joint acceleration limit (rad/s^2 or m/s^2) used when neither scene nor caller gives one.
DEFAULT_ACCELERATION = 3.0
#: Joint jerk limit (rad/s^3 or m/s^3) used when neither scene nor caller gives one.
DEFAULT_JERK = 30.0


@dataclass(frozen=True)
class Limits:
    """Per-joint velocity, acceleration and jerk limits (positive, finite)."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self) -> None:
        k = len(self.velocity)
        for name in ("velocity", "acceleration", "jerk"):
            a = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if a.shape != (k,):
                raise ValueError(f"{name} limits must have {k} entries, got {a.shape[0]}")
            if not (np.isfinite(a).all() and (a > 0).all()):
                raise ValueError(f"{name} limits must be positive and finite, got {a.tolist()}")
            object.__setattr__(self, name, a)

    @classmethod
    def from_velocity(
        cls,
        velocity,
        acceleration: float | np.ndarray | None = None,
        jerk: float | np.ndarray | None = None,
    ) -> "Limits":
        v = np.asarray(velocity, dtype=np.float64).reshape(-1)
        a = np.full_like(v, DEFAULT_ACCELERATION) if acceleration is None else np.broadcast_to(acceleration, v.shape)
        j = np.full_like(v, DEFAULT_JERK) if jerk is None else np.broadcast_to(jerk, v.shape)
        return cls(v, np.array(a, dtype=np.float64), np.array(j, dtype=np.float64))

    def scaled(self, speed_scale: float) -> "Limits":
        """Limits for a speed scale s in (0, 1]: velocity*s, acceleration*s^2, jerk*s^3.

        Scaling this way slows the same profile down uniformly in time.
        """
        if not (math.isfinite(speed_scale) and 0 < speed_scale <= 1):
            raise ValueError(f"speed_scale must be in (0, 1], got {speed_scale}")
        s = float(speed_scale)
        return Limits(self.velocity * s, self.acceleration * s * s, self.jerk * s**3)


@dataclass
class TimedPath:
    """A timed motion through ``waypoints`` (n, k); ``times[i]`` is when waypoint i is reached."""

    waypoints: np.ndarray
    times: np.ndarray
    _segments: list  # ruckig.Trajectory per segment (None for zero-length segments)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def segment_at(self, t: float) -> int:
        """Index i of the segment [times[i], times[i+1]] that holds time t (clamped)."""
        n = len(self.times)
        if n == 1 or t <= 0:
            return 0
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        return min(max(i, 0), n - 2)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time t (clamped to [0, duration]).

        At a waypoint's time the position is exactly that waypoint.
        """
        k = self.waypoints.shape[1]
        if len(self.times) == 1 or t <= 0:
            return self.waypoints[0].copy(), np.zeros(k), np.zeros(k)
        if t >= self.duration:
            return self.waypoints[-1].copy(), np.zeros(k), np.zeros(k)
        i = self.segment_at(t)
        local = t - self.times[i]
        if local <= 0:
            return self.waypoints[i].copy(), np.zeros(k), np.zeros(k)
        traj = self._segments[i]
        if traj is None:
            return self.waypoints[i].copy(), np.zeros(k), np.zeros(k)
        seg_t = self.times[i + 1] - self.times[i]
        if local >= seg_t:
            return self.waypoints[i + 1].copy(), np.zeros(k), np.zeros(k)
        p, v, a = traj.at_time(local)
        a_, b_ = self.waypoints[i], self.waypoints[i + 1]
        d = b_ - a_
        length = float(np.linalg.norm(d))
        u = d / length
        return a_ + d * (p[0] / length), u * v[0], u * a[0]

    def sample_uniform(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Samples every ``dt`` seconds plus every waypoint time: (t, q, qd, qdd)."""
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"sample period must be positive, got {dt}")
        grid = np.arange(0.0, self.duration, dt)
        ts = np.union1d(np.round(grid, 12), self.times)
        q = np.empty((len(ts), self.waypoints.shape[1]))
        qd = np.empty_like(q)
        qdd = np.empty_like(q)
        wp_index = {float(t): i for i, t in enumerate(self.times)}
        for j, t in enumerate(ts):
            if float(t) in wp_index:  # exact waypoint values at waypoint times
                q[j] = self.waypoints[wp_index[float(t)]]
                qd[j] = 0.0
                qdd[j] = 0.0
            else:
                q[j], qd[j], qdd[j] = self.sample(float(t))
        return ts, q, qd, qdd


def time_parameterize(
    waypoints: np.ndarray,
    limits: Limits,
    quantum: float | None = None,
) -> TimedPath:
    """Time-parameterize the polyline through ``waypoints`` under ``limits``.

    ``quantum``: when given, each segment's duration is a whole multiple of it.
    Raises ValueError for bad shapes or when Ruckig cannot find a profile.
    """
    w = np.asarray(waypoints, dtype=np.float64)
    if w.ndim != 2 or w.shape[0] < 1:
        raise ValueError(f"waypoints must be an (n, k) array with n >= 1, got shape {w.shape}")
    n, k = w.shape
    if len(limits.velocity) != k:
        raise ValueError(f"limits are for {len(limits.velocity)} joints, waypoints have {k}")
    if quantum is not None and not (quantum > 0 and math.isfinite(quantum)):
        raise ValueError(f"quantum must be positive, got {quantum}")

    otg = ruckig.Ruckig(1, quantum) if quantum else ruckig.Ruckig(1)
    inp = ruckig.InputParameter(1)
    if quantum:
        inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    times = np.zeros(n)
    ticks = 0  # with a quantum, waypoint times are whole ticks (no accumulated rounding)
    segments: list = []
    for i in range(n - 1):
        d = w[i + 1] - w[i]
        length = float(np.linalg.norm(d))
        if length == 0.0:
            segments.append(None)
            times[i + 1] = times[i]
            continue
        u = np.abs(d) / length
        moving = u > 0
        # limits of the path parameter s (arc length along the segment) such that
        # every joint q_j = a_j + u_j s stays within its own limits
        inp.max_velocity = [float(np.min(limits.velocity[moving] / u[moving]))]
        inp.max_acceleration = [float(np.min(limits.acceleration[moving] / u[moving]))]
        inp.max_jerk = [float(np.min(limits.jerk[moving] / u[moving]))]
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
        inp.target_position, inp.target_velocity, inp.target_acceleration = [length], [0.0], [0.0]
        traj = ruckig.Trajectory(1)
        result = otg.calculate(inp, traj)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise ValueError(f"no time parameterization for segment {i} -> {i + 1}: ruckig {result}")
        segments.append(traj)
        if quantum:
            ticks += max(1, int(round(traj.duration / quantum)))
            times[i + 1] = ticks * quantum
        else:
            times[i + 1] = times[i] + traj.duration
    return TimedPath(waypoints=w, times=times, _segments=segments)
