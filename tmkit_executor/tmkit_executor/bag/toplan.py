"""Rebuild a TMKit plan file from a recorded execution: :func:`bag_to_plan`.

From the events and joint states of a run (:func:`~.execution.read_execution`):

* the plan starts with a start header (a one-waypoint motion over every recorded
  joint, as ``tmkit plan`` writes one, :mod:`tmkit_planner.planfile.start`): the
  first recorded configuration;
* every ``ActionEvent`` with status STARTED becomes an action op, every ``Reparent``
  event a reparent op, in the order of their stamps (FINISHED and FAILED events
  only separate motions);
* the JointStates between two consecutive events become one motion plan (or several:
  see "Motions of their own joints") over the
  joints that moved anywhere in the recording (or a given ``joints`` list), reduced to
  the waypoints needed to stay within ``tolerance`` of every recorded state
  (:func:`simplify`); stretches with no motion are dropped.  The plan is timed: each
  waypoint keeps its recorded time (from the stretch's first state; ``timed=False``
  drops the times), so replaying the plan reproduces the recorded motion within the
  tolerance (linear interpolation between the kept points), and the plan file written
  from it holds the same waypoints.

Where motions join
------------------
An executor stamps an event with the time of the state the robot is at when it
happens: the last state of the motion before it (:mod:`tmkit_executor.stream`), so
that state and the event carry the same stamp.  That state is where one motion ends
and the next begins, so it belongs to both stretches: a stretch runs from the last
state stamped at or before its opening event to the last state stamped at or before
its closing event (:func:`boundary_indices`), and consecutive motions share their
joining state exactly.  (Assigning it to one side only made the earlier motion end one
tick short of where the robot stopped, a jump of about 1e-5 rad at the next motion.)
Stamps are whole nanoseconds: the executor rounds the state's time and the event's
time to nanoseconds separately, so "at or before" allows :data:`STAMP_ROUNDING_NS`.
A motion that begins after a dropped stretch (the robot held still, within
``tolerance``) starts where the previous motion ended.

Motions of their own joints
---------------------------
A plan may move different joints in consecutive motions with no event between them (the
arm's approach, then the fingers closing before the reparent).  A stretch is cut where the
joints that move change to a disjoint set (:func:`joint_runs`): each part becomes a motion
over the joints it moves, as the plan had it.  Motions whose joints overlap (an arm motion
in which one joint rests for a while) stay one; a stretch that is not cut keeps every joint
that moved in the recording.

The reduction (:func:`simplify`, :func:`build_plan`) works on numpy arrays.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence

import numpy as np

from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent

from .execution import ACTION_STARTED, Event, JointSamples, read_execution

__all__ = [
    "DEFAULT_TOLERANCE",
    "STAMP_ROUNDING_NS",
    "bag_to_plan",
    "boundary_indices",
    "build_plan",
    "joint_runs",
    "moving_joints",
    "segment_deviation",
    "simplify",
]

#: default waypoint tolerance, rad (or m for prismatic joints)
DEFAULT_TOLERANCE = 1e-4
#: a state stamped at most this much after an event is at the event (stamps are rounded to ns)
STAMP_ROUNDING_NS = 1


def segment_deviation(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest per-joint deviation of each point from the straight segment ``a``-``b``.

    Each point is projected (Euclidean, clamped to the segment) and the deviation is
    the max-norm of the residual, so a tolerance reads as "every joint within tol".
    """
    d = b - a
    dd = float(d @ d)
    rel = points - a
    if dd == 0.0:
        return np.abs(rel).max(axis=1)
    s = np.clip(rel @ d / dd, 0.0, 1.0)
    return np.abs(rel - s[:, None] * d).max(axis=1)


