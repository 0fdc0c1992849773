"""The schedule model: a plan in time, one robot state per tick, plus its events (ROS-free).

:class:`Schedule` is the one time-indexed plan type of the executor: the stream
plays it, the pictures (:mod:`tmkit_executor.render`) and the browser view
(:mod:`tmkit_executor.view`) show it.

* :func:`build_schedule` turns a :class:`~tmkit_planner.planfile.Plan` (timed or
  not), a scene, a start configuration and a rate into a schedule; see the timing
  model in :mod:`tmkit_executor.stream`.  States are computed when asked for
  (lazily): such a schedule's memory grows with the plan's points, never with
  its duration.
* :meth:`Schedule.from_execution` makes one of a recorded run (what
  :func:`tmkit_executor.bag.read_execution` gives): its ticks are the recorded
  joint states at their stamps.

At any time ``t`` (not only at ticks), :meth:`Schedule.state_at` gives the full
joint state, the scene state in force and the :meth:`Schedule.step_at` running;
:meth:`Schedule.sample` gives them at many times.
"""

from __future__ import annotations

import bisect
import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from tmkit_planner.checker import Checker
from tmkit_planner.planfile import MotionPlan
from tmkit_planner.planfile.interp import Interpolation
from tmkit_planner.scene import SceneModel, SceneState

from .columns import TickColumn, TickTimes

if TYPE_CHECKING:  # the recorded run's type, from the bag reader (no import at run time)
    from ..bag.execution import Execution

