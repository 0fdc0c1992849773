"""Rebuild a TMKit plan file from a recorded execution.

An executor streams a plan as ``sensor_msgs/JointState`` messages and marks its ops
with ``tmkit_msgs/ActionEvent`` and ``tmkit_msgs/Reparent`` events.  From a bag of
such a run, :func:`bag_to_plan` gives back a :class:`~tmkit_planner.planfile.Plan`:

* every ``ActionEvent`` with status STARTED becomes an action op, every ``Reparent``
  event a reparent op, in the order of their stamps (FINISHED and FAILED events
  only separate motions);
* the JointStates between two consecutive events become one motion plan over the
  joints that moved anywhere in the recording (or a given ``joints`` list), reduced to
  the waypoints needed to stay within ``tolerance`` of every recorded state
  (:func:`simplify`); stretches with no motion are dropped.  The plan is timed: each
  waypoint keeps its recorded time (from the stretch's first state; ``timed=False``
  drops the times), so replaying the plan reproduces the recorded motion within the
  tolerance (linear interpolation between the kept points), and the plan file written
  from it holds the same waypoints.

Message times are the header stamps (the executor stamps states and events with one
clock); when a bag has unstamped messages the receive times are used instead.  The
reduction (:func:`simplify`, :func:`build_plan`) is ROS-free and works on numpy
arrays; decoding uses ``rclpy.serialization`` (no DDS involved).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent

__all__ = [
    "DEFAULT_TOLERANCE",
    "Event",
    "JointSamples",
    "bag_to_plan",
    "build_plan",
    "moving_joints",
    "read_execution",
    "segment_deviation",
    "simplify",
]

#: default waypoint tolerance, rad (or m for prismatic joints)
DEFAULT_TOLERANCE = 1e-4

ACTION_STARTED, ACTION_FINISHED, ACTION_FAILED = 0, 1, 2


@dataclass(frozen=True, slots=True)
class Event:
    """An execution event: ``kind`` is ``"action"`` (with ``status``) or ``"reparent"``."""

    time_ns: int
    kind: str
    op_index: int
    text: str = ""
    frame: str = ""
    new_parent: str = ""
    status: int = ACTION_STARTED


@dataclass
class JointSamples:
    """Recorded joint states: times (ns, shape (n,)), names, positions (n, len(names))."""

    times: np.ndarray
    names: tuple[str, ...]
    positions: np.ndarray

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=np.int64).reshape(-1)
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(len(self.times), len(self.names))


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


def build_plan(
    events: Sequence[Event],
    samples: JointSamples,
    *,
    joints: Sequence[str] | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    timed: bool = True,
) -> Plan:
    """Turn events and joint samples (both time-stamped) into a plan; see the module doc."""
    if joints:
        missing = [j for j in joints if j not in samples.names]
        if missing:
            raise ValueError(f"joints not in the recorded states: {', '.join(missing)}")
        names = tuple(joints)
    else:
        names = moving_joints(samples, tolerance)
    cols = [samples.names.index(n) for n in names]
    q = samples.positions[:, cols] if cols else np.zeros((len(samples.times), 0))
    order = np.argsort(samples.times, kind="stable")
    t, q = samples.times[order], q[order]
    evs = sorted(events, key=lambda e: (e.time_ns, e.op_index))
    # states strictly before event k's time belong to the segment ending at event k
    bounds = np.searchsorted(t, np.array([e.time_ns for e in evs], dtype=np.int64), side="left")
    edges = [0, *bounds.tolist(), len(t)]
    plan = Plan()

    def add_motion(lo: int, hi: int) -> None:
        if hi <= lo or not names:
            return
        seg = q[lo:hi]
        if np.abs(seg - seg[0]).max() <= tolerance:
            return  # no motion here
        keep = simplify(seg, tolerance)
        times = None
        if timed and len(keep) > 1:
            ts = t[lo:hi][keep]
            if np.all(np.diff(ts) > 0):  # recorded times of the kept states, from the first
                times = (ts - ts[0]) / 1e9
        plan.append(MotionPlan(names, seg[keep], times))

    for k, ev in enumerate(evs):
        add_motion(edges[k], edges[k + 1])
        if ev.kind == "action":
            if ev.status == ACTION_STARTED:
                plan.append(Action(ev.text))
        elif ev.kind == "reparent":
            plan.append(Reparent(ev.frame, ev.new_parent))
        else:
            raise ValueError(f"unknown event kind {ev.kind!r}")
    add_motion(edges[-2], edges[-1])
    return plan


# --------------------------------------------------------------------------- reading a bag


def _stamp_ns(header: object) -> int:
    st = header.stamp  # type: ignore[attr-defined]
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


@dataclass
class Execution:
    """What a bag holds about one execution."""

    events: list[Event] = field(default_factory=list)
    samples: JointSamples | None = None
    used_stamps: bool = True


def read_execution(
    path: str | os.PathLike[str],
    *,
    joint_topic: str = "/joint_states",
    action_topic: str = "/tmkit/action",
    reparent_topic: str = "/tmkit/reparent",
) -> Execution:
    """Decode the joint states and events of a bag (``rclpy.serialization``)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from tmkit_executor.bagio import read_messages
    from tmkit_msgs.msg import ActionEvent
    from tmkit_msgs.msg import Reparent as ReparentMsg

    raw_events: list[tuple[int, int, Event]] = []
    stamps: list[int] = []
    recv: list[int] = []
    rows: list[np.ndarray] = []
    names: tuple[str, ...] | None = None
    index: dict[tuple[str, ...], list[int]] = {}
    for m in read_messages(path, [joint_topic, action_topic, reparent_topic]):
        if m.topic == joint_topic:
            js = deserialize_message(m.data, JointState)
            n = tuple(js.name)
            pos = np.asarray(js.position, dtype=np.float64)
            if len(pos) != len(n):
                continue  # a state without positions for every name cannot be used
            if names is None:
                names = n
            if n != names:
                cols = index.get(n)
                if cols is None:
                    if set(n) != set(names):
                        raise ValueError(f"{path}: joint states name different joints ({n} vs {names})")
                    cols = index[n] = [n.index(x) for x in names]
                pos = pos[cols]
            rows.append(pos)
            stamps.append(_stamp_ns(js.header))
            recv.append(m.timestamp_ns)
        elif m.topic == action_topic:
            a = deserialize_message(m.data, ActionEvent)
            ev = Event(_stamp_ns(a.header), "action", int(a.op_index), text=a.action, status=int(a.status))
            raw_events.append((ev.time_ns, m.timestamp_ns, ev))
        else:
            r = deserialize_message(m.data, ReparentMsg)
            ev = Event(_stamp_ns(r.header), "reparent", int(r.op_index), frame=r.frame, new_parent=r.new_parent)
            raw_events.append((ev.time_ns, m.timestamp_ns, ev))
    # header stamps unless a stream is entirely unstamped (a stream clock may start at 0)
    use_stamps = (not stamps or any(s > 0 for s in stamps)) and (not raw_events or any(e[0] > 0 for e in raw_events))
    events = [
        e if use_stamps else Event(r, e.kind, e.op_index, e.text, e.frame, e.new_parent, e.status)
        for _s, r, e in raw_events
    ]
    samples = None
    if names is not None:
        times = np.array(stamps if use_stamps else recv, dtype=np.int64)
        samples = JointSamples(times, names, np.vstack(rows))
    return Execution(events, samples, use_stamps)


def bag_to_plan(
    path: str | os.PathLike[str],
    *,
    joints: Iterable[str] | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    joint_topic: str = "/joint_states",
    action_topic: str = "/tmkit/action",
    reparent_topic: str = "/tmkit/reparent",
    timed: bool = True,
) -> Plan:
    """The plan a recorded execution carried out (see the module doc)."""
    ex = read_execution(path, joint_topic=joint_topic, action_topic=action_topic, reparent_topic=reparent_topic)
    samples = ex.samples or JointSamples(np.zeros(0, dtype=np.int64), (), np.zeros((0, 0)))
    jl = list(joints) if joints is not None else None
    if jl and ex.samples is None:
        raise ValueError(f"{path}: no {joint_topic} messages in the bag")
    return build_plan(ex.events, samples, joints=jl, tolerance=tolerance, timed=timed)
