"""Streaming a task-motion plan as a fixed-rate schedule of robot states (ROS-free).

Two parts, both free of ROS:

* :func:`build_schedule` turns a :class:`~tmkit_planner.planfile.Plan` (timed
  or not), a scene, a start configuration and a rate into a :class:`Schedule`:
  one full-robot state per tick (joint names and order from the model, joints a
  motion does not name hold their value, mimic joints follow their master) and
  the plan's events (action started/finished, reparents with the pose of the
  frame in its new parent) in plan order.  States are computed when asked for
  (lazily): a schedule's memory grows with the plan's points, never with its
  duration.
* :func:`run_stream` plays a schedule in real time: absolute monotonic
  deadlines (``t0 + k / rate``, no accumulated ``sleep(dt)`` drift), every state
  checked with :meth:`Checker.is_valid` before it is handed to a
  :class:`StreamSink` (a non-finite state is never handed on), events emitted
  between the states they separate, and cancellation seen within one period.

Timing model
------------
Tick ``k`` is at ``k / rate`` seconds after the stream start.  Each motion
occupies consecutive ticks: its first tick is the tick after the last tick of
the previous motion (the robot holds its state for one period at each
boundary) and is at the motion's first point; tick ``j`` of the motion is at
motion time ``min(j / rate, duration)``, so its last tick is exactly its last
point.  Between points the state follows ros2_control's
joint_trajectory_controller rule (:mod:`tmkit_planner.interp`: quintic,
cubic or linear by what the points carry):

* timed motions (``MotionPlan.times``, e.g. from a ``JointTrajectory``) keep
  their times (relative to their first point);
* untimed motions (plan files) are timed through their waypoints by
  :func:`tmkit_planner.timing.time_waypoints` under
  :func:`tmkit_planner.limits.joint_limits` times ``speed_scale``; a blend whose
  interpolation collides (checked at ``resolution``) follows the straight line.

An event that happens between motions is emitted before tick ``event.tick``
and is timed at ``event.time``, the time of the state the robot is at when it
happens (the last tick before it; 0 before the first tick).
"""

from __future__ import annotations

import bisect
import ctypes
import enum
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from tmkit_planner.checker import Checker, StateCheck
from tmkit_planner.interp import Interpolation
from tmkit_planner.limits import LimitError, joint_limits
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.scene import SceneModel, SceneState
from tmkit_planner.timing import DEFAULT_TOLERANCE, TimingError, time_waypoints
from tmkit_planner.walk import WalkError, walk

__all__ = [
    "DEFAULT_RATE",
    "MAX_TICKS",
    "EventKind",
    "MotionSpan",
    "PathCheck",
    "Schedule",
    "ScheduleError",
    "StreamEvent",
    "StreamProgress",
    "StreamResult",
    "StreamSink",
    "StreamStatus",
    "build_schedule",
    "check_schedule_path",
    "run_stream",
    "set_realtime_priority",
    "tick_offset_ns",
]

#: Default stream rate (Hz).
DEFAULT_RATE = 250.0
#: A schedule has at most this many ticks (about 46 days at 250 Hz); goals are also bounded by
#: :data:`tmkit_planner.trajcheck.MAX_TIME_FROM_START` before a schedule is built.
MAX_TICKS = 1_000_000_000
#: :attr:`StreamResult.lateness_ns` keeps the lateness of the first this many ticks.
MAX_LATENESS_SAMPLES = 250_000


class ScheduleError(ValueError):
    """A plan cannot be turned into a stream; the message names the op and the problem."""

    def __init__(self, op_index: int | None, message: str):
        self.op_index = op_index
        self.message = message
        super().__init__(message if op_index is None else f"op {op_index}: {message}")


class EventKind(enum.Enum):
    """What a :class:`StreamEvent` is."""

    ACTION_STARTED = "action_started"
    ACTION_FINISHED = "action_finished"
    REPARENT = "reparent"


@dataclass(frozen=True)
class StreamEvent:
    """A plan event at a boundary of the stream.

    ``tick``: emitted before the state of this tick (``len(schedule)`` for events
    after the last state).  ``time``: seconds from the stream start, the time of
    the state the robot is at when the event happens.  ``state_index`` indexes
    :attr:`Schedule.states`: the scene state after the event.  For reparents,
    ``pose`` is the frame's pose in ``new_parent`` as ``(x, y, z, qx, qy, qz, qw)``.
    """

    kind: EventKind
    op_index: int
    tick: int
    time: float
    state_index: int
    action: str = ""
    frame: str = ""
    new_parent: str = ""
    pose: tuple[float, ...] | None = None


