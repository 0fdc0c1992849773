"""Controller mode: command a joint trajectory controller and follow the robot's joint states (ROS-free).

In its own mode the executor *is* the robot: it streams the states.  In controller mode
(:class:`ControllerRunner`, handed to :class:`~tmkit_executor.execution.Executor` as its
``runner``) a real or simulated arm moves, and the executor watches it:

1. **Before anything is sent** the controller must be reachable (:meth:`RobotLink.ready`:
   a subscriber on its command topic, or its action server) and the robot's state fresh
   (one within ``feedback_timeout``); otherwise the plan is refused.
2. **Per motion**, the robot must be at the motion's start (every joint within
   ``start_tolerance`` of the checked plan; for the first motion the plan is refused,
   later the goal aborts); then the motion's checked, timed trajectory goes to the
   controller, to start ``lead_time`` from now.
3. **Tracking.** Each measured state (the robot's ``joint_states``, taken as the truth)
   is compared with the timed plan at its stamp: every joint within its
   **path tolerance** while the motion runs; once its time is over, every joint within
   its **goal tolerance** within ``goal_time_tolerance`` seconds (then the motion is
   done), as ``control_msgs/FollowJointTrajectory`` defines them.
4. **Events** (reparents, actions) are emitted when the robot has reached the motion
   before them, stamped with that measured state, and the world follows the measured
   configuration.
5. **Stops.** On a tolerance violation, a cancel, or lost feedback (no state for
   ``feedback_timeout`` seconds) the controller gets a **hold trajectory** at the last
   measured state (one point, at rest), and the goal ends with a result that says
   which: aborted (violation, lost feedback) or canceled.  After a hold, the runner
   waits up to ``settle_time`` for the arm to come to rest (:data:`REST_MOTION` over
   :data:`REST_STATES` states), so the world says where it stopped.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from tmkit_planner.checker import StateCheck
from tmkit_planner.scene import SceneModel

from .execution import Refusal
from .stream import EventKind, Schedule, StreamEvent, StreamProgress, StreamResult, StreamStatus

#: The arm is at rest after a hold when no joint moved more than REST_MOTION (rad) over REST_STATES states.
REST_MOTION = 1e-4
REST_STATES = 10
#: A measured position this far (rad or m) beyond a joint limit is taken at the limit (a servo
#: settling on a limit overshoots it a little; the monitor's limit_tolerance for a robot's stream).
LIMIT_SLACK = 1e-3

__all__ = [
    "LIMIT_SLACK",
    "REST_MOTION",
    "REST_STATES",
    "ControllerRunner",
    "ControllerSettings",
    "GripResult",
    "Measured",
    "OwnGripper",
    "RobotLink",
    "TrackingStats",
    "own_gripper",
    "parse_tolerances",
]


@dataclass(frozen=True)
class OwnGripper:
    """A gripper with a controller of its own (the scene's ``robot.gripper_controller``): one finger
    joint (others mimic it) driven by a ``control_msgs/action/GripperCommand`` action named
    ``action``, whose goals carry the joint's position and ``max_effort``."""

    action: str
    joint: str
    index: int
    #: the joints that move with it (the finger joint and those mimicking it), scene indices
    indices: tuple[int, ...]
    max_effort: float
    lower: float
    upper: float
    max_velocity: float


def own_gripper(scene: SceneModel) -> OwnGripper | None:
    """The scene's gripper when ``robot.gripper_controller`` says it has its own controller, else None.

    Raises ValueError when the robot has no finger joint for it, or more than one (a
    GripperCommand moves one joint; others must mimic it)."""
    spec = getattr(scene.spec.robot, "gripper_controller", None)
    if spec is None:
        return None
    from tmkit_planner.semantics.gripper import gripper_of

    where = f"{scene.filename}: robot.gripper_controller"
    g = gripper_of(scene)
    if g is None:
        raise ValueError(
            f"{where}: the robot has no finger joint (a joint outside the group that moves a gripper_links "
            "link, with finite limits)"
        )
    if len(g.variables) != 1:
        raise ValueError(
            f"{where}: a GripperCommand moves one joint, the gripper has {len(g.variables)} "
            f"({', '.join(g.variables)}); the others must mimic one of them"
        )
    joint = g.variables[0]
    i = scene.joint_names.index(joint)
    moved = (i, *sorted(m.index for m in scene.mimics if m.master == i))
    effort = float(scene.model.effortLimit[scene.model.joints[scene.model.getJointId(joint)].idx_v])
    if spec.max_effort is not None:
        effort = float(spec.max_effort)
    vmax = float(scene.model.velocityLimit[scene.model.joints[scene.model.getJointId(joint)].idx_v])
    return OwnGripper(
        action=spec.action,
        joint=joint,
        index=i,
        indices=moved,
        max_effort=effort,
        lower=float(scene.lower[i]),
        upper=float(scene.upper[i]),
        max_velocity=vmax if math.isfinite(vmax) and vmax > 0 else 0.1,
    )


@dataclass(frozen=True)
class GripResult:
    """How a gripper goal ended: ``status`` ``succeeded``, ``aborted``, ``canceled`` or ``rejected``;
    the GripperCommand result's fields (position, effort, stalled, reached_goal)."""

    status: str
    position: float = math.nan
    effort: float = math.nan
    stalled: bool = False
    reached_goal: bool = False


@dataclass(frozen=True)
class ControllerSettings:
    """Tolerances and times of controller mode (the executor node's parameters).

    ``path_tolerance``/``goal_tolerance``: rad (m for prismatic joints) per joint, in the
    scene's joint order.  Times in seconds.
    """

    path_tolerance: np.ndarray
    goal_tolerance: np.ndarray
    start_tolerance: float = 0.01
    goal_time_tolerance: float = 1.0
    feedback_timeout: float = 0.5
    lead_time: float = 0.1
    settle_time: float = 1.0
    #: s a gripper goal (robot.gripper_controller) may take beyond its planned duration
    gripper_timeout: float = 5.0


def parse_tolerances(text: str, joint_names: Sequence[str], default: float, what: str) -> np.ndarray:
    """Per-joint tolerances: ``default`` for every joint, overridden by ``text``
    (``"joint=value,joint=value"``).  Raises ValueError naming the parameter and the entry."""
    tol = np.full(len(joint_names), float(default))
    if not (math.isfinite(default) and default > 0):
        raise ValueError(f"{what}: the tolerance must be a positive number, got {default}")
    for i, item in enumerate(t for t in text.replace(";", ",").split(",") if t.strip()):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise ValueError(f"{what}: entry {i + 1} {item.strip()!r} is not joint=value")
        if name not in joint_names:
            raise ValueError(f"{what}: unknown joint {name!r}; joints: {', '.join(joint_names)}")
        try:
            v = float(value)
        except ValueError:
            raise ValueError(f"{what}: {name}: {value.strip()!r} is not a number") from None
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{what}: {name}: the tolerance must be a positive number, got {value.strip()}")
        tol[list(joint_names).index(name)] = v
    return tol


@dataclass(frozen=True)
class Measured:
    """One state of the robot: every scene joint's position (scene order), its stamp, a sequence
    number and when it arrived (the executor's clock; 0: at its stamp)."""

    q: np.ndarray
    stamp_ns: int
    seq: int
    received_ns: int = 0


class RobotLink(Protocol):
    """How the runner reaches the robot (the executor node: topics or an action)."""

    def now_ns(self) -> int: ...

    def ready(self) -> str | None:
        """None when the controller can be commanded, else why not."""

    def latest(self) -> Measured | None: ...

    def wait_state(self, after_seq: int, timeout: float) -> Measured | None:
        """The first state newer than ``after_seq``, waiting up to ``timeout`` s (None: none came)."""

    def send(self, joint_names: Sequence[str], times, positions, velocities, accelerations, start_ns: int) -> None: ...

    def hold(self, joint_names: Sequence[str], positions) -> None:
        """Stop the arm at ``positions`` (a one-point trajectory, at rest)."""

    def motion_failed(self) -> str | None:
        """Why the controller gave up the motion last sent (an action's rejection or abort), else None."""

    def grip(self, position: float, max_effort: float) -> None:
        """Send a goal to the gripper's own controller (robot.gripper_controller)."""

    def grip_result(self) -> GripResult | None:
        """How the last gripper goal ended (None: not yet)."""

    def cancel_grip(self) -> None:
        """Cancel the running gripper goal (the gripper stops where it is)."""


@dataclass
class TrackingStats:
    """Tracking errors of the last goal: per joint (scene order) max and RMS, in rad."""

    joint_names: tuple[str, ...]
    max_error: np.ndarray
    sum_sq: np.ndarray = field(repr=False)
    samples: int = 0

    @classmethod
    def empty(cls, names: Sequence[str]) -> TrackingStats:
        return cls(tuple(names), np.zeros(len(names)), np.zeros(len(names)), 0)

    def add(self, err: np.ndarray) -> None:
        self.max_error = np.maximum(self.max_error, err)
        self.sum_sq += err * err
        self.samples += 1

    @property
    def rms_error(self) -> np.ndarray:
        return np.sqrt(self.sum_sq / self.samples) if self.samples else np.zeros_like(self.max_error)

    def as_dict(self) -> dict:
        return {
            "samples": self.samples,
            "max_rad": dict(zip(self.joint_names, self.max_error.tolist(), strict=True)),
            "rms_rad": dict(zip(self.joint_names, self.rms_error.tolist(), strict=True)),
        }


class _Stop(Exception):
    def __init__(self, status: StreamStatus, message: str, tick: int):
        super().__init__(message)
        self.status = status
        self.message = message
        self.tick = tick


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
        self.gripper = own_gripper(scene)
        self._gripper_joints = (
            frozenset(scene.joint_names[i] for i in self.gripper.indices) if self.gripper else frozenset()
        )
        self._gripping = False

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

    def _worst(self, err: np.ndarray, tol: np.ndarray) -> tuple[int, float]:
        ratio = err / tol
        j = int(np.argmax(ratio))
        return j, float(err[j])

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
            {v for m in schedule.motions for v in m.motion.variables if v not in self._gripper_joints},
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
                    raise _Stop(StreamStatus.CANCELLED, "cancelled", max(span.first_tick - 1, 0))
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
                    raise _Stop(StreamStatus.VIOLATION, msg, span.first_tick)
                if span.n_ticks > 1:
                    sent = True
                    if self._gripper_joints and set(span.motion.variables) <= self._gripper_joints:
                        meas = self._grip(span, s, meas, cancel, prog, schedule)
                    else:
                        meas = self._follow(span, s, meas, cancel, prog, schedule, commanded)
                last_tick = span.last_tick
                ops_done = max(ops_done, span.op_index + 1)
                prog.ops_done = ops_done
            emit_until(len(schedule), meas)
            ops_done = schedule.n_ops
            prog.ops_done = ops_done
            prog.tick = len(schedule)
        except _Stop as stop:
            status = stop.status
            violation_tick = stop.tick if stop.status is StreamStatus.VIOLATION else None
            if stop.status is StreamStatus.VIOLATION:
                violation = StateCheck(False, [stop.message])
            last_tick = max(stop.tick - 1, 0) if stop.status is StreamStatus.VIOLATION else stop.tick
            meas = self.link.latest() or meas
            if self._gripping:
                self.link.cancel_grip()
                self._gripping = False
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
        """Command one motion and track it until its goal is reached; raises :class:`_Stop`."""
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
                raise _Stop(
                    StreamStatus.VIOLATION,
                    f"lost feedback: no joint_states from the robot for {s.feedback_timeout:g} s (feedback_timeout) "
                    f"during op {span.op_index}; the arm was told to hold",
                    tick_now,
                )
            meas = nxt
            if cancel is not None and cancel.is_set():
                raise _Stop(StreamStatus.CANCELLED, "cancelled", tick_now)
            failed = self.link.motion_failed()
            if failed is not None:
                raise _Stop(StreamStatus.VIOLATION, f"op {span.op_index}: {failed}; the arm was told to hold", tick_now)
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
                    j, e = self._worst(err, s.path_tolerance)
                    raise _Stop(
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
                j, e = self._worst(gerr, s.goal_tolerance)
                raise _Stop(
                    StreamStatus.VIOLATION,
                    f"goal tolerance not reached at op {span.op_index} within goal_time_tolerance "
                    f"({s.goal_time_tolerance:g} s): {names[j]} is {e:.4f} rad from the goal "
                    f"(goal_tolerance {s.goal_tolerance[j]:g})",
                    span.last_tick,
                )

    def _grip(self, span, s: ControllerSettings, meas: Measured, cancel, prog, schedule) -> Measured:
        """A motion of the gripper's joints alone, as a goal to its own controller: wait for its
        result, then for the measured fingers within the goal tolerance (within
        ``goal_time_tolerance``); the other joints must hold within their path tolerance."""
        g = self.gripper
        assert g is not None
        names = self.scene.joint_names
        final = schedule.positions[span.last_tick]
        target = float(final[g.index])
        self.link.grip(target, g.max_effort)
        self._gripping = True
        others = np.ones(len(names), dtype=bool)
        others[list(g.indices)] = False
        deadline_ns = self.link.now_ns() + int((span.interpolation.duration + s.gripper_timeout) * 1e9)
        result: GripResult | None = None
        result_ns = 0
        prog.op_index = span.op_index
        while True:
            nxt = self.link.wait_state(meas.seq, s.feedback_timeout)
            if nxt is None:
                raise _Stop(
                    StreamStatus.VIOLATION,
                    f"lost feedback: no joint_states from the robot for {s.feedback_timeout:g} s (feedback_timeout) "
                    f"during op {span.op_index}; the arm was told to hold",
                    span.first_tick,
                )
            meas = nxt
            prog.tick = span.first_tick + 1
            if cancel is not None and cancel.is_set():
                raise _Stop(StreamStatus.CANCELLED, "cancelled", span.first_tick)
            err = np.where(others, np.abs(meas.q - span.q_base), 0.0)
            if (err > s.path_tolerance).any():
                j, e = self._worst(err, s.path_tolerance)
                raise _Stop(
                    StreamStatus.VIOLATION,
                    f"path tolerance violated at op {span.op_index} while the gripper moves: {names[j]} is "
                    f"{e:.4f} rad from the plan (path_tolerance {s.path_tolerance[j]:g})",
                    span.first_tick,
                )
            now = self.link.now_ns()
            if result is None:
                result = self.link.grip_result()
                result_ns = now
            if result is None:
                if now > deadline_ns:
                    raise _Stop(
                        StreamStatus.VIOLATION,
                        f"the gripper ({g.action}) did not finish op {span.op_index} within its planned "
                        f"{span.interpolation.duration:.2f} s plus {s.gripper_timeout:g} s",
                        span.first_tick,
                    )
                continue
            if result.status in ("rejected", "canceled"):
                self._gripping = False
                raise _Stop(
                    StreamStatus.VIOLATION,
                    f"the gripper's controller ({g.action}) {result.status} the goal of op {span.op_index}",
                    span.first_tick,
                )
            self._gripping = False
            gerr = np.abs(meas.q - final)
            if (gerr <= s.goal_tolerance).all():
                if result.stalled:
                    self.log("info", f"op {span.op_index}: the gripper stalled at {result.position:.5f} (holding)")
                prog.tick = span.last_tick + 1
                return meas
            if (now - result_ns) * 1e-9 > s.goal_time_tolerance:
                j, e = self._worst(gerr, s.goal_tolerance)
                raise _Stop(
                    StreamStatus.VIOLATION,
                    f"goal tolerance not reached at op {span.op_index}: the gripper ({g.action}) ended "
                    f"{result.status} at {result.position:.5f} (reached_goal {str(result.reached_goal).lower()}, "
                    f"stalled {str(result.stalled).lower()}), {names[j]} is {e:.4f} from the goal "
                    f"(goal_tolerance {s.goal_tolerance[j]:g})",
                    span.last_tick,
                )

    def _hold(self, s: ControllerSettings, commanded: list[str], why: str) -> Measured | None:
        """Send the hold trajectory at the last measured state; wait up to ``settle_time`` for the arm to stop."""
        last = self.link.latest()
        if last is None:
            return None
        idx = [self.scene.joint_names.index(n) for n in commanded] or [
            i for i, n in enumerate(self.scene.joint_names) if n not in self._gripper_joints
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


def tolerance_summary(tol: np.ndarray, names: Sequence[str]) -> str:
    """``0.05 rad`` when all are equal, else ``joint=value,...``."""
    if np.all(tol == tol[0]):
        return f"{tol[0]:g} rad"
    return ",".join(f"{n}={v:g}" for n, v in zip(names, tol.tolist(), strict=True))


def settings_of(values: Mapping[str, object], joint_names: Sequence[str]) -> ControllerSettings:
    """The :class:`ControllerSettings` of parameter values (names as the executor node's); raises ValueError."""
    return ControllerSettings(
        path_tolerance=parse_tolerances(
            str(values.get("joint_path_tolerances", "")),
            joint_names,
            float(values["path_tolerance"]),
            "joint_path_tolerances",
        ),
        goal_tolerance=parse_tolerances(
            str(values.get("joint_goal_tolerances", "")),
            joint_names,
            float(values["goal_tolerance"]),
            "joint_goal_tolerances",
        ),
        start_tolerance=float(values["start_tolerance"]),
        goal_time_tolerance=float(values["goal_time_tolerance"]),
        feedback_timeout=float(values["feedback_timeout"]),
    )
