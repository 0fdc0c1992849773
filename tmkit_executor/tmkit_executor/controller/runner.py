"""Controller mode's runner: plays a schedule on a robot through a :class:`~.link.RobotLink` (ROS-free).

See :mod:`tmkit_executor.controller` for the rules (readiness, start, tracking, events, stops).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from tmkit_planner.checker import StateCheck
from tmkit_planner.scene import SceneModel

from ..admission import Refusal
from ..stream import EventKind, Schedule, StreamEvent, StreamProgress, StreamResult, StreamStatus
from .gripper import GripperPath
from .link import Measured, RobotLink
from .settings import ControllerSettings
from .tracking import Stop, TrackingStats, worst

__all__ = ["REST_MOTION", "REST_STATES", "ControllerRunner"]

#: The arm is at rest after a hold when no joint moved more than REST_MOTION (rad) over REST_STATES states.
REST_MOTION = 1e-4
REST_STATES = 10


class ControllerRunner:
    """Runs a schedule on a robot through ``link`` (see the module docstring).

    Called like :func:`tmkit_executor.stream.run_stream`; returns a
    :class:`~tmkit_executor.stream.StreamResult` whose ``last_q`` is the last measured
    configuration.  ``stats`` holds the tracking errors of the last goal.
    """

    def __init__(self, scene: SceneModel, link: RobotLink, settings: Callable[[], ControllerSettings]):
        self.scene = scene
        self.link = link
        self.settings = settings
        self.stats = TrackingStats.empty(scene.joint_names)
        self.log: Callable[[str, str], None] = lambda level, text: None
        self.on_stats: Callable[[TrackingStats], None] | None = None  # called at the end of every goal
        #: the gripper's own controller (robot.gripper_controller): finger motions become its goals
        self._grip = GripperPath(scene)
        self.gripper = self._grip.gripper

    # ------------------------------------------------------------------ helpers

    def _fresh(self, s: ControllerSettings) -> Measured | None:
        """The robot's state, received at most ``feedback_timeout`` ago; else the next one
        within ``feedback_timeout`` from now (the goal's own checks may have kept this
        process from taking states for a moment), else None."""
        m = self.link.latest()
        if m is not None and (self.link.now_ns() - (m.received_ns or m.stamp_ns)) * 1e-9 <= s.feedback_timeout:
            return m
        return self.link.wait_state(-1 if m is None else m.seq, s.feedback_timeout)

    def _robot_now_ns(self, meas: Measured) -> int:
        """Now in the robot's clock: the stamp of its latest state (or ``meas``) plus the time since it came."""
        m = self.link.latest() or meas
        return m.stamp_ns + max(self.link.now_ns() - (m.received_ns or m.stamp_ns), 0)

    # ------------------------------------------------------------------ the run

    def __call__(
        self,
        schedule: Schedule,
        sink,
        checker=None,
        cancel: threading.Event | None = None,
        progress: StreamProgress | None = None,
        on_start: Callable[[int], None] | None = None,
        **_,
    ) -> StreamResult:
        s = self.settings()
        names = self.scene.joint_names
        prog = progress if progress is not None else StreamProgress()
        prog.total_ticks = len(schedule)
        self.stats = TrackingStats.empty(names)
        why = self.link.ready()
        if why is not None:
            raise Refusal(f"controller not reachable: {why}; nothing was sent")
        meas = self._fresh(s)
        if meas is None:
            raise Refusal(
                f"no joint_states from the robot within feedback_timeout ({s.feedback_timeout:g} s); nothing was sent"
            )
        if on_start is not None:
            on_start(time.monotonic_ns())
        base_ns = getattr(sink, "base_ns", self.link.now_ns())
        commanded = sorted(
            {v for m in schedule.motions for v in m.motion.variables if v not in self._grip.joints},
            key=names.index,
        )
        events = schedule.events
        ev_i = 0
        n_events = 0
        ops_done = 0
        sent = False
        wall0 = time.perf_counter()
        last_tick = -1
        status = StreamStatus.DONE
        violation: StateCheck | None = None
        violation_tick: int | None = None

        def emit_until(tick: int, m: Measured) -> None:
            nonlocal ev_i, n_events, ops_done
            while ev_i < len(events) and events[ev_i].tick <= tick:
                ev = events[ev_i]
                self._event(sink, ev, m.stamp_ns - base_ns, m.q)
                ev_i += 1
                n_events += 1
                ops_done = max(ops_done, ev.op_index + 1)
                prog.ops_done = ops_done

        try:
            for span in schedule.motions:
                emit_until(span.first_tick, meas)
                if cancel is not None and cancel.is_set():
                    raise Stop(StreamStatus.CANCELLED, "cancelled", max(span.first_tick - 1, 0))
                q_start = schedule.positions[span.first_tick]
                err = np.abs(meas.q - q_start)
                if (err > s.start_tolerance).any():
                    j = int(np.argmax(err))
                    msg = (
                        f"the robot is not at the start of op {span.op_index}: {names[j]} is at {meas.q[j]:.4f}, "
                        f"the plan starts at {q_start[j]:.4f} (start_tolerance {s.start_tolerance:g} rad)"
                    )
                    if not sent:
                        raise Refusal(msg + "; nothing was sent", op_index=span.op_index, waypoint_index=0)
                    raise Stop(StreamStatus.VIOLATION, msg, span.first_tick)
                if span.n_ticks > 1:
                    sent = True
                    if self._grip.moves(span.motion.variables):
                        meas = self._grip.follow(self.link, span, s, meas, cancel, prog, schedule, self.log)
                    else:
                        meas = self._follow(span, s, meas, cancel, prog, schedule, commanded)
                last_tick = span.last_tick
                ops_done = max(ops_done, span.op_index + 1)
                prog.ops_done = ops_done
            emit_until(len(schedule), meas)
            ops_done = schedule.n_ops
            prog.ops_done = ops_done
            prog.tick = len(schedule)
        except Stop as stop:
            status = stop.status
            violation_tick = stop.tick if stop.status is StreamStatus.VIOLATION else None
            if stop.status is StreamStatus.VIOLATION:
                violation = StateCheck(False, [stop.message])
            last_tick = max(stop.tick - 1, 0) if stop.status is StreamStatus.VIOLATION else stop.tick
            meas = self.link.latest() or meas
            self._grip.stop(self.link)
            if sent:
                meas = self._hold(s, commanded, stop.message) or meas
        if status is StreamStatus.DONE:
            last_state = schedule.final_state
        else:
            si = int(schedule.state_index[min(max(last_tick, 0), len(schedule) - 1)]) if len(schedule) else 0
            if ev_i > 0:
                si = max(si, events[ev_i - 1].state_index)
            last_state = schedule.states[si]
        if self.stats.samples:
            worst = int(np.argmax(self.stats.max_error))
            self.log(
                "info",
                f"tracking error: max {self.stats.max_error[worst]:.5f} rad ({names[worst]}), "
                f"RMS {float(np.sqrt(np.mean(self.stats.rms_error**2))):.5f} rad over {self.stats.samples} states",
            )
        if self.on_stats is not None:
            self.on_stats(self.stats)
        return StreamResult(
            status=status,
            ticks=max(last_tick + 1, 0),
            events=n_events,
            ops_done=ops_done,
            checks=self.stats.samples,
            missed_ticks=0,
            lateness_ns=np.zeros(0, dtype=np.int64),
            wall_s=time.perf_counter() - wall0,
            last_tick=last_tick,
            last_q=meas.q.copy(),
            last_state=last_state,
            violation=violation,
            violation_tick=violation_tick,
        )

    def _event(self, sink, ev: StreamEvent, offset_ns: int, q: np.ndarray) -> None:
        if ev.kind is EventKind.REPARENT:
            sink.event(ev, offset_ns, q=q)
        else:
            sink.event(ev, offset_ns)

    def _follow(self, span, s: ControllerSettings, meas: Measured, cancel, prog, schedule, commanded) -> Measured:
        """Command one motion and track it until its goal is reached; raises :class:`Stop`."""
        names = self.scene.joint_names
        mo = span.motion
        it = span.interpolation
        # the start in the robot's clock: its latest state's stamp plus the time since that state
        # came (a robot whose clock is offset from this one, or a sim behind real time, still
        # starts lead_time ahead in its own clock, where its states' stamps are compared)
        start_ns = self._robot_now_ns(meas) + int(s.lead_time * 1e9)
        self.link.send(mo.variables, it.times - it.times[0], mo.waypoints, mo.velocities, mo.accelerations, start_ns)
        duration = it.duration
        q_des = span.q_base.copy()
        idx = span.indices
        mi, ma, mm, mo_ = span.mimic
        final = schedule.positions[span.last_tick]
        while True:
            nxt = self.link.wait_state(meas.seq, s.feedback_timeout)
            tick_now = min(
                span.first_tick + max(int((self._robot_now_ns(meas) - start_ns) * 1e-9 * span.rate), 0),
                span.last_tick,
            )
            if nxt is None:
                raise Stop(
                    StreamStatus.VIOLATION,
                    f"lost feedback: no joint_states from the robot for {s.feedback_timeout:g} s (feedback_timeout) "
                    f"during op {span.op_index}; the arm was told to hold",
                    tick_now,
                )
            meas = nxt
            if cancel is not None and cancel.is_set():
                raise Stop(StreamStatus.CANCELLED, "cancelled", tick_now)
            failed = self.link.motion_failed()
            if failed is not None:
                raise Stop(StreamStatus.VIOLATION, f"op {span.op_index}: {failed}; the arm was told to hold", tick_now)
            t = (meas.stamp_ns - start_ns) * 1e-9
            qq, _, _, _ = it.sample_at(it.times[0] + min(max(t, 0.0), duration))
            q_des[idx] = qq
            if len(mi):
                q_des[mi] = mm * q_des[ma] + mo_
            err = np.abs(meas.q - q_des)
            tick = min(span.first_tick + max(int(round(t * span.rate)), 0), span.last_tick)
            prog.tick = tick + 1
            prog.op_index = span.op_index
            if t <= duration:
                self.stats.add(err)
                if (err > s.path_tolerance).any():
                    j, e = worst(err, s.path_tolerance)
                    raise Stop(
                        StreamStatus.VIOLATION,
                        f"path tolerance violated at op {span.op_index}, t = {max(t, 0.0):.3f} s: {names[j]} is "
                        f"{e:.4f} rad from the plan (path_tolerance {s.path_tolerance[j]:g})",
                        tick,
                    )
                continue
            gerr = np.abs(meas.q - final)
            if (gerr <= s.goal_tolerance).all():
                return meas
            if t > duration + s.goal_time_tolerance:
                j, e = worst(gerr, s.goal_tolerance)
                raise Stop(
                    StreamStatus.VIOLATION,
                    f"goal tolerance not reached at op {span.op_index} within goal_time_tolerance "
                    f"({s.goal_time_tolerance:g} s): {names[j]} is {e:.4f} rad from the goal "
                    f"(goal_tolerance {s.goal_tolerance[j]:g})",
                    span.last_tick,
                )

    def _hold(self, s: ControllerSettings, commanded: list[str], why: str) -> Measured | None:
        """Send the hold trajectory at the last measured state; wait up to ``settle_time`` for the arm to stop."""
        last = self.link.latest()
        if last is None:
            return None
        idx = [self.scene.joint_names.index(n) for n in commanded] or [
            i for i, n in enumerate(self.scene.joint_names) if n not in self._grip.joints
        ]
        names = [self.scene.joint_names[i] for i in idx]
        self.link.hold(names, last.q[idx])
        self.log("warning", f"the arm holds at its last measured state ({why})")
        # at rest: no joint moved more than REST_MOTION over the last REST_STATES states
        deadline_ns = self.link.now_ns() + int(s.settle_time * 1e9)  # the node's clock: simulated time too
        window = [last]
        while self.link.now_ns() < deadline_ns:
            nxt = self.link.wait_state(window[-1].seq, max(deadline_ns - self.link.now_ns(), 0) * 1e-9)
            if nxt is None:
                break
            window = [*window[-(REST_STATES - 1) :], nxt]
            if len(window) == REST_STATES and float(np.abs(window[-1].q - window[0].q).max()) < REST_MOTION:
                break
        prev = window[-1]
        return prev
