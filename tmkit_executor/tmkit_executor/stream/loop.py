"""The real-time stream loop: :func:`run_stream` plays a :class:`~.schedule.Schedule` into a sink.

Absolute monotonic deadlines (``t0 + k / rate``, no accumulated ``sleep(dt)``
drift), every state checked with :meth:`Checker.is_valid` before it is handed to a
:class:`StreamSink` (a non-finite state is never handed on), events emitted between
the states they separate, and cancellation seen within one period.
"""

from __future__ import annotations

import ctypes
import enum
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tmkit_planner.checker import Checker, StateCheck
from tmkit_planner.scene import SceneState

from .schedule import Schedule, StreamEvent

__all__ = [
    "MAX_LATENESS_SAMPLES",
    "StreamProgress",
    "StreamResult",
    "StreamSink",
    "StreamStatus",
    "run_stream",
    "set_realtime_priority",
]

#: :attr:`StreamResult.lateness_ns` keeps the lateness of the first this many ticks.
MAX_LATENESS_SAMPLES = 250_000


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
    sleep: Callable[[float], None] = time.sleep,
) -> StreamResult:
    """Play ``schedule`` in real time into ``sink``; blocks until done, cancelled or invalid.

    Tick ``k`` is published at ``t0 + k / rate`` on the monotonic clock, with
    ``t0`` = now + ``lead_s``; ``on_start(t0_ns)`` is called first.  Events are
    emitted right after the state before them.  With a ``checker`` every state
    is checked (``is_valid`` with the tick's scene state, then ``check`` to name
    the violation) before it is published; the first invalid state stops the
    stream unpublished.  ``cancel`` is polled before every tick, so a cancel
    takes effect within one period.

    ``clock`` (nanoseconds) and ``sleep`` (seconds) are the time the stream keeps: the
    monotonic clock and :func:`time.sleep` by default; a test passes a simulated clock
    whose ``sleep`` advances it, and the stream plays at once with the same stamps.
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
            sleep((deadline - now) * 1e-9)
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
