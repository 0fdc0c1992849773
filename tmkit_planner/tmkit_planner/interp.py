"""Interpolation between trajectory points, by ros2_control's rule.

ros2_control's ``joint_trajectory_controller`` interpolates each segment between
two consecutive points by what the points carry: **quintic** when both have
positions, velocities and accelerations, **cubic** when both have positions and
velocities, **linear** with positions only.  :class:`Interpolation` does the
same, so a trajectory the planner checked is the motion a controller executes,
and the executor streams by this rule too.

Segment polynomials are computed once per segment (memory grows with the number
of points, never with the duration); evaluation at any time is O(log n).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator

import numpy as np

__all__ = ["CUBIC", "LINEAR", "QUINTIC", "Interpolation"]

LINEAR = "linear"
CUBIC = "cubic"
QUINTIC = "quintic"


class Interpolation:
    """The motion through points ``(times, positions[, velocities[, accelerations]])``.

    ``times`` ``(n,)`` strictly increasing; the arrays ``(n, k)``.  Before the
    first time the motion holds the first point, after the last the last point
    (at rest).  ``accelerations`` without ``velocities`` are ignored, as the
    controller does (linear).
    """

    def __init__(self, times, positions, velocities=None, accelerations=None):
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        p = np.asarray(positions, dtype=np.float64)
        if p.ndim != 2 or p.shape[0] != t.shape[0] or p.shape[0] < 1:
            raise ValueError(f"positions must have shape ({t.shape[0]}, k), got {p.shape}")
        if t.shape[0] > 1 and not (np.diff(t) > 0).all():
            raise ValueError("times must be strictly increasing")
        n, k = p.shape
        v = None if velocities is None else np.asarray(velocities, dtype=np.float64)
        a = None if accelerations is None or v is None else np.asarray(accelerations, dtype=np.float64)
        self.kind = LINEAR if v is None else (CUBIC if a is None else QUINTIC)
        self.times = t
        self.positions = p
        self.velocities = v
        self.accelerations = a
        # coefficients c[j, i, :] of tau**i on segment j, tau = t - times[j]
        c = np.zeros((max(n - 1, 0), 6, k))
        if n > 1:
            T = np.diff(t)[:, None]
            p0, p1 = p[:-1], p[1:]
            dp = p1 - p0
            c[:, 0] = p0
            if self.kind == LINEAR:
                c[:, 1] = dp / T
            elif self.kind == CUBIC:
                v0, v1 = v[:-1], v[1:]
                c[:, 1] = v0
                c[:, 2] = (3 * dp - (2 * v0 + v1) * T) / T**2
                c[:, 3] = (-2 * dp + (v0 + v1) * T) / T**3
            else:
                v0, v1, a0, a1 = v[:-1], v[1:], a[:-1], a[1:]
                T2 = T * T
                c[:, 1] = v0
                c[:, 2] = a0 / 2
                c[:, 3] = (20 * dp - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T2) / (2 * T**3)
                c[:, 4] = (-30 * dp + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T2) / (2 * T**4)
                c[:, 5] = (12 * dp - 6 * (v1 + v0) * T - (a0 - a1) * T2) / (2 * T**5)
        self._c = c
        self._times_list = t.tolist()

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def n_segments(self) -> int:
        return self._c.shape[0]

    def segment_duration(self, j: int) -> float:
        return float(self.times[j + 1] - self.times[j])

    def segment_at(self, t: np.ndarray | float) -> np.ndarray:
        """Segment index holding each time (clamped to valid segments)."""
        j = np.searchsorted(self.times, t, side="right") - 1
        return np.clip(j, 0, max(self.n_segments - 1, 0))

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at time(s) ``t``: ``(k,)`` each for a scalar, ``(m, k)`` for an array."""
        scalar = np.ndim(t) == 0
        ts = np.atleast_1d(np.asarray(t, dtype=np.float64))
        k = self.positions.shape[1]
        q = np.empty((ts.shape[0], k))
        qd = np.zeros_like(q)
        qdd = np.zeros_like(q)
        if self.n_segments == 0:
            q[:] = self.positions[0]
        else:
            before = ts <= self.times[0]
            after = ts >= self.times[-1]
            mid = ~(before | after)
            q[before] = self.positions[0]
            q[after] = self.positions[-1]
            if mid.any():
                j = self.segment_at(ts[mid])
                tau = (ts[mid] - self.times[j])[:, None]
                c = self._c[j]
                q[mid] = c[:, 0] + tau * (c[:, 1] + tau * (c[:, 2] + tau * (c[:, 3] + tau * (c[:, 4] + tau * c[:, 5]))))
                qd[mid] = c[:, 1] + tau * (2 * c[:, 2] + tau * (3 * c[:, 3] + tau * (4 * c[:, 4] + tau * 5 * c[:, 5])))
                qdd[mid] = 2 * c[:, 2] + tau * (6 * c[:, 3] + tau * (12 * c[:, 4] + tau * 20 * c[:, 5]))
            # exact point values at point times
            hit = np.searchsorted(self.times, ts)
            exact = (hit < len(self.times)) & (self.times[np.minimum(hit, len(self.times) - 1)] == ts)
            if exact.any():
                h = hit[exact]
                q[exact] = self.positions[h]
                if self.velocities is not None:
                    qd[exact] = self.velocities[h]
                if self.accelerations is not None:
                    qdd[exact] = self.accelerations[h]
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def sample_at(self, t: float) -> tuple[np.ndarray, np.ndarray, int, bool]:
        """Fast scalar evaluation: ``(q, qd, point, exact)`` at time ``t`` (clamped), where
        ``point`` is the last point at or before ``t`` and ``exact`` says ``t`` is its time."""
        times = self._times_list
        n = len(times)
        if n == 1 or t <= times[0]:
            v0 = self.velocities[0] if self.velocities is not None else np.zeros(self.positions.shape[1])
            return self.positions[0].copy(), (v0.copy() if n > 1 else np.zeros_like(v0)), 0, t == times[0]
        if t >= times[-1]:
            vn = self.velocities[-1] if self.velocities is not None else np.zeros(self.positions.shape[1])
            return self.positions[-1].copy(), vn.copy(), n - 1, t == times[-1]
        j = bisect.bisect_right(times, t) - 1
        if t == times[j]:
            if self.velocities is not None:
                return self.positions[j].copy(), self.velocities[j].copy(), j, True
            return self.positions[j].copy(), self._c[j, 1].copy(), j, True
        x = t - times[j]
        x2 = x * x
        x3 = x2 * x
        basis = np.array([[1.0, x, x2, x3, x3 * x, x3 * x2], [0.0, 1.0, 2 * x, 3 * x2, 4 * x3, 5 * x3 * x]])
        qq = basis @ self._c[j]
        return qq[0], qq[1], j, False

    def segment_samples(
        self, j: int, m: int, include_end: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``m`` (+1 with the end) evenly spaced samples of segment ``j``: (t, q, qd, qdd)."""
        T = self.segment_duration(j)
        tau = np.linspace(0.0, T, m + 1)[: m + 1 if include_end else m][:, None]
        c = self._c[j]
        q = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
        qd = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
        qdd = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
        return self.times[j] + tau[:, 0], q, qd, qdd

    def coefficients(self, j: int) -> np.ndarray:
        """The polynomial of segment ``j``: ``c[i]`` (``(6, k)``) multiplies ``tau**i``, ``tau``
        the time since the segment's first point (a read-only view)."""
        c = self._c[j]
        c.flags.writeable = False
        return c

    def speed_bound(self, j: int) -> np.ndarray:
        """An upper bound of |velocity| of each coordinate over segment ``j`` (from the coefficients)."""
        T = self.segment_duration(j)
        c = np.abs(self._c[j])
        return sum(i * c[i] * T ** (i - 1) for i in range(1, 6))

    def iter_dense(self, resolution: float) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        """Per segment, samples ``(j, t, q)`` no farther apart than ``resolution`` in any coordinate.

        Each segment's samples include both ends; the spacing follows a rigorous
        bound on the speed, so no motion between samples exceeds ``resolution``.
        """
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError(f"resolution must be a positive number, got {resolution!r}")
        for j in range(self.n_segments):
            T = self.segment_duration(j)
            travel = float(np.max(self.speed_bound(j))) * T
            m = max(1, int(math.ceil(travel / resolution - 1e-12)))
            t, q, _, _ = self.segment_samples(j, m)
            q[0], q[-1] = self.positions[j], self.positions[j + 1]
            yield j, t, q
