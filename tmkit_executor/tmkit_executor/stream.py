"""Streaming a task-motion plan as a fixed-rate schedule of robot states (ROS-free).

Two parts, both free of ROS:

* :func:`build_schedule` turns a :class:`~tmkit_planner.planfile.Plan` (plus
  optional timed trajectories), a scene, a start configuration and a rate into
  a :class:`Schedule`: one full-robot configuration per tick (joint names and
  order from the model, joints a motion does not name hold their value, mimic
  joints follow their master) and the plan's events (action started/finished,
  reparents with the pose of the frame in its new parent) in plan order.
* :func:`run_stream` plays a schedule in real time: absolute monotonic
  deadlines (``t0 + k / rate``, no accumulated ``sleep(dt)`` drift), every state
  checked with :meth:`Checker.is_valid` before it is handed to a
  :class:`StreamSink`, events emitted between the states they separate, and
  cancellation seen within one period.

Timing model
------------
Tick ``k`` is at ``k / rate`` seconds after the stream start.  Each motion
occupies consecutive ticks: its first waypoint is on the tick after the last
tick of the previous motion (the robot holds its state for one period at each
boundary), and every waypoint lands exactly on a tick with its exact values:

* untimed motions (plan files) are parameterized with
  :func:`tmkit_planner.timing.time_parameterize` under the URDF velocity limits
  times ``speed_scale`` with ``quantum = 1 / rate``;
* timed motions (``time_from_start`` given) keep their times relative to their
  first point, each rounded to the nearest tick (a later, different waypoint is
  pushed to the next tick if two would share one); between waypoints the
  positions are cubic Hermite when every point has velocities, else linear.

An event that happens between motions is emitted before tick ``event.tick``
and is timed at ``event.time``, the time of the state the robot is at when it
happens (the last tick before it; 0 before the first tick).
"""

from __future__ import annotations

import ctypes
import enum
import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np

from tmkit_planner.checker import Checker, StateCheck
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.scene import ConfigurationError, ReparentError, SceneModel, SceneState
from tmkit_planner.timing import Limits, time_parameterize

__all__ = [
    "DEFAULT_RATE",
    "EventKind",
    "StreamEvent",
    "TimedMotion",
    "Schedule",
    "ScheduleError",
    "StreamSink",
    "StreamStatus",
    "StreamProgress",
    "StreamResult",
    "motion_limits",
    "build_schedule",
    "run_stream",
    "tick_offset_ns",
    "set_realtime_priority",
]

#: Default stream rate (Hz).
DEFAULT_RATE = 250.0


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


@dataclass(frozen=True)
class TimedMotion:
    """Times (s, one per waypoint, non-decreasing) and optional velocities ``(n, k)`` of a motion."""

    times: np.ndarray
    velocities: np.ndarray | None = None


@dataclass(frozen=True)
class MotionSpan:
    """Where a motion op lies in the schedule: its first and last tick and each waypoint's tick."""

    op_index: int
    first_tick: int
    last_tick: int
    waypoint_ticks: np.ndarray


@dataclass(eq=False)
class Schedule:
    """The ticks and events of one plan at one rate (see the module docstring).

    Per tick ``k`` (arrays of length ``len(self)``): ``positions[k]`` and
    ``velocities[k]`` (full robot, order :attr:`joint_names`), ``op_index[k]``
    (the motion op), ``waypoint_index[k]`` (the last waypoint of that motion at
    or before the tick), ``at_waypoint[k]`` (the tick is exactly a waypoint) and
    ``state_index[k]`` (scene state, into :attr:`states`).
    """

    rate: float
    joint_names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    op_index: np.ndarray
    waypoint_index: np.ndarray
    at_waypoint: np.ndarray
    state_index: np.ndarray
    states: list[SceneState]
    events: list[StreamEvent]
    motions: list[MotionSpan]
    start_q: np.ndarray
    final_q: np.ndarray
    n_ops: int
    op_actions: list[str] = field(default_factory=list)

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    def __len__(self) -> int:
        return int(self.positions.shape[0])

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


def tick_offset_ns(tick: int, rate: float) -> int:
    """Nanoseconds from the stream start to tick ``tick`` (no accumulated rounding)."""
    return int(round(tick * 1e9 / rate))


def motion_limits(scene: SceneModel, indices: np.ndarray, speed_scale: float) -> Limits:
    """Velocity/acceleration/jerk limits of the named joints: URDF velocities times ``speed_scale``."""
    v = np.array(scene.model.velocityLimit, dtype=np.float64)[indices]
    v = np.where(np.isfinite(v) & (v > 0), v, 1.0)  # URDFs without a velocity limit
    return Limits.from_velocity(v).scaled(speed_scale)


