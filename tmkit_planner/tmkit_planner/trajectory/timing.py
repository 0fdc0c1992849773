"""Time-optimal timing of a path through its waypoints (TOPP-RA), by ros2_control's rule.

:func:`time_waypoints` gives every waypoint of a path a time, a velocity and an
acceleration, such that the motion ros2_control's joint_trajectory_controller
makes of them (quintic between points, :mod:`tmkit_planner.planfile.interp`):

* passes exactly through every waypoint, without stopping at interior ones
  (velocity and acceleration continuous there);
* stays within joint velocity and acceleration limits (times the speed scale)
  on a fine sampling of every segment (``SAMPLES_PER_SEGMENT``);
* stays within ``tolerance`` (Euclidean joint-space distance, default
  :data:`DEFAULT_TOLERANCE`) of the polyline through the waypoints;
* passes an optional ``valid(j, q)`` test of the densely sampled configurations
  of each segment (the planner's collision check).

How: the path is cut at its ends, at repeated waypoints and at corners sharper
than ``corner_angle`` into stretches; through the waypoints of each stretch a
cubic spline in arc length is the geometric path, and TOPP-RA (toppra, exact
constraints at a grid that includes every waypoint) finds the time-optimal path
velocity under the joint velocity and acceleration limits, at rest at the
stretch ends.  Times, velocities and accelerations are read at the waypoints;
each stretch is then uniformly slowed down (t -> c t, exact for the geometry) until
its quintic segments respect the limits.  A segment that leaves the tolerance
or fails ``valid`` turns its two waypoints into stops, where the robot is at
rest: a segment between two stops is the exact straight line, so the process
ends, at worst with the rest-to-rest polyline.

Jerk is not bounded (TOPP-RA bounds velocity and acceleration; segments between
two stops are the minimum-jerk quintic).
"""

from __future__ import annotations

import importlib
import itertools
import math
import sys
import threading
import types
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..planfile.interp import Interpolation
from ..planfile.plan import MotionPlan
from .limits import DEFAULT_ACCELERATION, DEFAULT_JERK, Limits

__all__ = [
    "DEFAULT_ACCELERATION",
    "DEFAULT_CORNER_ANGLE",
    "DEFAULT_JERK",
    "DEFAULT_TOLERANCE",
    "SAMPLES_PER_SEGMENT",
    "Limits",
    "TimedWaypoints",
    "TimingError",
    "densify",
    "time_waypoints",
    "toppra_duration",
]

#: Largest distance (Euclidean, joint space, rad or m) of the timed motion from the polyline.
DEFAULT_TOLERANCE = 0.01
#: Interior waypoints where the path turns by more than this (degrees) are stops.
DEFAULT_CORNER_ANGLE = 30.0
#: Samples per segment at which limits and the polyline tolerance are verified.
SAMPLES_PER_SEGMENT = 48
#: Grid points per stretch for TOPP-RA (at least; every waypoint is one).
_GRID = 200
#: Limits are met with this margin on the samples (so finer samples stay within them).
_MARGIN = 0.995
#: Duration given to a segment between two identical waypoints (s).
HOLD_TIME = 1e-3

Valid = Callable[[int, np.ndarray], bool]


class TimingError(ValueError):
    """A path cannot be timed; the message says why and where."""


@dataclass(frozen=True)
class TimedWaypoints:
    """Times ``(n,)``, velocities and accelerations ``(n, k)`` of the waypoints ``(n, k)``."""

    waypoints: np.ndarray
    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    stops: tuple[int, ...]

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def interpolation(self) -> Interpolation:
        return Interpolation(self.times, self.waypoints, self.velocities, self.accelerations)


def _turn_angles(w: np.ndarray) -> np.ndarray:
    d = np.diff(w, axis=0)
    ln = np.linalg.norm(d, axis=1)
    ang = np.zeros(len(w))
    for i in range(1, len(w) - 1):
        if ln[i - 1] > 0 and ln[i] > 0:
            c = float(np.dot(d[i - 1], d[i]) / (ln[i - 1] * ln[i]))
            ang[i] = math.degrees(math.acos(max(-1.0, min(1.0, c))))
    return ang


