"""The schedule model: a plan as one robot state per tick of a fixed rate, plus its events (ROS-free).

:func:`build_schedule` turns a :class:`~tmkit_planner.planfile.Plan` (timed or not),
a scene, a start configuration and a rate into a :class:`Schedule`; see the timing
model in :mod:`tmkit_executor.stream`.  States are computed when asked for
(lazily): a schedule's memory grows with the plan's points, never with its duration.
"""

from __future__ import annotations

import bisect
import enum
import math
from dataclasses import dataclass, field

import numpy as np

from tmkit_planner.checker import Checker, MotionCertifier
from tmkit_planner.checker.walk import WalkError, walk
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import SceneModel, SceneState
from tmkit_planner.trajectory.limits import LimitError, joint_limits
from tmkit_planner.trajectory.timeplan import time_certified
from tmkit_planner.trajectory.timing import DEFAULT_TOLERANCE, TimingError, time_waypoints

__all__ = [
    "DEFAULT_RATE",
    "MAX_TICKS",
    "EventKind",
    "MotionSpan",
    "Schedule",
    "ScheduleError",
    "StreamEvent",
    "build_schedule",
    "tick_offset_ns",
]

#: Default stream rate (Hz).
DEFAULT_RATE = 250.0
#: A schedule has at most this many ticks (about 46 days at 250 Hz); goals are also bounded by
#: :data:`tmkit_planner.trajectory.trajcheck.MAX_TIME_FROM_START` before a schedule is built.
MAX_TICKS = 1_000_000_000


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
    """The timed motion to stream for a walk step's motion (times from 0).

    A timed motion is slowed down by ``speed_scale`` (times / s, velocities x s,
    accelerations x s^2: the same path); an untimed one is timed under the limits
    times ``speed_scale``, certified collision-free along the interpolation
    (:func:`tmkit_planner.trajectory.timeplan.time_certified`) unless ``resolution`` is None."""
    op: MotionPlan = step.op
    if len(op) == 1:
        return op
    if op.times is not None:
        if op.times[0] == 0.0 and speed_scale == 1.0:
            return op
        s = float(speed_scale)
        return MotionPlan(
            op.variables,
            op.waypoints,
            (op.times - op.times[0]) / s,
            None if op.velocities is None else op.velocities * s,
            None if op.accelerations is None else op.accelerations * (s * s),
        )
    try:
        lim = joint_limits(scene, op.variables).scaled(speed_scale)
    except LimitError as e:
        raise ScheduleError(step.index, str(e)) from None
    certifier = MotionCertifier.for_checker(checker) if resolution is not None else None
    try:
        if certifier is None and resolution is not None:

            def valid(j: int, q: np.ndarray) -> bool:
                full = scene.motion_states(op.variables, q, step.q_before)
                return checker.check_path(full, state=step.state_before, resolution=resolution).ok

            tw = time_waypoints(op.waypoints, lim, tolerance=tolerance, valid=valid, strict=False)
            return MotionPlan(op.variables, op.waypoints, tw.times, tw.velocities, tw.accelerations)
        try:
            return time_certified(op, lim, certifier, step.q_before, step.state_before, tolerance, max_step=None)
        except TimingError:
            # the polyline itself collides: stream it rest to rest, and let the pre-check name the collision
            tw = time_waypoints(op.waypoints, lim, tolerance=tolerance, stops=set(range(len(op))))
            return MotionPlan(op.variables, op.waypoints, tw.times, tw.velocities, tw.accelerations)
    except TimingError as e:
        raise ScheduleError(step.index, f"timing failed: {e}") from None