__all__ = [
    "DEFAULT_RATE",
    "MAX_TICKS",
    "EventKind",
    "MotionSpan",
    "RecordedTicks",
    "Samples",
    "Schedule",
    "ScheduleError",
    "ScheduleState",
    "ScheduleStep",
    "StreamEvent",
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
    ``failed``: a recorded action that ended in failure (``ACTION_FINISHED``).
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
    failed: bool = False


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


@dataclass(frozen=True)
class ScheduleStep:
    """What runs at one time of a schedule (:meth:`Schedule.step_at`).

    ``op_index``: the plan op (a motion op; for a recorded run the latest op an event
    named); ``action``: the action being executed (``""`` before any);
    ``motion``: index into :attr:`Schedule.motions` (-1 for a recorded run or a plan
    without motions); ``waypoint_index``: the last point at or before the time
    (of that motion; of the recording for a recorded run) and ``at_waypoint``: the
    time is exactly that point's; ``tick``: the last tick at or before the time.
    """

    op_index: int
    action: str
    motion: int
    waypoint_index: int
    at_waypoint: bool
    tick: int


@dataclass(frozen=True, eq=False)
class ScheduleState:
    """The plan at one time (:meth:`Schedule.state_at`): full configuration ``q`` and
    velocity ``qd`` (order :attr:`Schedule.joint_names`), the scene state in force
    (``state``, which is ``schedule.states[state_index]``) and the running ``step``."""

    time: float
    q: np.ndarray
    qd: np.ndarray
    state: SceneState
    state_index: int
    step: ScheduleStep


@dataclass(frozen=True, eq=False)
class Samples:
    """:meth:`Schedule.sample` at ``times`` (n,): ``positions``/``velocities`` (n, nq),
    ``state_index`` (into :attr:`Schedule.states`), ``op_index`` and ``waypoint_index`` (n,)."""

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    state_index: np.ndarray
    op_index: np.ndarray
    waypoint_index: np.ndarray

    def __len__(self) -> int:
        return int(self.times.shape[0])


@dataclass(frozen=True, eq=False)
class RecordedTicks:
    """The ticks of a recorded run (:meth:`Schedule.from_execution`): ``times`` (s from the
    start, non-decreasing), full ``positions`` (n, nq), ``state_index``, ``op_index`` and the
    action shown at each (``actions``; a failed one is marked ``(failed)``)."""

    times: np.ndarray
    positions: np.ndarray
    state_index: np.ndarray
    op_index: np.ndarray
    actions: list[str]


#: ``tmkit_msgs/ActionEvent`` statuses (as :mod:`tmkit_executor.bag.execution` reads them)
_ACTION_STARTED, _ACTION_FAILED = 0, 2
#: times closer than this (s) to an event count as at the event
_EVENT_EPS = 1e-12
#: a time within this many ticks of a tick is that tick
_TICK_EPS = 1e-6


@dataclass(eq=False)
class Schedule:
    """The ticks and events of one plan at one rate (see the module docstring).

    Per tick ``k`` (lazy columns of length ``len(self)``; index them with an int,
    a slice or an index array): ``times[k]`` (s from the start), ``positions[k]``
    and ``velocities[k]`` (full robot, order :attr:`joint_names`), ``op_index[k]``
    (the motion op), ``waypoint_index[k]`` (the last waypoint of that motion at or
    before the tick), ``at_waypoint[k]`` (the tick is exactly at a waypoint's time)
    and ``state_index[k]`` (scene state, into :attr:`states`, the one the tick is
    streamed in).

    At any time: :meth:`state_at`, :meth:`step_at`, :meth:`sample`, :meth:`tick_at`.
    A recorded run (:meth:`from_execution`) has ``recorded`` ticks and no ``motions``;
    its ``times``, ``positions``, ``op_index`` and ``state_index`` are the recorded arrays.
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
    recorded: RecordedTicks | None = None

    def __post_init__(self) -> None:
        self._firsts = [m.first_tick for m in self.motions]
        rec = self.recorded
        if rec is not None:
            self._n = int(rec.times.shape[0])
        else:
            self._n = self.motions[-1].last_tick + 1 if self.motions else 0
        self._cache: tuple[int, tuple] | None = None
        nq = len(self.joint_names)
        n, tick = self._n, self._tick
        self.times = TickTimes(n, self.rate) if rec is None else rec.times
        self.positions = TickColumn(n, tick, 0, nq, np.float64)
        self.velocities = TickColumn(n, tick, 1, nq, np.float64)
        self.op_index = TickColumn(n, tick, 2, None, np.int32)
        self.waypoint_index = TickColumn(n, tick, 3, None, np.int32)
        self.at_waypoint = TickColumn(n, tick, 4, None, bool)
        self.state_index = TickColumn(n, tick, 5, None, np.int32)
        if rec is not None:  # recorded columns are arrays already
            self.positions, self.op_index, self.state_index = rec.positions, rec.op_index, rec.state_index
        reps = [e for e in self.events if e.kind is EventKind.REPARENT]
        self._rep_times = [e.time for e in reps]
        self._rep_states = [e.state_index for e in reps]

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    def __len__(self) -> int:
        return self._n

    @property
    def duration(self) -> float:
        """Time of the last tick (s); 0 for plans without motions."""
        if self.recorded is not None:
            return float(self.recorded.times[-1]) if self._n else 0.0
        return max(len(self) - 1, 0) / self.rate

    @property
    def final_state(self) -> SceneState:
        return self.states[-1]

    def time(self, tick: int) -> float:
        """Time of tick ``tick`` in seconds from the stream start."""
        if self.recorded is not None:
            return float(self.recorded.times[tick])
        return tick / self.rate

    def action_of_op(self, op_index: int) -> str:
        """Text of the action being executed at op ``op_index`` (``""`` before any action)."""
        if not self.op_actions or op_index < 0:
            return ""
        return self.op_actions[min(op_index, len(self.op_actions) - 1)]

    def action_at_tick(self, k: int) -> str:
        """Text of the action being executed at tick ``k`` (a recorded one as recorded)."""
        if self.recorded is not None:
            return self.recorded.actions[k]
        return self.action_of_op(int(self.op_index[k]))

    def span_of_tick(self, k: int) -> MotionSpan:
        return self.motions[bisect.bisect_right(self._firsts, k) - 1]

    def tick_at(self, t: float) -> int:
        """The last tick at or before time ``t`` (0 before the start; -1 without ticks)."""
        n = len(self)
        if n == 0:
            return -1
        if self.recorded is not None:
            k = int(np.searchsorted(self.recorded.times, t, side="right")) - 1
            return min(max(k, 0), n - 1)
        if not t > 0:
            return 0
        k = min(int(math.floor(t * self.rate)), n - 1) if math.isfinite(t) else n - 1
        while k + 1 < n and (k + 1) / self.rate <= t:
            k += 1
        while k > 0 and k / self.rate > t:
            k -= 1
        return k

    def _clamp(self, t: float) -> float:
        t = float(t)
        if math.isnan(t):
            raise ValueError("time must be a number, got nan")
        return min(max(t, 0.0), self.duration)

    def _state_index_at(self, t: float) -> int:
        """The scene state in force at ``t``: after every reparent at or before ``t``."""
        j = bisect.bisect_right(self._rep_times, t + _EVENT_EPS)
        return self._rep_states[j - 1] if j else 0

    def state_at(self, t: float) -> ScheduleState:
        """The plan at time ``t`` (s from the start; clamped to ``[0, duration]``).

        Within a motion the configuration follows the motion's interpolation exactly
        as the stream samples it at ticks (local time ``min(t - t_first, duration)``,
        joints the motion does not name held, mimic joints following their master):
        at a tick's time it is that tick's state.  Between two motions the robot
        holds the end of the first.  A recorded run holds each recorded state until
        the next one (velocities zero: a recording has none).  The scene state is
        the one in force at ``t``: a reparent at an op boundary counts from its time
        on (at that time the tick before it was streamed in the previous state,
        :attr:`state_index` has that one).
        """
        t = self._clamp(t)
        si = self._state_index_at(t)
        n = len(self)
        if n == 0:
            q = np.array(self.final_q, dtype=np.float64)
            step = ScheduleStep(-1, "", -1, -1, False, -1)
            return ScheduleState(t, q, np.zeros_like(q), self.states[si], si, step)
        if self.recorded is not None:
            k = self.tick_at(t)
            rec = self.recorded
            op = int(rec.op_index[k])
            step = ScheduleStep(op, rec.actions[k], -1, k, bool(rec.times[k] == t), k)
            q = rec.positions[k].copy()
            return ScheduleState(t, q, np.zeros_like(q), self.states[si], si, step)
        x = t * self.rate
        kk = int(round(x))
        if abs(x - kk) <= _TICK_EPS and kk < n:  # at a tick: the tick's own state
            q, qd, op, wi, at, _ = self._tick(kk)
            q, qd = q.copy(), qd.copy()
            mi = bisect.bisect_right(self._firsts, kk) - 1
            tick = kk
        else:
            tick = self.tick_at(t)
            mi = max(bisect.bisect_right(self._firsts, x) - 1, 0)
            m = self.motions[mi]
            it = m.interpolation
            local = min(max(t - m.first_tick / self.rate, 0.0), m.duration)
            q, qd, wi, at = self._full(m, *it.sample_at(it.times[0] + local))
            op = m.op_index
        step = ScheduleStep(int(op), self.action_of_op(int(op)), int(mi), int(wi), bool(at), int(tick))
        return ScheduleState(t, q, qd, self.states[si], si, step)

    def step_at(self, t: float) -> ScheduleStep:
        """The op, motion and waypoint segment running at time ``t`` (see :class:`ScheduleStep`)."""
        return self.state_at(t).step

    def sample(self, times: float | Sequence[float] | np.ndarray) -> Samples:
        """:meth:`state_at` at many times: a period ``dt`` (a number: every ``dt`` s from 0,
        and the end) or the ``times`` themselves (clamped like :meth:`state_at`)."""
        if np.ndim(times) == 0:
            dt = float(times)
            if not (dt > 0 and math.isfinite(dt)):
                raise ValueError(f"sample period must be a positive number of seconds, got {times}")
            ts = np.arange(0.0, self.duration, dt)
            if ts.size == 0 or ts[-1] < self.duration:
                ts = np.append(ts, self.duration)
        else:
            ts = np.asarray(times, dtype=np.float64).reshape(-1)
        got = [self.state_at(float(t)) for t in ts]
        nq = len(self.joint_names)
        return Samples(
            times=np.array([g.time for g in got], dtype=np.float64),
            positions=np.array([g.q for g in got], dtype=np.float64).reshape(len(got), nq),
            velocities=np.array([g.qd for g in got], dtype=np.float64).reshape(len(got), nq),
            state_index=np.array([g.state_index for g in got], dtype=np.int32),
            op_index=np.array([g.step.op_index for g in got], dtype=np.int32),
            waypoint_index=np.array([g.step.waypoint_index for g in got], dtype=np.int32),
        )

    @staticmethod
    def _full(m: MotionSpan, q_m, qd_m, wi, at) -> tuple:
        """The full configuration and velocity of motion ``m`` from its own variables' values."""
        q = m.q_base.copy()
        q[m.indices] = q_m
        qd = np.zeros(q.shape[0])
        qd[m.indices] = qd_m
        mi, ma, mm, mo = m.mimic
        if len(mi):
            q[mi] = mm * q[ma] + mo
            qd[mi] = mm * qd[ma]
        return q, qd, wi, at

    def _tick(self, k: int) -> tuple:
        c = self._cache
        if c is not None and c[0] == k:
            return c[1]
        rec = self.recorded
        if rec is not None:
            q = rec.positions[k]
            out = (q, np.zeros(q.shape[0]), int(rec.op_index[k]), k, True, int(rec.state_index[k]))
        else:
            m = self.span_of_tick(k)
            it = m.interpolation
            q, qd, wi, at = self._full(m, *it.sample_at(it.times[0] + m.local_time(k)))
            out = (q, qd, m.op_index, wi, at, m.state_index)
        self._cache = (k, out)
        return out

    @classmethod
    def from_execution(cls, scene: SceneModel, execution: Execution, checker: Checker | None = None) -> Schedule:
        """The schedule of a recorded run (:func:`tmkit_executor.bag.read_execution`'s result).

        Its ticks are the recorded joint states in time order, from the earliest
        state or event (joints a state does not name stay at the scene's start,
        mimic joints follow their master); its events are the recorded ones.  An
        event is stamped with the state it follows: it applies from the next state
        on (events at the first stamp, before the first state).  A reparent keeps
        the frame's world pose at the state it follows, as the executor computes it.
        ``rate`` is the mean recorded rate.

        Raises :class:`ScheduleError` for a run without joint states, joints the
        scene does not have and reparents the scene refuses (naming the op).
        """
        s = execution.samples
        if s is None or len(s.times) == 0:
            raise ScheduleError(None, "the recording has no joint states")
        unknown = [n for n in s.names if n not in scene.joint_names]
        if unknown:
            names = ", ".join(unknown)
            raise ScheduleError(None, f"joint states name joints that scene {scene.name} does not have ({names})")
        cols = np.array([scene.joint_index(n) for n in s.names], dtype=np.intp)
        order = np.argsort(s.times, kind="stable")
        times_ns = np.asarray(s.times)[order]
        q = np.repeat(scene.start_q[None, :], len(times_ns), axis=0)
        q[:, cols] = np.asarray(s.positions)[order]
        if scene.mimics:
            for k in range(len(q)):
                q[k] = scene.apply_mimics(q[k], given=cols.tolist())
        recorded = sorted(execution.events, key=lambda e: e.time_ns)
        t0 = int(min(times_ns[0], recorded[0].time_ns if recorded else times_ns[0]))
        checker = checker if checker is not None else Checker(scene)
        n = len(times_ns)
        states = [scene.initial_state]
        events: list[StreamEvent] = []
        state_index = np.zeros(n, dtype=np.int32)
        op_index = np.zeros(n, dtype=np.int32)
        actions = [""] * n
        action, op = "", 0
        op_actions: dict[int, str] = {}
        ei = 0
        for k in range(n + 1):
            # events before state k (all the rest after the last state)
            while ei < len(recorded) and (
                k == n or recorded[ei].time_ns < times_ns[k] or (k == 0 and recorded[ei].time_ns <= times_ns[0])
            ):
                action, op = cls._recorded_event(
                    scene, checker, recorded[ei], k, t0, q[max(k - 1, 0)], states, events, action, op
                )
                op_actions.setdefault(recorded[ei].op_index, action)
                ei += 1
            if k < n:
                state_index[k] = len(states) - 1
                op_index[k] = op
                actions[k] = action
        n_ops = max([e.op_index for e in recorded] + [0]) + 1
        times = (times_ns - t0) * 1e-9
        span = float(times[-1] - times[0])
        return cls(
            rate=(n - 1) / span if n > 1 and span > 0 else 1.0,
            joint_names=scene.joint_names,
            states=states,
            events=events,
            motions=[],
            start_q=q[0].copy(),
            final_q=q[-1].copy(),
            n_ops=n_ops,
            op_actions=[op_actions.get(i, "") for i in range(n_ops)],
            scene=scene,
            recorded=RecordedTicks(times, q, state_index, op_index, actions),
        )

    @staticmethod
    def _recorded_event(scene, checker, e, k, t0, q_prev, states, events, action, op) -> tuple[str, int]:
        """Apply recorded event ``e`` before tick ``k``; returns the action shown and the op after it."""
        when = max(0.0, (e.time_ns - t0) * 1e-9)
        if e.kind == "reparent":
            try:
                st = checker.reparent(states[-1], q_prev, e.frame, e.new_parent)
            except ValueError as err:
                raise ScheduleError(e.op_index, f"reparent: {err}") from None
            states.append(st)
            pose = tuple(float(v) for v in st.poses[st.index(e.frame)])
            events.append(
                StreamEvent(
                    EventKind.REPARENT, e.op_index, k, when, len(states) - 1, action, e.frame, e.new_parent, pose
                ),
            )
        else:
            started = e.status == _ACTION_STARTED
            failed = e.status == _ACTION_FAILED
            kind = EventKind.ACTION_STARTED if started else EventKind.ACTION_FINISHED
            events.append(StreamEvent(kind, e.op_index, k, when, len(states) - 1, e.text, failed=failed))
            if started:
                action = e.text
            elif failed:
                action = f"{e.text} (failed)"
        return action, max(op, e.op_index)


def tick_offset_ns(tick: int, rate: float) -> int:
    """Nanoseconds from the stream start to tick ``tick`` (no accumulated rounding)."""
    return int(round(tick * 1e9 / rate))