@dataclass(frozen=True, eq=False)
class MotionSpan:
    """Where a motion op lies in the schedule, and how it moves.

    ``first_tick``/``last_tick``: its ticks; ``motion``: the timed motion that is
    streamed (the plan's own when it was timed; times from 0);
    ``interpolation``: its interpolation; ``indices``: configuration indices of
    its variables; ``q_base``: the full configuration before it;
    ``state_index``: its scene state (into :attr:`Schedule.states`).
    """

    op_index: int
    first_tick: int
    last_tick: int
    motion: MotionPlan
    interpolation: Interpolation
    indices: np.ndarray
    q_base: np.ndarray
    state_index: int
    rate: float
    #: mimic joints the motion does not name: (indices, masters, multipliers, offsets)
    mimic: tuple = (np.zeros(0, dtype=np.intp),) * 2 + (np.zeros(0),) * 2

    @property
    def n_ticks(self) -> int:
        return self.last_tick - self.first_tick + 1

    @property
    def duration(self) -> float:
        return self.interpolation.duration

    def local_time(self, tick: int) -> float:
        return min((tick - self.first_tick) / self.rate, self.duration)

    @property
    def waypoint_ticks(self) -> np.ndarray:
        """For each waypoint, the first tick at or after its time."""
        t = self.interpolation.times - self.interpolation.times[0]
        j = np.ceil(t * self.rate - 1e-9).astype(np.int64)
        return np.minimum(self.first_tick + j, self.last_tick)


class _Column:
    """One per-tick quantity of a schedule, computed on access (int, slice or index array)."""

    def __init__(self, schedule: Schedule, field_: int, width: int | None, dtype):
        self._s = schedule
        self._f = field_
        self._w = width
        self._dtype = dtype

    def __len__(self) -> int:
        return len(self._s)

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self._s),) if self._w is None else (len(self._s), self._w)

    def __getitem__(self, key):
        if isinstance(key, tuple):
            rows, rest = key[0], key[1:]
            base = np.asarray(self[rows])
            if isinstance(rows, (int, np.integer)):
                return base[rest]
            return base[(slice(None), *rest)]
        if isinstance(key, (int, np.integer)):
            k = int(key)
            if k < 0:
                k += len(self._s)
            if not 0 <= k < len(self._s):
                raise IndexError(f"tick {key} out of range 0..{len(self._s) - 1}")
            return self._s._tick(k)[self._f]
        if isinstance(key, slice):
            ks = range(*key.indices(len(self._s)))
        else:
            arr = np.asarray(key)
            if arr.dtype == bool:
                arr = np.flatnonzero(arr)
            ks = [int(k) + (len(self._s) if k < 0 else 0) for k in arr.reshape(-1)]
        vals = [self[int(k)] for k in ks]
        if not vals:
            return np.zeros((0,) if self._w is None else (0, self._w), dtype=self._dtype)
        return np.array(vals, dtype=self._dtype)

    def __array__(self, dtype=None, copy=None):
        a = self[slice(None)]
        return a if dtype is None else a.astype(dtype)

    def __iter__(self):
        for k in range(len(self._s)):
            yield self[k]


