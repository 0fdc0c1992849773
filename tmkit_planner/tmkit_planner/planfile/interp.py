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
        self._speed_cache: dict[int, np.ndarray] = {}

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

    def speed_max(self, j: int, pieces: int = 1) -> np.ndarray:
        """The largest |velocity| of each coordinate on each of ``pieces`` equal parts of
        segment ``j`` (``(pieces, k)``), exact: the velocity polynomial's values at the
        parts' ends and at its extrema inside them (roots of the acceleration).  Computed
        for every segment at once on first use, then cached."""
        cache = self._speed_cache.get(pieces)
        if cache is None:
            cache = self._speed_cache[pieces] = self._speed_max_all(pieces)
        return cache[j]

    def _speed_max_all(self, pieces: int) -> np.ndarray:
        n, k = self.n_segments, self.positions.shape[1]
        if n == 0:
            return np.zeros((0, pieces, k))
        T = np.diff(self.times)  # (n,)
        c = self._c  # (n, 6, k)
        d = np.stack([i * c[:, i] for i in range(1, 6)], axis=1)  # velocity coefficients (n, 5, k)
        x = np.linspace(0.0, 1.0, pieces + 1)
        tau = T[:, None] * x[None, :]  # (n, pieces + 1)

        def vel(t):  # t (n, m) -> |velocity| (n, m, k)
            acc = np.zeros((*t.shape, k))
            for i in range(4, -1, -1):
                acc = acc * t[..., None] + d[:, i][:, None, :]
            return np.abs(acc)

        at = vel(tau)
        out = np.maximum(at[:, :-1], at[:, 1:])  # (n, pieces, k)
        if self.kind == LINEAR:
            return out
        # acceleration in x = tau / T: b0 + b1 x + b2 x^2 + b3 x^3 (per segment and coordinate)
        b = np.stack([i * (i - 1) * c[:, i] * T[:, None] ** (i - 2) for i in range(2, 6)], axis=1)  # (n, 4, k)
        B = np.moveaxis(b, 2, 1).reshape(-1, 4)  # (n * k, 4)
        scale = np.abs(B).max(axis=1)
        roots = np.full((B.shape[0], 3), np.nan)
        eps = 1e-12
        cub = np.abs(B[:, 3]) > eps * scale
        if cub.any():
            Bc = B[cub] / B[cub, 3:4]
            comp = np.zeros((Bc.shape[0], 3, 3))
            comp[:, 1, 0] = comp[:, 2, 1] = 1.0
            comp[:, :, 2] = -Bc[:, :3]
            ev = np.linalg.eigvals(comp)
            real = np.abs(ev.imag) <= 1e-9 * np.maximum(1.0, np.abs(ev.real))
            roots[cub] = np.where(real, ev.real, np.nan)
        quad = ~cub & (np.abs(B[:, 2]) > eps * scale)
        if quad.any():
            a2, a1, a0 = B[quad, 2], B[quad, 1], B[quad, 0]
            disc = a1 * a1 - 4 * a2 * a0
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            roots[quad, 0] = (-a1 + sq) / (2 * a2)
            roots[quad, 1] = (-a1 - sq) / (2 * a2)
        lin = ~cub & ~quad & (np.abs(B[:, 1]) > eps * scale)
        if lin.any():
            roots[lin, 0] = -B[lin, 0] / B[lin, 1]
        roots = roots.reshape(n, k, 3)
        inside = (roots > 0.0) & (roots < 1.0)
        if inside.any():
            seg, col, r = np.nonzero(inside)
            xr = roots[seg, col, r]
            t = xr * T[seg]
            acc = np.zeros_like(t)
            for i in range(4, -1, -1):
                acc = acc * t + d[seg, i, col]
            p = np.minimum(pieces - 1, (xr * pieces).astype(np.intp))
            np.maximum.at(out, (seg, p, col), np.abs(acc))
        return out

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
