"""The monitor's checks, free of ROS: follow a stream of robot states and reparents, check each state.

A :class:`Monitor` keeps its own configuration and :class:`~tmkit_planner.scene.SceneState`
(applying each reparent with its own forward kinematics) and checks every state it is
given with Pinocchio and coal (:meth:`Checker.is_valid`, then :meth:`Checker.check` to
name the violation), the motion between consecutive states, and the joint velocities
implied by consecutive stamps (URDF limits times ``velocity_tolerance``; non-finite
values are violations too).

* The checks of each state are a list of rules (:mod:`tmkit_executor.monitor.rules`), run
  in order: non-finite values and velocities, joint limits and collisions, the motion from
  the last state (certified within the joint velocity and acceleration limits, else its
  straight line: such a step is counted as uncertified, not a collision).
* Every state received is checked, or counted as not checked.  States arrive in an inbox
  (:meth:`Monitor.receive_state`; a node's subscription only queues them) that
  :meth:`Monitor.process` works through in order (reparents and worlds are taken at once:
  they hold from their stamps on, so the states before them still waiting are judged
  without them).  When the oldest waiting state has
  waited :data:`CATCH_UP_LAG_S` or more, the span to the newest waiting one is certified in
  one step (:mod:`tmkit_executor.monitor.span`; the states inside it are *skipped*).  Gaps
  in a publisher's sequence numbers are states that never arrived (``states_lost``).  :meth:`Monitor.drain` works
  through the backlog at stop within a time budget (state by state for its first half,
  then with spans) and counts what it left.
* A run of consecutive invalid states with the same violations is one violation: one
  :class:`~tmkit_executor.report.Report` (stamped with its first state).
* Reparents are applied in stream-time order: a reparent stamped ``r`` takes effect for
  states stamped after ``r``, at the configuration of the last state stamped at or
  before ``r`` (kept in a short history), however states and reparents interleave on
  arrival.  A reparent no later state arrives for is applied once the stream has been
  quiet for :data:`QUIET_S` (:meth:`Monitor.flush_pending`).
* A world (:class:`~tmkit_planner.scene.world.WorldState`) replaces the scene-graph state,
  unless reparents stamped after it were applied already.  Once states are flowing it
  holds, like a reparent, from its stamp on: states stamped before it (the executor sends a
  reparent's world with the reparent, before the states after it) are judged without it.
* The clearance (minimum distance) is computed at most once per ``clearance_period``
  seconds of the ``clock``, since a distance query costs ~100 boolean checks, and only
  at a state no other state waits behind (a monitor that is behind checks first).

Everything the monitor says goes to a :class:`MonitorOutput` (the monitor node publishes
and logs it; a test collects it).
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tmkit_planner import defaults
from tmkit_planner.checker import Checker, MotionCertifier
from tmkit_planner.scene import ReparentError, SceneModel, SceneState
from tmkit_planner.scene.world import WorldError, WorldState
from tmkit_planner.trajectory.limits import joint_limits
from tmkit_planner.trajectory.trajcheck import VELOCITY_TOLERANCE

from .monitor.joints import JointMap
from .monitor.rules import MotionRule, Rule, StateRule, StateStep, StepRule, accelerates, pose_difference
from .monitor.span import MAX_SPAN, longest_span
from .monitor.stats import MAX_LISTED, MonitorStats
from .report import Report

__all__ = [
    "ACCELERATION_TOLERANCE",
    "CATCH_UP_LAG_S",
    "DRAIN_S",
    "MAX_LISTED",
    "QUIET_S",
    "Monitor",
    "MonitorOutput",
    "MonitorStats",
    "ReparentNote",
]

#: Seconds without states after which a pending reparent is applied.
QUIET_S = 0.5
#: A state that waited this long (s, from being received to being processed) makes the
#: monitor certify the span to the newest waiting state in one step (see the module doc).
CATCH_UP_LAG_S = 1.0
#: Seconds a stopping monitor takes at most to work through the states it received; what
#: is left then is counted (``MonitorStats.states_left``) and reported.  Within the 1.8 s
#: a stopping node has before it ends anyway (``tmkit_ros.nodeutil.EXIT_DEADLINE``).
DRAIN_S = 1.0
#: Factor by which a stream's accelerations may exceed the scene's acceleration limits
#: before the step bound stops relying on them (a servo's tracking transients).
ACCELERATION_TOLERANCE = 1.5


@dataclass(frozen=True)
class ReparentNote:
    """A reparent event: ``frame`` now under ``new_parent``; ``pose`` (x, y, z, qx, qy, qz, qw)
    is the frame's pose in its new parent as the sender computed it."""

    frame: str
    new_parent: str
    stamp_ns: int = 0
    op_index: int = -1
    pose: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