@dataclass(eq=False)
class Schedule:
    """The ticks and events of one plan at one rate (see the module docstring).

    Per tick ``k`` (lazy columns of length ``len(self)``; index them with an int,
    a slice or an index array): ``positions[k]`` and ``velocities[k]`` (full
    robot, order :attr:`joint_names`), ``op_index[k]`` (the motion op),
    ``waypoint_index[k]`` (the last waypoint of that motion at or before the
    tick), ``at_waypoint[k]`` (the tick is exactly at a waypoint's time) and
    ``state_index[k]`` (scene state, into :attr:`states`).
    """

    rate: float
    joint_names: tuple[str, ...]
    states: list[SceneState]
    events: list[StreamEvent]
    motions: list[MotionSpan]
    start_q: np.ndarray
    final_q: np.ndarray
    n_ops: int
    op_actions: list[str] = field(default_factory=list)
    scene: SceneModel | None = None

    def __post_init__(self) -> None:
        self._firsts = [m.first_tick for m in self.motions]
        self._n = self.motions[-1].last_tick + 1 if self.motions else 0
        self._cache: tuple[int, tuple] | None = None
        nq = len(self.joint_names)
        self.positions = _Column(self, 0, nq, np.float64)
        self.velocities = _Column(self, 1, nq, np.float64)
        self.op_index = _Column(self, 2, None, np.int32)
        self.waypoint_index = _Column(self, 3, None, np.int32)
        self.at_waypoint = _Column(self, 4, None, bool)
        self.state_index = _Column(self, 5, None, np.int32)

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    def __len__(self) -> int:
        return self._n

    @property
    def duration(self) -> float:
        """Time of the last tick (s); 0 for plans without motions."""
        return max(len(self) - 1, 0) / self.rate

    @property
    def final_state(self) -> SceneState:
        return self.states[-1]

    def time(self, tick: int) -> float:
        """Time of tick ``tick`` in seconds from the stream start."""
        return tick / self.rate

    def action_of_op(self, op_index: int) -> str:
        """Text of the action being executed at op ``op_index`` (``""`` before any action)."""
        if not self.op_actions or op_index < 0:
            return ""
        return self.op_actions[min(op_index, len(self.op_actions) - 1)]

    def span_of_tick(self, k: int) -> MotionSpan:
        return self.motions[bisect.bisect_right(self._firsts, k) - 1]

    def _tick(self, k: int) -> tuple:
        c = self._cache
        if c is not None and c[0] == k:
            return c[1]
        m = self.span_of_tick(k)
        it = m.interpolation
        q_m, qd_m, wi, at = it.sample_at(it.times[0] + m.local_time(k))
        q = m.q_base.copy()
        q[m.indices] = q_m
        qd = np.zeros(q.shape[0])
        qd[m.indices] = qd_m
        mi, ma, mm, mo = m.mimic
        if len(mi):
            q[mi] = mm * q[ma] + mo
            qd[mi] = mm * qd[ma]
        out = (q, qd, m.op_index, wi, at, m.state_index)
        self._cache = (k, out)
        return out


def tick_offset_ns(tick: int, rate: float) -> int:
    """Nanoseconds from the stream start to tick ``tick`` (no accumulated rounding)."""
    return int(round(tick * 1e9 / rate))