def simplify(points: np.ndarray, tolerance: float = DEFAULT_TOLERANCE) -> np.ndarray:
    """Indices of the waypoints to keep so that the polyline through them stays within
    ``tolerance`` of every point (Douglas-Peucker in joint space, vectorized per span).

    The first and last points are always kept; the result is sorted.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = len(pts)
    if n <= 2:
        return np.arange(n)
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        dev = segment_deviation(pts[i + 1 : j], pts[i], pts[j])
        k = int(np.argmax(dev))
        if dev[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return np.flatnonzero(keep)


def moving_joints(samples: JointSamples, tolerance: float = DEFAULT_TOLERANCE) -> tuple[str, ...]:
    """Names of the joints whose position range exceeds ``tolerance``, in stream order."""
    if len(samples.times) == 0:
        return ()
    span = samples.positions.max(axis=0) - samples.positions.min(axis=0)
    return tuple(n for n, s in zip(samples.names, span, strict=True) if s > tolerance)


#: a joint whose value changes by more than this between two states moves (the executor
#: streams the joints a motion does not move bit for bit unchanged)
MOVE_EPS = 1e-12


def joint_runs(seg: np.ndarray) -> list[tuple[int, int, np.ndarray]]:
    """Cut the states ``seg`` ``(n, k)`` where the moving joints change to a disjoint set:
    ``(first, last, columns)`` per part (``last`` shared with the next part's ``first``);
    one part over every column when nothing cuts it."""
    steps = np.abs(np.diff(seg, axis=0)) > MOVE_EPS  # (n - 1, k): which joints move in each step
    runs: list[tuple[int, int, np.ndarray]] = []
    first, union = 0, np.zeros(seg.shape[1], dtype=bool)
    for i, moving in enumerate(steps):
        if not moving.any():
            continue  # held still: part of the run it is in
        if union.any() and not (moving & union).any():
            end = int(np.flatnonzero(steps[:i].any(axis=1))[-1]) + 1  # where the run's last move ended
            runs.append((first, end, np.flatnonzero(union)))
            first, union = end, np.zeros_like(union)
        union |= moving
    if not runs:
        return [(0, len(seg) - 1, np.arange(seg.shape[1]))]
    runs.append((first, len(seg) - 1, np.flatnonzero(union)))
    return runs


def boundary_indices(times: np.ndarray, event_times: np.ndarray) -> np.ndarray:
    """For each event time, the index of the state the robot was at when it happened.

    That is the last state stamped at or before the event (within
    :data:`STAMP_ROUNDING_NS`); 0 when every state is later (an event before the first
    state).  ``times`` must be sorted.
    """
    t = np.asarray(times, dtype=np.int64)
    e = np.asarray(event_times, dtype=np.int64)
    return np.maximum(np.searchsorted(t, e + STAMP_ROUNDING_NS, side="right") - 1, 0)


def build_plan(
    events: Sequence[Event],
    samples: JointSamples,
    *,
    joints: Sequence[str] | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    timed: bool = True,
    start_header: bool = True,
) -> Plan:
    """Turn events and joint samples (both time-stamped) into a plan; see the module doc.

    ``start_header=False`` leaves the start header out.
    """
    if joints:
        missing = [j for j in joints if j not in samples.names]
        if missing:
            raise ValueError(f"joints not in the recorded states: {', '.join(missing)}")
        names = tuple(joints)
    else:
        names = moving_joints(samples, tolerance)
    order = np.argsort(samples.times, kind="stable")
    t, full = samples.times[order], samples.positions[order]
    cols = [samples.names.index(n) for n in names]
    q = full[:, cols] if cols else np.zeros((len(t), 0))
    evs = sorted(events, key=lambda e: (e.time_ns, e.op_index))
    plan = Plan()
    if len(t) == 0:
        for ev in evs:
            _append_event(plan, ev)
        return plan
    # the state at each event: where the stretch before it ends and the one after it begins
    at = boundary_indices(t, np.array([e.time_ns for e in evs], dtype=np.int64)).tolist()
    if start_header:
        plan.append(MotionPlan(samples.names, full[:1]))
    # stretch k runs from the state at event k-1 to the state at event k (both included)
    los = [0, *at]
    his = [*at, len(t) - 1]
    last_end: np.ndarray | None = q[0].copy()

    def add_motion(lo: int, hi: int) -> None:
        nonlocal last_end
        if hi <= lo or not names:
            return
        seg = q[lo : hi + 1].copy()
        if np.abs(seg - seg[0]).max() <= tolerance:
            return  # no motion here
        if last_end is not None and np.abs(seg[0] - last_end).max() <= tolerance:
            seg[0] = last_end  # held still in between (within tolerance): start where the robot was
        last_end = seg[-1].copy()
        for a, b, cols in joint_runs(seg):
            part = seg[a : b + 1][:, cols]
            keep = simplify(part, tolerance)
            times = None
            if timed and len(keep) > 1:
                ts = t[lo + a : lo + b + 1][keep]
                if np.all(np.diff(ts) > 0):  # recorded times of the kept states, from the first
                    times = (ts - ts[0]) / 1e9
            plan.append(MotionPlan(tuple(names[c] for c in cols), part[keep], times))

    for k, ev in enumerate(evs):
        add_motion(los[k], his[k])
        _append_event(plan, ev)
    add_motion(los[-1], his[-1])
    return plan


def _append_event(plan: Plan, ev: Event) -> None:
    if ev.kind == "action":
        if ev.status == ACTION_STARTED:
            plan.append(Action(ev.text))
    elif ev.kind == "reparent":
        plan.append(Reparent(ev.frame, ev.new_parent))
    else:
        raise ValueError(f"unknown event kind {ev.kind!r}")


def bag_to_plan(
    path: str | os.PathLike[str],
    *,
    joints: Iterable[str] | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    joint_topic: str = "/joint_states",
    action_topic: str = "/tmkit/action",
    reparent_topic: str = "/tmkit/reparent",
    timed: bool = True,
    start_header: bool = True,
) -> Plan:
    """The plan a recorded execution carried out (see the module doc)."""
    ex = read_execution(path, joint_topic=joint_topic, action_topic=action_topic, reparent_topic=reparent_topic)
    samples = ex.samples or JointSamples(np.zeros(0, dtype=np.int64), (), np.zeros((0, 0)))
    jl = list(joints) if joints is not None else None
    if jl and ex.samples is None:
        raise ValueError(f"{path}: no {joint_topic} messages in the bag")
    return build_plan(ex.events, samples, joints=jl, tolerance=tolerance, timed=timed, start_header=start_header)