class MonitorOutput(Protocol):
    """Where a :class:`Monitor` sends reports and log lines."""

    def report(self, report: Report) -> None: ...

    def log(self, level: str, text: str) -> None:
        """``level``: info, warning or error."""


class Monitor:
    """Checks a stream of robot states on ``scene``; see the module docstring."""

    def __init__(
        self,
        scene: SceneModel,
        out: MonitorOutput,
        start_q: np.ndarray | None = None,
        *,
        check_resolution: float = defaults.CHECK_RESOLUTION,
        velocity_tolerance: float = VELOCITY_TOLERANCE,
        pose_tolerance: float = 1e-3,
        clearance_period: float = 0.05,
        clock: Callable[[], float] = time.monotonic,
        limit_tolerance: float = 0.0,
        acceleration_tolerance: float = ACCELERATION_TOLERANCE,
        catch_up_lag: float = CATCH_UP_LAG_S,
    ):
        self.scene = scene
        # a measured position at most this far beyond a joint limit is taken at the limit (a
        # robot's servo settling on a limit it was sent to overshoots it by a few micrometres)
        self.limit_tolerance = float(limit_tolerance)
        self.out = out
        self.checker = Checker(scene)
        self.check_resolution = float(check_resolution)
        self.velocity_tolerance = float(velocity_tolerance)
        self.pose_tolerance = float(pose_tolerance)
        self.clearance_period = float(clearance_period)
        self.clock = clock
        limits = joint_limits(scene, scene.joint_names)  # the one source of limits
        self._vlim = limits.velocity
        self._vlim_full = self._vlim.copy()  # per configuration index (joint_names are the q order)
        self.acceleration_tolerance = float(acceleration_tolerance)
        self._alim_full = limits.acceleration * self.acceleration_tolerance
        self.catch_up_lag = float(catch_up_lag)
        # the inbox: (kind, payload, clock time received); filled by any thread, emptied by process()
        self._inbox: deque[tuple[str, object, float]] = deque()
        self._cv = threading.Condition()
        self._lock = threading.RLock()  # held while an item is processed and while a summary is built
        self._sequence: dict[str, int] = {}  # publisher -> the last publication sequence number received
        self._prev2: tuple[int, np.ndarray] | None = None  # the checked state before _prev (stamp, q)
        self._no_span = 0  # items to process one by one before a span is tried again
        self._span_taken = 0  # states the last span took from the inbox
        self._backoff = 1  # states checked one by one after the next span that fails
        self._closed = False  # drained at stop: nothing more is taken
        self._quiet = True  # no state waits behind the one being checked (clearance queries only then)
        # None: a model the certifier cannot bound (the motion rule samples the straight line, no spans)
        self._certifier = MotionCertifier.for_checker(self.checker)
        self.q = (scene.start_q if start_q is None else np.asarray(start_q, dtype=np.float64)).copy()
        self.state: SceneState = scene.initial_state
        self.stats = MonitorStats()
        #: the checks of every state, in order (:mod:`tmkit_executor.monitor.rules`)
        self.rules: list[Rule] = [
            StepRule(scene.joint_names, self._vlim, self.velocity_tolerance),
            StateRule(self.checker),
            MotionRule(
                self.checker,
                self._certifier,
                self.check_resolution,
                self._vlim_full * self.velocity_tolerance,
                self._alim_full,
                self.stats,
                out,
                self._t,
            ),
        ]
        self._prev: tuple[int, np.ndarray, SceneState] | None = None  # last checked (stamp, q, state)
        self._source = ""  # the publisher of the states checked (a new one starts a new stream)
        self._last_state_wall = 0.0  # clock time the last joint state was processed
        self._joints = JointMap(scene, out, self.limit_tolerance)
        self._shape_reported = False
        self._in_violation: frozenset[str] | None = None
        self._first_ns: int | None = None
        self._last_ns = 0
        # (stamp, clock time, reparent or (world, its checked q and state)) waiting for later states
        self._pending: list[tuple[int, float, ReparentNote | tuple[WorldState, tuple[np.ndarray, SceneState]]]] = []
        self._history: deque[tuple[int, np.ndarray]] = deque(maxlen=5000)  # (stamp, q) of recent states
        self._last_reparent_ns = 0
        self._world_version = 0
        self._next_clearance = 0.0

    @property
    def pending(self) -> int:
        """Reparents waiting for the states after them."""
        return len(self._pending)

    # ------------------------------------------------------------------ worlds and reparents

    def _q_at(self, stamp_ns: int) -> np.ndarray:
        """The configuration of the last state stamped at or before ``stamp_ns`` (else the current one)."""
        h = self._history
        if not h or stamp_ns <= 0 or stamp_ns >= h[-1][0]:
            return self.q
        i = bisect.bisect_right([t for t, _ in h], stamp_ns) - 1
        return h[i][1] if i >= 0 else h[0][1]

    def on_world(self, w: WorldState) -> bool:
        """Follow world ``w`` (now, or like a reparent once the states after its stamp arrive);
        False (and an error logged) when it was ignored.  Any thread: it holds from its stamp
        on, so states before it still waiting in the inbox are judged without it."""
        with self._lock:
            return False if self._closed else self._on_world(w)

    def _on_world(self, w: WorldState) -> bool:
        try:
            if w.scene and w.scene != self.scene.name:
                raise WorldError(f"it is a world of scene '{w.scene}', the monitor checks scene '{self.scene.name}'")
            checked = w.check(self.scene)
        except WorldError as e:
            self.out.log("error", f"ignored world version {w.version}: {e}")
            return False
        if w.version == self._world_version:
            return False  # seen (a lower version: the executor restarted)
        self._world_version = w.version
        if self._history and w.stamp_ns and w.stamp_ns >= self._last_ns:
            # states stamped before it may still be on their way: it holds from its stamp on
            self._hold(w.stamp_ns, (w, checked))
            return True
        return self._adopt(w, checked)

    def _adopt(self, w: WorldState, checked: tuple[np.ndarray, SceneState]) -> bool:
        if w.stamp_ns and w.stamp_ns < self._last_reparent_ns:
            return False  # reparents after this world were applied already; they are newer
        q, st = checked
        self.state = st
        if not self._history:
            self.q = q.copy()  # no state received yet: start where the world says the robot is
        self.stats.worlds += 1
        # the reparents it follows are in it
        self._pending = [x for x in self._pending if not (w.stamp_ns and x[0] <= w.stamp_ns)]
        return True

    def _apply(self, item: ReparentNote | tuple[WorldState, tuple[np.ndarray, SceneState]]) -> None:
        if not isinstance(item, ReparentNote):
            self._adopt(*item)
            return
        r = item
        try:
            new = self.checker.reparent(self.state, self._q_at(r.stamp_ns), r.frame, r.new_parent)
        except ReparentError as e:
            self.out.log("error", f"ignored reparent of op {r.op_index}: {e}")
            return
        self.state = new
        self._last_reparent_ns = max(self._last_reparent_ns, r.stamp_ns)
        self.stats.reparents += 1
        differs = pose_difference(r.frame, r.new_parent, r.pose, new, self.pose_tolerance)
        if differs:  # the sender's pose of the frame is not the monitor's own
            self.out.log("warning", differs)
        self.out.log("info", f"reparent: {r.frame} now under {r.new_parent}")

    def on_reparent(self, r: ReparentNote) -> None:
        """Apply ``r`` now, or when the first state stamped after it arrives (any thread)."""
        with self._lock:
            if not self._closed:
                self._on_reparent(r)

    def _on_reparent(self, r: ReparentNote) -> None:
        if r.stamp_ns == 0 or r.stamp_ns < self._last_ns:
            if r.stamp_ns:
                self.stats.late_reparents += 1
                self.out.log(
                    "warning",
                    f"reparent {r.frame} -> {r.new_parent} (t = {self._t(r.stamp_ns):.4f} s) arrived after states up "
                    f"to t = {self._t(self._last_ns):.4f} s were checked: those were judged with the old attachment",
                )
            self._apply(r)  # unstamped, or the states after it were already checked
        else:
            self._hold(r.stamp_ns, r)

    def _hold(self, stamp_ns: int, item: ReparentNote | tuple[WorldState, tuple[np.ndarray, SceneState]]) -> None:
        """Keep ``item`` until the first state stamped after ``stamp_ns`` (in stamp order; ties in arrival order)."""
        self._pending.append((stamp_ns, self.clock(), item))
        self._pending.sort(key=lambda x: x[0])

    def _apply_pending_before(self, stamp_ns: int) -> None:
        while self._pending and self._pending[0][0] < stamp_ns:
            self._apply(self._pending.pop(0)[2])

    def flush_pending(self) -> None:
        """Apply reparents no later state has arrived for within :data:`QUIET_S` (e.g. at the end of a plan).

        Only once the stream has been quiet that long: a monitor still working through a
        backlog of states must not apply a reparent at an earlier configuration."""
        with self._lock:
            now = self.clock()
            while self._pending and now - max(self._pending[0][1], self._last_state_wall) > QUIET_S:
                self._apply(self._pending.pop(0)[2])

    # ------------------------------------------------------------------ states

    def on_joint_state(
        self, names: Sequence[str], positions: Sequence[float], stamp_ns: int, source: str = ""
    ) -> bool | None:
        """Take a received state and check it; None when it was ignored (names and positions
        differ in number), else whether it is valid.  Unknown joint names are logged once each.

        ``source`` names the stream's publisher (its GID): the first state of a new publisher
        (a restarted executor) starts a new stream, and the step from the last state of the
        old one is not a motion, so it is neither certified nor bounded by velocity."""
        with self._lock:
            self.stats.states_received += 1
            return self._take_state(names, positions, stamp_ns, source)

    def _take_state(
        self, names: Sequence[str], positions: Sequence[float], stamp_ns: int, source: str, gap=None
    ) -> bool | None:
        if not self._configure(names, positions, stamp_ns, source):
            self.stats.unchecked_states += 1
            return None
        return self.check_state(stamp_ns, gap)

    def _configure(self, names: Sequence[str], positions: Sequence[float], stamp_ns: int, source: str) -> bool:
        """Move :attr:`q` to a received state (False: ignored, names and positions differ in number)."""
        names = tuple(names)
        if source != self._source:
            if self._source and self._prev is not None:
                self.out.log("info", "a new joint_states publisher: its stream is checked from its first state on")
            self._source, self._prev, self._prev2 = source, None, None
        if len(positions) != len(names):
            if not self._shape_reported:
                self._shape_reported = True
                self.out.log(
                    "warning",
                    f"ignored JointState with {len(names)} names but {len(positions)} positions (reported once)",
                )
            return False
        if self._first_ns is None and stamp_ns > 0:
            self._first_ns = stamp_ns  # time 0 of reports: the first stamped state
        if self._pending:
            self._apply_pending_before(stamp_ns)
        self.q = self._joints.apply(self.q, names, positions)
        self._last_ns = max(self._last_ns, stamp_ns)
        self._last_state_wall = self.clock()
        self._history.append((stamp_ns, self.q.copy()))
        return True

    # ------------------------------------------------------------------ the inbox

    def receive_state(
        self, names: Sequence[str], positions: Sequence[float], stamp_ns: int, source: str = "", sequence: int = 0
    ) -> None:
        """Queue a received state for :meth:`process` (any thread).  ``sequence``: the
        publisher's publication sequence number (0: unknown); a gap in them counts the
        states that never arrived.  Ignored once :meth:`drain` ended (the monitor stopped)."""
        with self._cv:
            if self._closed:
                return
            self.stats.states_received += 1
            if sequence > 0:
                last = self._sequence.get(source)
                if last is not None and sequence > last + 1:
                    self.stats.states_lost += sequence - last - 1
                self._sequence[source] = sequence
                if len(self._sequence) > 64:
                    self._sequence.pop(next(iter(self._sequence)))
            self._inbox.append(("state", (tuple(names), positions, int(stamp_ns), source), self.clock()))
            self._cv.notify()

    def receive_unchecked(self, conflict: str | None, stamp_ns: int) -> None:
        """Queue a state that is not checked (two publishers interleave; ``conflict``: the
        text naming them, starting a new episode) in the order of the states around it (any thread)."""
        with self._cv:
            if self._closed:
                return
            self.stats.states_received += 1
            self._inbox.append(("unchecked", (conflict, stamp_ns), self.clock()))
            self._cv.notify()

    @property
    def backlog(self) -> int:
        """Items received and not processed yet."""
        return len(self._inbox)

    def wait(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for an item in the inbox; True when there is one."""
        with self._cv:
            return self._cv.wait_for(lambda: bool(self._inbox), timeout)

    def process(self, limit: int | None = None, catch_up: bool = False) -> int:
        """Process what the inbox holds (at most ``limit`` items), in order; the number
        processed.  ``catch_up``: certify spans whenever more than one state waits (a
        stopping monitor), not only once the oldest waited :attr:`catch_up_lag`."""
        done = 0
        while limit is None or done < limit:
            with self._lock:  # one item at a time, whichever thread processes (the node's, a drain)
                with self._cv:
                    if not self._inbox:
                        break
                    kind, payload, t_recv = self._inbox[0]
                    lag = self.clock() - t_recv
                    behind = kind == "state" and len(self._inbox) > 1 and (catch_up or lag >= self.catch_up_lag)
                    run = self._run_length() if behind and self._no_span == 0 else 0
                self.stats.max_lag_s = max(self.stats.max_lag_s, lag)
                if self._no_span > 0:
                    self._no_span -= 1
                elif run > 1 and self._span(run):
                    done += self._span_taken
                    continue
                with self._cv:
                    self._inbox.popleft()
                    self._quiet = not self._inbox
                if kind == "state":
                    names, positions, stamp_ns, source = payload  # type: ignore[misc]
                    self._take_state(names, positions, stamp_ns, source)
                else:
                    conflict, stamp_ns = payload  # type: ignore[misc]
                    self._unchecked(conflict, stamp_ns)
            done += 1
        return done

    def drain(self, budget: float = DRAIN_S) -> int:
        """Work through the inbox for at most ``budget`` s: state by state for the first
        half, then with spans certified wherever states wait; what is left is counted in
        ``states_left`` and logged; states that arrive later are not taken (the monitor
        stopped, and its counts stay those of its final report).  Returns that number."""
        start = self.clock()
        deadline = start + budget
        while self._inbox and self.clock() < deadline:
            self.process(limit=8, catch_up=self.clock() >= start + 0.5 * budget)
        with self._cv:
            left = sum(1 for kind, _, _ in self._inbox if kind in ("state", "unchecked"))
            self._inbox.clear()
            self._closed = True  # what arrives from now on comes after the monitor stopped
        if left:
            with self._lock:
                self.stats.states_left += left
            self.out.log("warning", f"stopped with {left} received states not checked (drain budget {budget:g} s)")
        return left

    def _run_length(self) -> int:
        """States at the head of the inbox of one publisher and one name list (under the inbox lock)."""
        head = self._inbox[0][1]
        n = 0
        for kind, payload, _ in self._inbox:
            if kind != "state" or payload[0] != head[0] or payload[3] != head[3] or n >= MAX_SPAN:  # type: ignore[index]
                break
            n += 1
        return n

    def _span(self, run: int) -> bool:
        """Certify the span from the last checked state to one of the ``run`` waiting ones in
        one step (:func:`~tmkit_executor.monitor.span.longest_span`); the states between are
        skipped (their limits and velocities are checked).  False (nothing taken) when not
        even the span to the second waiting state can be certified: the next states are
        checked one by one."""
        prev = self._prev
        if prev is None or self._certifier is None:
            return False
        with self._cv:
            items = [self._inbox[i][1] for i in range(run)]
        names, _, _, source = items[0]  # type: ignore[misc]
        if source != self._source:
            return False
        if self._pending:  # a span ends at or before the next reparent or world takes effect
            until = self._pending[0][0]
            run = next((i for i, it in enumerate(items) if int(it[2]) > until), run)  # type: ignore[index]
            items = items[:run]
        saved_q, saved_last, saved_hist = self.q.copy(), self._last_ns, len(self._history)

        def configure(positions, stamp_ns: int) -> np.ndarray | None:
            return self.q.copy() if self._configure(names, positions, stamp_ns, source) else None

        sp = longest_span(
            prev,
            self._prev2,
            items,
            configure,
            lambda: prev[2] is self.state,
            self.scene,
            self._certifier,
            self._vlim_full * self.velocity_tolerance,
            self._alim_full,
        )
        taken = sp.taken
        # keep the configuration and history up to the span's end; the rest waits in the inbox
        while len(self._history) > saved_hist + taken:
            self._history.pop()
        if not taken:
            self.q, self._last_ns = saved_q, saved_last
            # the next states are checked one by one: 1, then 2, 4, ... while spans keep failing
            self._no_span = self._backoff
            self._backoff = min(2 * self._backoff, MAX_SPAN)
            return False
        self._backoff = 1
        self.q = sp.qs[taken - 1].copy()
        self._last_ns = max(saved_last, sp.stamps[taken - 1])
        with self._cv:
            for _ in range(taken):
                self._inbox.popleft()
        self.stats.states_skipped += taken - 1
        self._quiet = False
        self._prev2 = None  # the span's states are not consecutive samples of the last step
        self.check_state(sp.stamps[taken - 1], sp.gap)
        self._span_taken = taken
        return True

    def check_state(self, stamp_ns: int, gap=None) -> bool:
        """Check the current configuration (stamped ``stamp_ns``) with :attr:`rules`; report a
        new violation.  ``gap``: the certificate of the step to it, when known (a span's)."""
        q, st, stats = self.q, self.state, self.stats
        stats.states_checked += 1
        accel = accelerates(q, stamp_ns, self._prev, self._prev2, self._alim_full)
        prev, self._prev = self._prev, (stamp_ns, q.copy(), st)
        self._prev2 = None if prev is None else (prev[0], prev[1])
        step = StateStep(q, st, stamp_ns, prev, accel, gap)
        viol: Sequence[str] = ()
        for rule in self.rules:  # the first rule that finds violations judges the state
            viol = rule.check(step)
            if viol:
                break
        if not viol:
            self._in_violation = None
        else:
            stats.invalid_states += 1
            key = frozenset(viol)
            if key != self._in_violation:
                self._in_violation = key
                stats.violations += 1
                stats.note(viol)
                self.out.report(self.report(False, viol, stamp_ns))
                self.out.log(
                    "error",
                    f"violation at t = {self._t(stamp_ns):.4f} s (state {stats.states_checked}): {'; '.join(viol)}",
                )
        self._clearance(q, st)
        return not viol

    def _clearance(self, q: np.ndarray, st: SceneState) -> None:
        if not self._quiet:
            return  # behind: the checks first (a distance query costs ~100 boolean checks)
        now = self.clock()
        if now >= self._next_clearance:
            self._next_clearance = now + self.clearance_period
            c = self.checker.clearance(q, st)
            self.stats.clearance_queries += 1
            if c.pair is not None and c.distance < self.stats.min_distance:
                self.stats.min_distance, self.stats.closest_pair = c.distance, c.pair

    # ------------------------------------------------------------------ sources and reports

    def unchecked(self, conflict: str | None = None, stamp_ns: int = 0) -> None:
        """A state not checked because two sources interleave; ``conflict`` (the text naming
        them) starts a new conflict episode and is reported."""
        with self._lock:
            self.stats.states_received += 1
            self._unchecked(conflict, stamp_ns)

    def _unchecked(self, conflict: str | None, stamp_ns: int) -> None:
        self.stats.unchecked_states += 1
        if conflict is not None:
            self.stats.source_conflicts += 1
            self.stats.note([conflict])
            self.out.report(self.report(False, [conflict], stamp_ns))

    def _t(self, stamp_ns: int) -> float:
        return 0.0 if self._first_ns is None else (stamp_ns - self._first_ns) * 1e-9

    def report(self, ok: bool, violations: Sequence[str], stamp_ns: int) -> Report:
        """A report at ``stamp_ns`` with the running counts."""
        md = self.stats.min_distance
        return Report(
            ok,
            list(violations),
            -1,
            -1,
            self._t(stamp_ns),
            md if math.isfinite(md) else None,
            self.stats.states_checked,
            stamp_ns,
            self.stats.as_dict(),
        )

    def summary_report(self, final: bool = False) -> Report:
        """The running summary: ok when no violation so far; violations lists what was seen.
        ``final``: the last one (the monitor stops)."""
        with self._lock:
            s = self.stats
            r = self.report(s.violations == 0, s.seen, self._last_ns)
        assert r.monitor is not None
        r.monitor["final"] = bool(final)
        return r