def build_schedule(
    scene: SceneModel,
    plan: Plan,
    rate: float = DEFAULT_RATE,
    start_q: np.ndarray | None = None,
    start_state: SceneState | None = None,
    speed_scale: float = 1.0,
    checker: Checker | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    resolution: float | None = 0.01,
) -> Schedule:
    """The :class:`Schedule` of ``plan`` (see the module docstring).

    ``start_q`` (full configuration; default the scene's start) and
    ``start_state`` (default the scene's initial state) are where the plan
    begins.  Timed motions keep their timing; untimed ones are timed under the
    joint limits times ``speed_scale`` within ``tolerance`` of their polyline,
    blends checked for collisions at ``resolution`` (None: not checked).
    ``checker`` is used for reparent poses and those checks (a new one by default).

    Raises :class:`ScheduleError` naming the op for unknown joints, unknown or
    fixed frames, joints without limits, and a bad ``rate``/``speed_scale``.
    The streamed path is not checked here (:func:`check_schedule_path`).
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ScheduleError(None, f"rate must be a positive number of Hz, got {rate}")
    if not (math.isfinite(speed_scale) and 0 < speed_scale <= 1):
        raise ScheduleError(None, f"speed_scale must be in (0, 1], got {speed_scale}")
    checker = checker if checker is not None else Checker(scene)
    q = scene.start_q.copy() if start_q is None else scene.check_q(start_q).copy()
    st0 = scene.initial_state if start_state is None else start_state
    states: list[SceneState] = [st0]
    events: list[StreamEvent] = []
    motions: list[MotionSpan] = []
    n_ticks = 0
    action: tuple[int, str] | None = None
    op_actions: list[str] = []

    def event_time() -> float:
        return max(n_ticks - 1, 0) / rate

    def add_event(kind: EventKind, op: int, **kw) -> None:
        events.append(StreamEvent(kind, op, n_ticks, event_time(), len(states) - 1, **kw))

    try:
        for step in walk(scene, plan, q, st0, checker):
            i, op = step.index, step.op
            if isinstance(op, Action):
                if action is not None:
                    add_event(EventKind.ACTION_FINISHED, action[0], action=action[1])
                action = (i, op.text)
                add_event(EventKind.ACTION_STARTED, i, action=op.text)
            elif isinstance(op, Reparent):
                st = step.state_after
                states.append(st)
                add_event(
                    EventKind.REPARENT,
                    i,
                    action=action[1] if action else "",
                    frame=op.frame,
                    new_parent=op.new_parent,
                    pose=tuple(st.poses[st.index(op.frame)]),
                )
            elif isinstance(op, MotionPlan):
                timed = _streamed_motion(scene, step, speed_scale, checker, tolerance, resolution)
                it = (
                    Interpolation(timed.times, timed.waypoints, timed.velocities, timed.accelerations)
                    if timed.times is not None
                    else Interpolation(np.zeros(1), timed.waypoints[:1])
                )
                m = max(1, int(math.ceil(it.duration * rate - 1e-9)) + 1) if it.n_segments else 1
                if n_ticks + m > MAX_TICKS:
                    raise ScheduleError(i, f"the plan would stream more than {MAX_TICKS} states at {rate:g} Hz")
                named = set(step.indices.tolist())
                mims = [mm for mm in scene.mimics if mm.index not in named]
                mimic = (
                    np.array([mm.index for mm in mims], dtype=np.intp),
                    np.array([mm.master for mm in mims], dtype=np.intp),
                    np.array([mm.multiplier for mm in mims], dtype=np.float64),
                    np.array([mm.offset for mm in mims], dtype=np.float64),
                )
                motions.append(
                    MotionSpan(
                        i,
                        n_ticks,
                        n_ticks + m - 1,
                        timed,
                        it,
                        step.indices,
                        step.q_before.copy(),
                        len(states) - 1,
                        float(rate),
                        mimic,
                    )
                )
                n_ticks += m
            op_actions.append(action[1] if action else "")
            q = step.q_after
    except WalkError as e:
        raise ScheduleError(e.op_index, e.message) from None
    if action is not None:
        add_event(EventKind.ACTION_FINISHED, action[0], action=action[1])
    return Schedule(
        rate=float(rate),
        joint_names=scene.joint_names,
        states=states,
        events=events,
        motions=motions,
        start_q=(scene.start_q.copy() if start_q is None else np.array(start_q, dtype=np.float64)),
        final_q=np.array(q, dtype=np.float64),
        n_ops=len(plan.ops),
        op_actions=op_actions,
        scene=scene,
    )


def _streamed_motion(scene, step, speed_scale, checker, tolerance, resolution) -> MotionPlan:
    """The timed motion to stream for a walk step's motion (times from 0)."""
    op: MotionPlan = step.op
    if len(op) == 1:
        return op
    if op.times is not None:
        if op.times[0] == 0.0:
            return op
        return MotionPlan(op.variables, op.waypoints, op.times - op.times[0], op.velocities, op.accelerations)
    try:
        lim = joint_limits(scene, op.variables).scaled(speed_scale)
    except LimitError as e:
        raise ScheduleError(step.index, str(e)) from None
    valid = None
    if resolution is not None:

        def valid(j: int, q: np.ndarray) -> bool:
            full = scene.motion_states(op.variables, q, step.q_before)
            return checker.check_path(full, state=step.state_before, resolution=resolution).ok

    try:
        tw = time_waypoints(op.waypoints, lim, tolerance=tolerance, valid=valid, strict=False)
    except TimingError as e:
        raise ScheduleError(step.index, f"timing failed: {e}") from None
    return MotionPlan(op.variables, op.waypoints, tw.times, tw.velocities, tw.accelerations)


@dataclass(frozen=True)
class PathCheck:
    """Outcome of :func:`check_schedule_path`."""

    ok: bool
    op_index: int | None = None
    waypoint_index: int | None = None
    violations: list[str] = field(default_factory=list)
    states_checked: int = 0


def check_schedule_path(schedule: Schedule, checker: Checker, resolution: float) -> PathCheck:
    """Check every motion of ``schedule`` along its interpolation (the path the stream
    follows between ticks), no joint moving more than ``resolution`` between checked
    states; the first invalid state is reported with its op and segment."""
    scene = schedule.scene
    assert scene is not None
    total = 0
    for m in schedule.motions:
        st = schedule.states[m.state_index]
        for j, _, q in m.interpolation.iter_dense(resolution):
            full = scene.motion_states(m.motion.variables, q, m.q_base)
            mc = checker.check_path(full, state=st, resolution=resolution)
            total += mc.states_checked
            if not mc.ok:
                return PathCheck(
                    False, m.op_index, j, [f"between waypoints {j} and {j + 1}: {v}" for v in mc.violations], total
                )
    return PathCheck(True, states_checked=total)