def _straight(p0: np.ndarray, p1: np.ndarray, lim: Limits) -> float:
    """Duration of the rest-to-rest quintic (minimum jerk) from p0 to p1 within the limits."""
    d = np.abs(p1 - p0)
    # peak |v| = 1.875 d/T, |a| = 5.7735 d/T^2, |j| = 60 d/T^3
    T = np.maximum.reduce(
        [1.875 * d / lim.velocity, np.sqrt(5.773502691896258 * d / lim.acceleration), np.cbrt(60.0 * d / lim.jerk)]
    )
    return float(np.max(T)) / _MARGIN


class _Deferred(types.ModuleType):
    """Stands in for the module of its name while toppra is imported: the first attribute asked
    for that it does not hold imports the real module (the stand-in first leaves ``sys.modules``
    if it is still there) and answers from it, so nothing changes but when that module is
    imported.  ``attrs``: attributes it holds itself (other stand-ins, deferred functions).
    It is no package: a submodule of it cannot be imported while it stands in."""

    _lock = threading.RLock()

    def __init__(self, name: str, **attrs) -> None:
        super().__init__(name)
        self.__dict__.update(attrs)

    def __getattr__(self, name: str):
        if name == "__path__":
            # asked by every ``from <module> import x``: a stand-in is no package
            raise AttributeError(name)
        with self._lock:
            if sys.modules.get(self.__name__) is self:
                del sys.modules[self.__name__]
            real = importlib.import_module(self.__name__)
        return getattr(real, name)