def _timed_ticks(tm: TimedMotion, waypoints: np.ndarray, rate: float, op: int) -> np.ndarray:
    t = np.asarray(tm.times, dtype=np.float64).reshape(-1)
    n = waypoints.shape[0]
    if t.shape != (n,):
        raise ScheduleError(op, f"{t.shape[0]} times for {n} waypoints")
    if not np.isfinite(t).all():
        raise ScheduleError(op, "time_from_start must be finite")
    d = np.diff(t)
    if (d < 0).any():
        j = int(np.flatnonzero(d < 0)[0]) + 1
        raise ScheduleError(op, f"time_from_start decreases at point {j} ({t[j]:g} s after {t[j - 1]:g} s)")
    ticks = np.rint((t - t[0]) * rate).astype(np.int64)
    for j in range(1, n):
        if ticks[j] <= ticks[j - 1] and not np.array_equal(waypoints[j], waypoints[j - 1]):
            ticks[j] = ticks[j - 1] + 1
        ticks[j] = max(ticks[j], ticks[j - 1])
    return ticks


def _sample_timed(
    waypoints: np.ndarray, ticks: np.ndarray, velocities: np.ndarray | None, rate: float
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities at every tick 0..ticks[-1] of a timed motion."""
    n, k = waypoints.shape
    m = int(ticks[-1]) + 1
    q = np.empty((m, k))
    qd = np.zeros((m, k))
    for j in range(n - 1):
        a, b = int(ticks[j]), int(ticks[j + 1])
        if b <= a:
            continue
        h = (b - a) / rate
        s = (np.arange(a, b) - a) / (b - a)
        p0, p1 = waypoints[j], waypoints[j + 1]
        if velocities is None:
            q[a:b] = p0 + s[:, None] * (p1 - p0)
            qd[a:b] = (p1 - p0) / h
        else:
            v0, v1 = velocities[j], velocities[j + 1]
            s2, s3 = s * s, s * s * s
            h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
            q[a:b] = h00[:, None] * p0 + h10[:, None] * (h * v0) + h01[:, None] * p1 + h11[:, None] * (h * v1)
            d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
            qd[a:b] = (d00[:, None] * p0 + d10[:, None] * (h * v0) + d01[:, None] * p1 + d11[:, None] * (h * v1)) / h
    for j in range(n):  # exact waypoint values on their ticks
        q[ticks[j]] = waypoints[j]
        qd[ticks[j]] = 0.0 if velocities is None else velocities[j]
    return q, qd


def _sample_untimed(
    waypoints: np.ndarray, limits: Limits, rate: float, op: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ticks of each waypoint, and positions/velocities at every tick, of a Ruckig-timed motion."""
    try:
        path = time_parameterize(waypoints, limits, quantum=1.0 / rate)
    except ValueError as e:
        raise ScheduleError(op, f"time parameterization failed: {e}") from None
    ticks = np.rint(path.times * rate).astype(np.int64)
    m = int(ticks[-1]) + 1
    k = waypoints.shape[1]
    q = np.empty((m, k))
    qd = np.zeros((m, k))
    for j in range(m):
        p, v, _ = path.sample(j / rate)
        q[j] = p
        qd[j] = v
    q[ticks] = waypoints  # exact values (waypoints are reached at rest)
    qd[ticks] = 0.0
    return ticks, q, qd


def build_schedule(
    scene: SceneModel,
    plan: Plan,
    rate: float = DEFAULT_RATE,
    start_q: np.ndarray | None = None,
    start_state: SceneState | None = None,
    speed_scale: float = 1.0,
    timed: Mapping[int, TimedMotion] | None = None,
    checker: Checker | None = None,
) -> Schedule:
    """The :class:`Schedule` of ``plan`` (see the module docstring).

    ``start_q`` (full configuration; default the scene's start) and
    ``start_state`` (default the scene's initial state) are where the plan
    begins.  ``timed`` maps op indices of motions to their given timing; other
    motions are parameterized from the URDF limits times ``speed_scale``.
    ``checker`` is used for reparent poses (a new one by default).

    Raises :class:`ScheduleError` naming the op for unknown joints, unknown or
    fixed frames, bad times and a bad ``rate``/``speed_scale``.  Limits and
    collisions are not checked here (use ``Checker.check_plan`` first).
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ScheduleError(None, f"rate must be a positive number of Hz, got {rate}")
    if not (math.isfinite(speed_scale) and 0 < speed_scale <= 1):
        raise ScheduleError(None, f"speed_scale must be in (0, 1], got {speed_scale}")
    checker = checker if checker is not None else Checker(scene)
    timed = timed or {}
    nq = scene.nq
    q = scene.start_q.copy() if start_q is None else scene.check_q(start_q).copy()
    st = scene.initial_state if start_state is None else start_state
    states: list[SceneState] = [st]
    events: list[StreamEvent] = []
    motions: list[MotionSpan] = []
    pos_chunks: list[np.ndarray] = []
    vel_chunks: list[np.ndarray] = []
    op_chunks: list[np.ndarray] = []
    wp_chunks: list[np.ndarray] = []
    at_chunks: list[np.ndarray] = []
    st_chunks: list[np.ndarray] = []
    n_ticks = 0
    action: tuple[int, str] | None = None
    op_actions: list[str] = []
    mimics = scene.mimics

    def event_time() -> float:
        return max(n_ticks - 1, 0) / rate

    def add_event(kind: EventKind, op: int, **kw) -> None:
        events.append(StreamEvent(kind, op, n_ticks, event_time(), len(states) - 1, **kw))

    for i, op in enumerate(plan.ops):
        if isinstance(op, Action):
            if action is not None:
                add_event(EventKind.ACTION_FINISHED, action[0], action=action[1])
            action = (i, op.text)
            add_event(EventKind.ACTION_STARTED, i, action=op.text)
        elif isinstance(op, Reparent):
            try:
                new = checker.reparent(st, q, op.frame, op.new_parent)
            except ReparentError as e:
                raise ScheduleError(i, str(e)) from None
            st = new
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
            try:
                idx = scene.variable_indices(op.variables)
            except ConfigurationError as e:
                raise ScheduleError(i, f"motion: {e}") from None
            w = op.waypoints
            tm = timed.get(i)
            if tm is not None and len(w) > 1:
                ticks = _timed_ticks(tm, w, rate, i)
                vel = None
                if tm.velocities is not None:
                    vel = np.asarray(tm.velocities, dtype=np.float64)
                    if vel.shape != w.shape:
                        raise ScheduleError(i, f"velocities must have shape {w.shape}, got {vel.shape}")
                mq, mqd = _sample_timed(w, ticks, vel, rate)
            elif len(w) > 1:
                ticks, mq, mqd = _sample_untimed(w, motion_limits(scene, idx, speed_scale), rate, i)
            else:
                ticks, mq, mqd = np.zeros(1, dtype=np.int64), w.copy(), np.zeros_like(w)
            m = mq.shape[0]
            full = np.repeat(q[None, :], m, axis=0)
            full[:, idx] = mq
            fvel = np.zeros((m, nq))
            fvel[:, idx] = mqd
            named = set(idx.tolist())
            for mm in mimics:
                if mm.index not in named:
                    full[:, mm.index] = mm.multiplier * full[:, mm.master] + mm.offset
                    fvel[:, mm.index] = mm.multiplier * fvel[:, mm.master]
            wpi = np.zeros(m, dtype=np.int32)
            at = np.zeros(m, dtype=bool)
            at[ticks] = True
            # the last waypoint at or before each tick
            marks = np.zeros(m, dtype=np.int32)
            for j, tk in enumerate(ticks):
                marks[tk] = j
            np.maximum.accumulate(np.where(at, marks, 0), out=wpi)
            pos_chunks.append(full)
            vel_chunks.append(fvel)
            op_chunks.append(np.full(m, i, dtype=np.int32))
            wp_chunks.append(wpi)
            at_chunks.append(at)
            st_chunks.append(np.full(m, len(states) - 1, dtype=np.int32))
            motions.append(MotionSpan(i, n_ticks, n_ticks + m - 1, ticks + n_ticks))
            n_ticks += m
            q = full[-1].copy()
        op_actions.append(action[1] if action else "")
    if action is not None:
        add_event(EventKind.ACTION_FINISHED, action[0], action=action[1])

    def cat(chunks: list[np.ndarray], shape: tuple[int, ...], dtype) -> np.ndarray:
        return np.concatenate(chunks) if chunks else np.zeros(shape, dtype=dtype)

    return Schedule(
        rate=float(rate),
        joint_names=scene.joint_names,
        positions=cat(pos_chunks, (0, nq), np.float64),
        velocities=cat(vel_chunks, (0, nq), np.float64),
        op_index=cat(op_chunks, (0,), np.int32),
        waypoint_index=cat(wp_chunks, (0,), np.int32),
        at_waypoint=cat(at_chunks, (0,), bool),
        state_index=cat(st_chunks, (0,), np.int32),
        states=states,
        events=events,
        motions=motions,
        start_q=(scene.start_q.copy() if start_q is None else np.array(start_q, dtype=np.float64)),
        final_q=q,
        n_ops=len(plan.ops),
        op_actions=op_actions,
    )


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

    ``lateness_ns[k]``: publication time minus deadline of each published tick.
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
    motion_end = {m.last_tick: m.op_index for m in schedule.motions}
    prog = progress if progress is not None else StreamProgress()
    prog.total_ticks = n
    lateness = np.zeros(n, dtype=np.int64)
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
        lateness[k] = late
        if late > period_ns:
            missed += 1
        sink.state(k, q, velocities[k], int(round(k * period_ns)))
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
        lateness_ns=lateness[: last + 1],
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