# --------------------------------------------------------------------------- real-time loop


class StreamSink(Protocol):
    """Where :func:`run_stream` delivers states and events (e.g. ROS publishers, a list)."""

    def state(self, tick: int, q: np.ndarray, qd: np.ndarray, offset_ns: int) -> None:
        """Publish the state of tick ``tick``; ``offset_ns`` is its time from the stream start."""

    def event(self, event: StreamEvent, offset_ns: int) -> None:
        """Publish an event; ``offset_ns`` is ``event.time`` in nanoseconds."""


class StreamStatus(enum.Enum):
    DONE = "done"
    CANCELLED = "cancelled"
    VIOLATION = "violation"


@dataclass
class StreamProgress:
    """Live counters of a running stream (read from other threads for feedback)."""

    tick: int = 0
    ops_done: int = 0
    op_index: int = 0
    total_ticks: int = 0

    @property
    def fraction(self) -> float:
        return 1.0 if self.total_ticks == 0 else min(1.0, self.tick / self.total_ticks)


@dataclass
class StreamResult:
    """How a stream ended and how well it kept time.

    ``lateness_ns[k]``: publication time minus deadline of each published tick (the first
    :data:`MAX_LATENESS_SAMPLES`).
    ``missed_ticks``: ticks published more than one period after their deadline.
    On a violation, ``violation_tick`` is the tick whose state was invalid (not
    published) and ``violation`` names what is wrong.
    """

    status: StreamStatus
    ticks: int
    events: int
    ops_done: int
    checks: int
    missed_ticks: int
    lateness_ns: np.ndarray
    wall_s: float
    last_tick: int
    last_q: np.ndarray
    last_state: SceneState
    violation: StateCheck | None = None
    violation_tick: int | None = None
    check_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status is StreamStatus.DONE

    def jitter_percentile_us(self, p: float) -> float:
        """Percentile ``p`` of |lateness| in microseconds (0 without ticks)."""
        if self.lateness_ns.size == 0:
            return 0.0
        return float(np.percentile(np.abs(self.lateness_ns), p) / 1e3)


_PR_SET_TIMERSLACK = 29