def _deferred_function(module: str, name: str):
    """A function that imports ``module`` at its first call and calls its ``name``."""

    def call(*args, **kwargs):
        return getattr(importlib.import_module(module), name)(*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"``{module}.{name}``, imported at its first call."
    return call


_TOPPRA_LOCK = threading.Lock()


def _import_toppra():
    """``toppra``, imported without the modules it imports but tmkit never uses: ``matplotlib``
    and its ``pyplot`` (toppra imports pyplot at its top for plotting methods; 0.3-0.6 s of a
    planning process's start) and ``scipy.optimize`` (``scipy.interpolate``, whose splines toppra
    uses, imports it for ``minimize_scalar``, which only its smoothing splines call; 0.2-0.4 s).
    While toppra is imported, :class:`_Deferred` stand-ins take their places in ``sys.modules``
    (only for modules not imported yet); afterwards they leave it, so a later import (a render)
    gets the real modules, and toppra's references to them import the real ones when used."""
    if "toppra" in sys.modules:
        import toppra  # waits for another thread's import of it to finish

        return toppra
    with _TOPPRA_LOCK:
        if "toppra" in sys.modules:  # imported by the thread that held the lock
            import toppra

            return toppra
        standins: dict[str, types.ModuleType] = {}
        if "matplotlib.pyplot" not in sys.modules:
            standins["matplotlib.pyplot"] = _Deferred("matplotlib.pyplot")
            if "matplotlib" not in sys.modules:
                standins["matplotlib"] = _Deferred("matplotlib", pyplot=standins["matplotlib.pyplot"])
        if "scipy.optimize" not in sys.modules and "scipy.interpolate" not in sys.modules:
            standins["scipy.optimize"] = _Deferred(
                "scipy.optimize", minimize_scalar=_deferred_function("scipy.optimize", "minimize_scalar")
            )
        for name, mod in standins.items():
            sys.modules.setdefault(name, mod)
        try:
            import toppra
        finally:
            with _Deferred._lock:
                for name, mod in standins.items():
                    if sys.modules.get(name) is mod:
                        del sys.modules[name]
    return toppra


def _toppra_stretch(
    pts: np.ndarray,
    lim: Limits,
    grid_min: int = _GRID,
    smooth: float = 3.0,
    shape: bool = True,
    ramp_start: bool = False,
    ramp_end: bool = False,
):
    """TOPP-RA on the spline through ``pts`` (>= 3 points): (waypoint times, velocities,
    accelerations, duration).  ``shape=False``: TOPP-RA's own profile (the benchmark's
    reference; only its duration is meaningful).  ``ramp_start``/``ramp_end``: zero acceleration
    at that end (an interior stop, shared with the next stretch); else the motion starts (ends)
    at rest with TOPP-RA's acceleration."""
    ta = _import_toppra()
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    ss = ss / ss[-1]  # normalised arc length
    path = ta.SplineInterpolator(ss, pts, bc_type="natural")
    per = max(1, int(math.ceil(grid_min / (len(pts) - 1))))
    grid = np.concatenate([np.linspace(ss[j], ss[j + 1], per + 1)[:-1] for j in range(len(pts) - 1)] + [[1.0]])
    wp_idx = np.arange(len(pts)) * per
    vlim = np.stack([-lim.velocity, lim.velocity], axis=1)
    alim = np.stack([-lim.acceleration, lim.acceleration], axis=1)
    cons = [
        constraint.JointVelocityConstraint(vlim),
        constraint.JointAccelerationConstraint(alim, discretization_scheme=constraint.DiscretizationType.Collocation),
    ]
    inst = algo.TOPPRA(cons, path, gridpoints=grid, solver_wrapper="seidel")
    sdd, sd, _ = inst.compute_parameterization(0.0, 0.0)
    if sd is None or not np.isfinite(sd).all() or not np.isfinite(sdd).all():
        raise TimingError("TOPP-RA found no parameterization (limits too tight for the path?)")
    x = np.maximum(sd, 0.0) ** 2  # path speed squared: piecewise linear, slopes 2*sdd within bounds
    ds = np.diff(grid)
    if not shape:
        vs = np.sqrt(x[:-1]) + np.sqrt(x[1:])
        return None, None, None, float(np.sum(2 * ds / vs))
    # Shape the profile so that polynomials through the waypoints alone can follow it.  Every
    # operation keeps the slopes of x within the acceleration bounds and x below the optimum:
    # (1) the lower envelope with its moving average rounds sharp velocity peaks;
    # (2) the profile shifted by a quarter of the first (last) segment: the first segment then
    #     ramps the acceleration up linearly from rest (3/4 of the speed squared at its end,
    #     duration 3 * length / speed), likewise down in the last one.
    h = max(2, int(smooth * per))
    if len(x) > 2 * h + 1:
        pad = np.concatenate([np.full(h, x[0]), x, np.full(h, x[-1])])
        cs = np.concatenate([[0.0], np.cumsum(pad)])
        x = np.minimum(x, (cs[2 * h + 1 :] - cs[: -2 * h - 1]) / (2 * h + 1))
    if ramp_start:
        x = np.minimum(x, np.interp(grid - 0.25 * (ss[1] - ss[0]), grid, x, left=0.0))
    if ramp_end:
        x = np.minimum(x, np.interp(grid + 0.25 * (ss[-1] - ss[-2]), grid, x, right=0.0))
    x[0] = x[-1] = 0.0
    sd = np.sqrt(x)
    sdd = np.diff(x) / (2 * ds)
    vs = sd[:-1] + sd[1:]
    lo, hi = wp_idx[1], wp_idx[-2]
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(vs > 0, 2 * ds / vs, np.sqrt(2 * ds / np.maximum(np.abs(sdd), 1e-12)))
    if ramp_start:
        dt[:lo] = 0.0
    if ramp_end:
        dt[hi:] = 0.0
    tg = np.concatenate([[0.0], np.cumsum(dt)])
    tw = tg[wp_idx].copy()
    if ramp_start:
        tw[1:] += 3 * (ss[1] - ss[0]) / sd[lo]
    if ramp_end:
        tw[-1] = tw[-2] + 3 * (ss[-1] - ss[-2]) / sd[hi]
    s_w = grid[wp_idx]
    d1 = path(s_w, 1)
    d2 = path(s_w, 2)
    # the acceleration at a waypoint: average of the two adjacent grid intervals
    sdd_r = np.concatenate([sdd, [sdd[-1]]])[wp_idx]
    sdd_l = np.concatenate([[sdd[0]], sdd])[wp_idx]
    sdd_w = 0.5 * (sdd_r + sdd_l)
    sdd_w[0], sdd_w[-1] = sdd_r[0], sdd_l[-1]
    if ramp_start:
        sdd_w[1] = sdd_r[1]  # the ramp ends at full acceleration
    if ramp_end:
        sdd_w[-2] = sdd_l[-2]
    sd_w = sd[wp_idx]
    v = d1 * sd_w[:, None]
    a = d2 * (sd_w**2)[:, None] + d1 * sdd_w[:, None]
    v[0] = v[-1] = 0.0
    if ramp_start:  # at rest at interior stops: no acceleration jump between stretches
        a[0] = 0.0
    if ramp_end:
        a[-1] = 0.0
    return tw, v, a, float(tw[-1])


def _deviation(interp: Interpolation, w: np.ndarray, j: int, m: int) -> float:
    _, q, _, _ = interp.segment_samples(j, m)
    a, b = w[j], w[j + 1]
    d = b - a
    dd = float(np.dot(d, d))
    u = np.clip((q - a) @ d / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(q))
    return float(np.max(np.linalg.norm(q - a - u[:, None] * d, axis=1)))


def time_waypoints(
    waypoints: np.ndarray,
    limits: Limits,
    tolerance: float = DEFAULT_TOLERANCE,
    corner_angle: float = DEFAULT_CORNER_ANGLE,
    valid: Valid | None = None,
    stops: set[int] | None = None,
    strict: bool = True,
    valid_resolution: float = defaults.CHECK_RESOLUTION,
) -> TimedWaypoints:
    """Time ``waypoints`` ``(n, k)`` under ``limits`` (see the module docstring).

    ``valid(j, q)`` gets segment j's densely sampled configurations ``(m, k)``, no
    coordinate moving more than ``valid_resolution`` between samples, and returns
    whether they are acceptable (e.g. collision-free).  ``stops``:
    waypoint indices where the motion must be at rest (ends are always stops).
    Raises :class:`TimingError` naming the problem (bad shapes, a segment that is
    invalid even as the straight line; with ``strict=False`` such a segment is kept
    as the straight line, for a caller that checks the polyline itself).
    """
    w = np.asarray(waypoints, dtype=np.float64)
    if w.ndim != 2 or w.shape[0] < 1:
        raise TimingError(f"waypoints must be an (n, k) array with n >= 1, got shape {w.shape}")
    n, k = w.shape
    if len(limits.velocity) != k:
        raise TimingError(f"limits are for {len(limits.velocity)} joints, waypoints have {k}")
    if not np.isfinite(w).all():
        raise TimingError("waypoints must be finite")
    if not (tolerance > 0 and math.isfinite(tolerance)):
        raise TimingError(f"tolerance must be positive, got {tolerance}")
    if n == 1:
        z = np.zeros((1, k))
        return TimedWaypoints(w, np.zeros(1), z, z.copy(), (0,))
    seglen = np.linalg.norm(np.diff(w, axis=0), axis=1)
    stop = {0, n - 1} | set(stops or ())
    for j in np.flatnonzero(seglen == 0):
        stop |= {int(j), int(j) + 1}
    stop |= {int(i) for i in np.flatnonzero(_turn_angles(w) > corner_angle)}
    checked_straight: set[int] = set()
    for _ in range(n + 2):
        times, V, A = _fit(w, sorted(stop), limits, seglen)
        interp = Interpolation(times, w, V, A)
        bad: set[int] = set()
        for j in range(n - 1):
            straight = j in stop and (j + 1) in stop
            if not straight and _deviation(interp, w, j, SAMPLES_PER_SEGMENT) > tolerance:
                bad.add(j)
                continue
            if valid is not None and not (straight and j in checked_straight):
                dense = _segment_dense(interp, j, valid_resolution)
                if not valid(j, dense):
                    if straight:
                        if strict:
                            raise TimingError(f"segment {j} -> {j + 1} is invalid even as the straight line")
                        checked_straight.add(j)  # left to the caller's own check of the path
                        continue
                    bad.add(j)
                elif straight:
                    checked_straight.add(j)
        if not bad:
            return TimedWaypoints(w, times, V, A, tuple(sorted(stop)))
        for j in bad:
            stop |= {j, j + 1}
    raise TimingError("timing did not converge")  # pragma: no cover - each round adds stops


def _segment_dense(interp: Interpolation, j: int, resolution: float) -> np.ndarray:
    T = interp.segment_duration(j)
    travel = float(np.max(interp.speed_bound(j))) * T
    m = max(1, int(math.ceil(travel / resolution)))
    _, q, _, _ = interp.segment_samples(j, m)
    return q


def _fit(w: np.ndarray, stops: list[int], lim: Limits, seglen: np.ndarray):
    n, k = w.shape
    times = np.zeros(n)
    V = np.zeros((n, k))
    A = np.zeros((n, k))
    for s0, s1 in itertools.pairwise(stops):
        pts = w[s0 : s1 + 1]
        if s1 - s0 == 1:
            T = HOLD_TIME if seglen[s0] == 0 else _straight(w[s0], w[s1], lim)
            times[s1] = times[s0] + T
            continue
        t, v, a, _ = _toppra_stretch(pts, lim, ramp_start=s0 != 0, ramp_end=s1 != n - 1)
        # uniform slow-down until the quintic segments respect the limits
        interp = Interpolation(t, pts, v, a)
        r = 0.0
        for j in range(s1 - s0):
            _, _, qd, qdd = interp.segment_samples(j, SAMPLES_PER_SEGMENT)
            r = max(
                r, float(np.max(np.abs(qd) / lim.velocity)), math.sqrt(float(np.max(np.abs(qdd) / lim.acceleration)))
            )
        c = max(1.0, r / _MARGIN)
        times[s0 : s1 + 1] = times[s0] + t * c
        V[s0 : s1 + 1] = v / c
        A[s0 : s1 + 1] = a / (c * c)
    return times, V, A


def toppra_duration(
    waypoints: np.ndarray, limits: Limits, stops: tuple[int, ...] | None = None, grid: int = 2000
) -> float:
    """TOPP-RA's time-optimal duration of the same geometric path (the spline through the
    waypoints of each stretch between ``stops``, at rest at stops) on a fine grid: the reference
    the benchmark compares :func:`time_waypoints` with."""
    w = np.asarray(waypoints, dtype=np.float64)
    n = len(w)
    st = sorted(set(stops or ()) | {0, n - 1})
    total = 0.0
    for s0, s1 in itertools.pairwise(st):
        pts = w[s0 : s1 + 1]
        if np.linalg.norm(pts[-1] - pts[0]) == 0 and len(pts) == 2:
            continue
        if len(pts) == 2:  # a straight line: TOPP-RA on the line through a midpoint
            pts = np.stack([pts[0], 0.5 * (pts[0] + pts[1]), pts[1]])
        total += _toppra_stretch(pts, limits, grid_min=grid, shape=False)[3]
    return total


def densify(waypoints: np.ndarray, max_step: float, min_pieces: int = 1, end_step: float | None = None) -> np.ndarray:
    """The polyline through ``waypoints`` with points inserted on it (the original waypoints
    are kept): no joint moves more than ``max_step`` between consecutive points, each original
    segment is cut into at least ``min_pieces`` pieces, and with ``end_step`` a point is put that
    far (largest joint step) from both ends of each original segment (short segments next to
    corners, where the motion stops, make the stops cheap)."""
    w = np.asarray(waypoints, dtype=np.float64)
    if not (max_step > 0 and math.isfinite(max_step)):
        raise ValueError(f"max_step must be positive, got {max_step}")
    out = [w[:1]]
    for a, b in itertools.pairwise(w):
        d = float(np.max(np.abs(b - a)))
        m = max(int(min_pieces), int(math.ceil(d / max_step - 1e-12)), 1)
        s = np.arange(1, m + 1) / m
        if end_step is not None and d > 4 * end_step and m > 1:
            e = end_step / d
            s = np.concatenate([[e], s[s > e][:-1][s[s > e][:-1] < 1 - e], [1 - e, 1.0]])
        seg = a + s[:, None] * (b - a)
        seg[-1] = b
        if d == 0.0:
            seg = b[None, :]
        out.append(seg)
    return np.concatenate(out)


def time_motion(
    motion,
    limits: Limits,
    tolerance: float = DEFAULT_TOLERANCE,
    valid: Valid | None = None,
    max_step: float | None = None,
    min_pieces: int = 4,
    end_step: float | None = None,
    strict: bool = True,
    stops: set[int] | None = None,
):
    """``motion`` (a :class:`~tmkit_planner.planfile.MotionPlan`) timed by :func:`time_waypoints`,
    as a timed MotionPlan (times in whole nanoseconds, as messages carry them).

    ``max_step``: first insert points on the polyline so that no joint moves more
    than this between waypoints, at least ``min_pieces`` per segment and ``end_step``
    (default ``max_step / 25``) from each end of a segment (:func:`densify`); the result's waypoints are then
    the plan's waypoints everywhere (plan file, messages, execution).  ``stops``:
    indices of (the densified) waypoints where the motion must be at rest.
    """
    w = (
        motion.waypoints
        if max_step is None
        else densify(motion.waypoints, max_step, min_pieces, max_step / 25 if end_step is None else end_step)
    )
    tw = time_waypoints(w, limits, tolerance=tolerance, valid=valid, strict=strict, stops=stops)
    t = np.round(tw.times * 1e9) / 1e9
    return MotionPlan(motion.variables, w, t, tw.velocities, tw.accelerations)