def _tighten_timer_slack() -> None:
    """Ask Linux for 1 us timer slack on this thread (default 50 us); harmless elsewhere."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(1000), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


def set_realtime_priority(priority: int) -> str | None:
    """Run the calling thread under SCHED_FIFO at ``priority`` (1..99); 0 leaves it alone.

    Returns None on success (or for 0), else why it could not (e.g. no permission).
    """
    if priority <= 0:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (AttributeError, OSError, ValueError) as e:
        return f"cannot use SCHED_FIFO priority {priority}: {e}"
    return None


def run_stream(
    schedule: Schedule,
    sink: StreamSink,
    checker: Checker | None = None,
    cancel: threading.Event | None = None,
    progress: StreamProgress | None = None,
    lead_s: float = 0.002,
    clock: Callable[[], int] = time.monotonic_ns,
    on_start: Callable[[int], None] | None = None,
) -> StreamResult:
    """Play ``schedule`` in real time into ``sink``; blocks until done, cancelled or invalid.

    Tick ``k`` is published at ``t0 + k / rate`` on the monotonic clock, with
    ``t0`` = now + ``lead_s``; ``on_start(t0_ns)`` is called first.  Events are
    emitted right after the state before them.  With a ``checker`` every state
    is checked (``is_valid`` with the tick's scene state, then ``check`` to name
    the violation) before it is published; the first invalid state stops the
    stream unpublished.  ``cancel`` is polled before every tick, so a cancel
    takes effect within one period.
    """
    n = len(schedule)
    rate = schedule.rate
    period_ns = 1e9 / rate
    events = schedule.events
    states = schedule.states
    positions, velocities, state_index = schedule.positions, schedule.velocities, schedule.state_index
    motion_end = {m.last_tick: m.op_index for m in schedule.motions}  # one entry per motion op
    prog = progress if progress is not None else StreamProgress()
    prog.total_ticks = n
    lateness = np.zeros(min(n, MAX_LATENESS_SAMPLES), dtype=np.int64)  # bounded: memory never grows with duration
    ev_i = 0
    n_events = 0
    ops_done = 0
    checks = 0
    check_ns = 0
    missed = 0
    status = StreamStatus.DONE
    violation: StateCheck | None = None
    violation_tick: int | None = None
    last = -1
    _tighten_timer_slack()
    t0 = clock() + int(lead_s * 1e9)
    if on_start is not None:
        on_start(t0)
    wall0 = time.perf_counter()

    def emit_until(k: int) -> None:
        nonlocal ev_i, n_events, ops_done
        while ev_i < len(events) and events[ev_i].tick <= k:
            ev = events[ev_i]
            sink.event(ev, int(round(ev.time * 1e9)))
            ev_i += 1
            n_events += 1
            ops_done = max(ops_done, ev.op_index + 1)
            prog.ops_done = ops_done

    k = 0
    for k in range(n):
        emit_until(k)
        if cancel is not None and cancel.is_set():
            status = StreamStatus.CANCELLED
            break
        q = positions[k]
        qd = velocities[k]
        if not (np.isfinite(q).all() and np.isfinite(qd).all()):  # never published
            bad = [schedule.joint_names[j] for j in np.flatnonzero(~(np.isfinite(q) & np.isfinite(qd)))]
            violation = StateCheck(False, [f"non-finite position or velocity of {', '.join(bad)}"])
            violation_tick = k
            status = StreamStatus.VIOLATION
            break
        if checker is not None:
            c0 = clock()
            st = states[state_index[k]]
            ok = checker.is_valid(q, st)
            checks += 1
            check_ns += clock() - c0
            if not ok:
                violation = checker.check(q, st)
                if violation.ok:  # is_valid and check disagree only on exotic edge cases
                    violation = StateCheck(False, ["invalid state (no violation named on re-check)"])
                violation_tick = k
                status = StreamStatus.VIOLATION
                break
        deadline = t0 + int(round(k * period_ns))
        now = clock()
        if now < deadline:
            time.sleep((deadline - now) * 1e-9)
            now = clock()
        late = now - deadline
        if k < lateness.shape[0]:
            lateness[k] = late
        if late > period_ns:
            missed += 1
        sink.state(k, q, qd, int(round(k * period_ns)))
        last = k
        prog.tick = k + 1
        prog.op_index = int(schedule.op_index[k])
        op_end = motion_end.get(k)
        if op_end is not None:
            ops_done = max(ops_done, op_end + 1)
            prog.ops_done = ops_done
    else:
        emit_until(n)
        if cancel is not None and cancel.is_set() and ev_i < len(events):  # pragma: no cover - race
            status = StreamStatus.CANCELLED
    if status is StreamStatus.DONE:
        emit_until(n)
        ops_done = schedule.n_ops
        prog.ops_done = ops_done
        prog.tick = n
    if status is StreamStatus.DONE:
        last_q, last_state = schedule.final_q.copy(), schedule.final_state
    else:
        last_q = positions[last].copy() if last >= 0 else schedule.start_q.copy()
        si = int(state_index[last]) if last >= 0 else 0
        if ev_i > 0:
            si = max(si, events[ev_i - 1].state_index)
        last_state = states[si]
    return StreamResult(
        status=status,
        ticks=last + 1,
        events=n_events,
        ops_done=ops_done,
        checks=checks,
        missed_ticks=missed,
        lateness_ns=lateness[: min(last + 1, lateness.shape[0])],
        wall_s=time.perf_counter() - wall0,
        last_tick=last,
        last_q=last_q,
        last_state=last_state,
        violation=violation,
        violation_tick=violation_tick,
        check_s=check_ns * 1e-9,
    )


def plan_ops_text(plan: Plan) -> Sequence[str]:  # pragma: no cover - convenience for logs
    """One short description per op (``a TEXT``, ``m 3 waypoints``, ``r FRAME PARENT``)."""
    out = []
    for op in plan.ops:
        if isinstance(op, Action):
            out.append(f"a {op.text}")
        elif isinstance(op, Reparent):
            out.append(f"r {op.frame} {op.new_parent}")
        else:
            out.append(f"m {len(op)} waypoints")
    return out
