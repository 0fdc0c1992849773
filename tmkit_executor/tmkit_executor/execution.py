"""The executor's job logic, free of ROS: refuse, check, schedule, stream and report one plan.

An :class:`Executor` owns the robot's current configuration, its scene state and
the world (:class:`~tmkit_planner.scene.world.WorldModel`); it runs one :class:`Job` at a
time on its own thread.  A job goes through these steps, and the first one that
fails refuses the plan with a :class:`Report` naming why:

1. the request could be read, the plan text parses, the plan has ops, the goal's
   ``speed_scale`` is within the bounds every request has (steps 1 to 3:
   :func:`tmkit_executor.admission.admit`);
2. a leading one-waypoint motion (the start header) matches where the robot is, and
   the world the plan was made for (``ExecutionRequest.world``, or the plan text's
   ``tmkit-world`` header: :mod:`tmkit_planner.scene.assumed`) is the world the
   executor holds, frame by frame;
3. timed motions are valid (finite, increasing, bounded times; velocities within
   the limits);
4. the schedule can be built (names, timing);
5. limits, collisions and jumps along the plan's waypoints, then along the
   interpolated path that is streamed (``allow_unchecked`` streams anyway, with a
   warning);
6. the stream, checked state by state (:func:`~tmkit_executor.stream.run_stream`);
7. the final report, an action-failed event for a stopped action, the world.

Everything the executor sends goes to an :class:`ExecutionOutput` (the executor
node publishes it over ROS; a test collects it in lists).
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tmkit_planner import defaults
from tmkit_planner.checker import DEFAULT_JUMP_TOLERANCE, Checker, check_plan_with
from tmkit_planner.checker.budget import CheckBudget, CheckBudgetExceeded, CheckCanceled
from tmkit_planner.planfile import Plan
from tmkit_planner.scene import SceneModel, SceneState
from tmkit_planner.scene.world import WorldModel, WorldState

from .admission import ExecutionRequest, Refusal, admit, plan_text_refusal, speed_scale_refusal
from .report import Report
from .stream import (
    DEFAULT_RATE,
    EventKind,
    Schedule,
    ScheduleError,
    StreamEvent,
    StreamProgress,
    StreamResult,
    StreamStatus,
    build_schedule,
    check_schedule_path,
    run_stream,
    set_realtime_priority,
)

__all__ = [
    "ExecutionOutput",
    "ExecutionRequest",
    "ExecutionSettings",
    "Executor",
    "Job",
    "JobResult",
    "Refusal",
    "plan_text_refusal",
    "speed_scale_refusal",
]


@dataclass
class JobResult:
    """The outcome of one executed (or refused) plan."""

    success: bool
    status: str  # succeeded, rejected, aborted, canceled
    message: str
    ops_executed: int
    report: Report
    stream: StreamResult | None = None
    schedule: Schedule | None = None
    world_version: int = 0  # the world published when the goal ended


@dataclass(frozen=True)
class ExecutionSettings:
    """The settings a job reads when it starts (the node's parameters)."""

    rate: float = float(DEFAULT_RATE)
    speed_scale: float = 1.0
    check_resolution: float = defaults.CHECK_RESOLUTION
    jump_tolerance: float = DEFAULT_JUMP_TOLERANCE
    world_position_tolerance: float = defaults.WORLD_POSITION_TOLERANCE
    world_angle_tolerance: float = defaults.WORLD_ANGLE_TOLERANCE
    allow_unchecked: bool = False
    stream_priority: int = 0
    report_period: float = 1.0  # seconds of plan time between running reports; 0: none
    check_cpu_limit: float = defaults.CHECK_CPU_LIMIT  # CPU seconds of one goal's schedule and pre-check


class ExecutionOutput(Protocol):
    """Where an :class:`Executor` sends what it produces; every stamp is in nanoseconds."""

    def now_ns(self) -> int: ...

    def joint_state(self, q: np.ndarray, qd: np.ndarray, stamp_ns: int) -> None: ...

    def reparent(self, event: StreamEvent, stamp_ns: int) -> None: ...

    def action(self, event: StreamEvent, stamp_ns: int, failed: str | None = None) -> None:
        """An action started or finished (``event.kind``), or ``failed`` with this message."""

    def report(self, report: Report) -> None: ...

    def world(self, world: WorldState) -> None: ...

    def log(self, level: str, text: str) -> None:
        """``level``: info, warning or error."""


class Job:
    """One plan being validated and streamed on its own thread."""

    def __init__(self, request: ExecutionRequest):
        self.request = request
        self.cancel = threading.Event()
        self.done = threading.Event()
        self.progress = StreamProgress()
        self.schedule: Schedule | None = None
        self.result: JobResult | None = None
        self.streaming = False
        self.thread: threading.Thread | None = None

    def wait(self, timeout: float | None = None) -> JobResult | None:
        self.done.wait(timeout)
        return self.result

    @property
    def op_count(self) -> int:
        return self.schedule.n_ops if self.schedule is not None else 0


class _Sink:
    """A schedule's states and events to the output; stamps are output-clock base + schedule offset."""

    def __init__(self, executor: Executor, schedule: Schedule, report_period: float):
        self.executor = executor
        self.out = executor.out
        self.schedule = schedule
        self.base_ns = 0
        # a running report every report_period of plan time (ticks); 0 = none
        self.report_every = max(1, int(round(report_period / schedule.period))) if report_period > 0 else 0

    def on_start(self, t0_mono_ns: int) -> None:
        # the output clock at the monotonic instant t0 of tick 0 (on the clock of the stream:
        # the executor's for the built-in one, the real one for a runner)
        now_mono = self.executor.clock() if self.executor.runner is None else time.monotonic_ns()
        self.base_ns = self.out.now_ns() + (t0_mono_ns - now_mono)

    def state(self, tick: int, q: np.ndarray, qd: np.ndarray, offset_ns: int) -> None:
        stamp_ns = self.base_ns + offset_ns
        self.out.joint_state(q, qd, stamp_ns)
        if self.report_every and tick > 0 and tick % self.report_every == 0:
            # every state up to this one passed the online check (a violation stops before publishing)
            sch = self.schedule
            self.out.report(
                Report(
                    True,
                    [],
                    int(sch.op_index[tick]),
                    int(sch.waypoint_index[tick]),
                    sch.time(tick),
                    None,
                    tick + 1,
                    stamp_ns,
                )
            )

    def event(self, ev: StreamEvent, offset_ns: int, q: np.ndarray | None = None) -> None:
        """An event; a reparent's world has ``q`` (controller mode: the measured configuration)
        or the schedule's state before the event."""
        stamp_ns = self.base_ns + offset_ns
        if ev.kind is EventKind.REPARENT:
            self.out.reparent(ev, stamp_ns)
            sch = self.schedule
            if q is None:
                k = min(max(ev.tick - 1, 0), len(sch) - 1) if len(sch) else -1
                q = sch.positions[k] if k >= 0 else sch.start_q
            self.executor.publish_world(q, sch.states[ev.state_index], stamp_ns)
        else:
            self.out.action(ev, stamp_ns)


class Executor:
    """Executes plans on ``scene`` from ``start_q``: validates, times, streams and checks them.

    ``settings`` is called when a job starts (settings may change between jobs).
    ``runner`` plays a schedule (default :func:`~tmkit_executor.stream.run_stream`, the
    executor streams the states itself; controller mode passes a
    :class:`tmkit_executor.controller.ControllerRunner`, which may raise :class:`Refusal`
    before it sends anything).
    ``clock`` (monotonic nanoseconds) and ``sleep`` (seconds) are the time the built-in
    stream keeps (the real ones by default, as the executor node uses them; unit tests pass
    a simulated clock whose ``sleep`` advances it, so a plan streams at once); a ``runner``
    keeps its own time.
    """

    def __init__(
        self,
        scene: SceneModel,
        out: ExecutionOutput,
        settings: Callable[[], ExecutionSettings] = ExecutionSettings,
        start_q: np.ndarray | None = None,
        frame_id: str = "world",
        runner: Callable[..., StreamResult] | None = None,
        clock: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
    ):
        self.scene = scene
        self.runner = runner
        self.clock = clock
        self.sleep = sleep
        self.out = out
        self.settings = settings
        self.frame_id = frame_id
        self.checker = Checker(scene)  # used by the stream thread only
        self._q = (scene.start_q if start_q is None else np.asarray(start_q, dtype=np.float64)).copy()
        self._state: SceneState = scene.initial_state
        self._lock = threading.Lock()
        self._job: Job | None = None
        self._busy = False
        self._priority_warned = False
        self._world_lock = threading.Lock()
        self.world = WorldModel.start(scene, self._q, self._state, frame_id=frame_id)

    # ------------------------------------------------------------------ state

    def current(self) -> tuple[np.ndarray, SceneState]:
        """The robot configuration and scene state now (live while streaming)."""
        job = self._job
        if job is not None and job.streaming and job.schedule is not None and job.progress.tick > 0:
            k = min(job.progress.tick, len(job.schedule)) - 1
            return job.schedule.positions[k], job.schedule.states[job.schedule.state_index[k]]
        return self._q, self._state

    def when_idle(self, publish: Callable[[np.ndarray], None]) -> bool:
        """Call ``publish(q)`` with the current configuration unless a job streams (then False);
        a job cannot start streaming meanwhile, so an idle state never interleaves with a stream."""
        with self._lock:
            job = self._job
            if job is not None and job.streaming:
                return False
            publish(self._q)
            return True

    def follow(self, q: np.ndarray) -> bool:
        """Controller mode: take the robot's measured configuration as the current one while no
        job runs (False, and nothing changes, while one does)."""
        with self._lock:
            if self._busy:
                return False
            self._q = np.array(q, dtype=np.float64)
            return True

    def publish_world(self, q: np.ndarray, state: SceneState, stamp_ns: int | None = None) -> WorldState:
        """Make (q, state) the world and send it (the version grows when it changed)."""
        with self._world_lock:
            ns = self.out.now_ns() if stamp_ns is None else int(stamp_ns)
            w = self.world.update(self.scene, q, state, ns)
            self.out.world(w)
            return w

    # ------------------------------------------------------------------ jobs

    def try_reserve(self) -> bool:
        """Claim the executor for one job; False when a plan is already executing."""
        with self._lock:
            if self._busy:
                return False
            self._busy = True
            return True

    def start_job(
        self, request: ExecutionRequest, reserved: bool = False, on_done: Callable[[JobResult], None] | None = None
    ) -> Job:
        """Validate and stream ``request`` on a new thread; returns at once.

        Raises RuntimeError when a plan is already executing (unless the caller
        reserved the executor with :meth:`try_reserve`).
        """
        if not reserved and not self.try_reserve():
            raise RuntimeError("a plan is already executing; one goal at a time")
        job = Job(request)
        self._job = job
        job.thread = threading.Thread(target=self._job_thread, args=(job, on_done), name="tmkit-stream", daemon=True)
        job.thread.start()
        return job

    def _job_thread(self, job: Job, on_done: Callable[[JobResult], None] | None) -> None:
        try:
            job.result = self.run(job)
        except Exception as e:  # a bug must not leave the executor busy
            self.out.log("error", f"execution failed: {type(e).__name__}: {e}")
            job.result = self._refuse(job, Refusal(f"internal error: {type(e).__name__}: {e}"), status="aborted")
        finally:
            with self._lock:
                job.streaming = False
                q, st = self._q.copy(), self._state
            try:  # the world at the end (or abort) of every goal, before its result goes out
                w = self.publish_world(q, st)
                if job.result is not None:
                    job.result.world_version = w.version
            except Exception as e:
                self.out.log("error", f"cannot publish the world: {type(e).__name__}: {e}")
            with self._lock:
                self._busy = False
            job.done.set()
            if on_done is not None and job.result is not None:
                on_done(job.result)

    def cancel(self, wait: float | None = None) -> None:
        """Cancel the running job (if any); with ``wait``, wait that long for it to end."""
        job = self._job
        if job is not None and not job.done.is_set():
            job.cancel.set()
            if wait is not None:
                job.done.wait(wait)

    # ------------------------------------------------------------------ one job

    def _refuse(self, job: Job, why: Refusal, status: str = "rejected") -> JobResult:
        report = Report(
            False,
            [str(v) for v in (why.violations or [why.message])],
            -1 if why.op_index is None else why.op_index,
            -1 if why.waypoint_index is None else why.waypoint_index,
            stamp_ns=self.out.now_ns(),
        )
        self.out.report(report)
        if status == "canceled":
            self.out.log("warning", f"plan from {job.request.source}: {why.message}")
        else:
            self.out.log("error", f"plan from {job.request.source} refused: {why.message}")
        return JobResult(False, status, why.message, 0, report)

    def run(self, job: Job) -> JobResult:
        """Steps 1 to 7 of the module docstring for ``job``, on the calling thread."""
        s = self.settings()
        q0, st0 = self._q.copy(), self._state
        try:
            plan, speed = admit(job.request, self.scene, q0, st0, s, self.world.version)
            # the schedule and the pre-check: bounded CPU time, and a cancel ends them at the next op
            budget = CheckBudget(
                float(s.check_cpu_limit),
                job.cancel.is_set,
                what="the pre-check of the plan",
                n_ops=len(plan.ops),
                canceled_message="canceled during the pre-check, before anything moved",
            )
            schedule = self._schedule(plan, q0, st0, speed, s, budget)
            job.progress.total_ticks = len(schedule)  # before the job is seen streaming: 0 of N, not "done"
            job.schedule = schedule
            min_distance = self._precheck(plan, schedule, q0, st0, s, budget)
        except CheckCanceled as e:
            return self._refuse(job, Refusal(e.message, op_index=e.op_index), status="canceled")
        except CheckBudgetExceeded as e:
            return self._refuse(job, Refusal(e.message, op_index=e.op_index))
        except Refusal as why:
            return self._refuse(job, why)
        sink = _Sink(self, schedule, s.report_period)
        with self._lock:
            job.streaming = True
        self.out.log(
            "info",
            f"executing plan from {job.request.source}: {plan.summary()}, {len(schedule)} states at {s.rate:g} Hz "
            f"({schedule.duration:.3f} s, speed_scale {speed:g})",
        )
        why = set_realtime_priority(int(s.stream_priority))
        if why and not self._priority_warned:
            self._priority_warned = True
            self.out.log("warning", f"stream_priority: {why}; streaming with normal scheduling")
        try:
            # the built-in stream on this executor's clock, or the controller mode's runner
            runner = self.runner or functools.partial(run_stream, clock=self.clock, sleep=self.sleep)
            res = runner(
                schedule,
                sink,
                checker=self.checker,
                cancel=job.cancel,
                progress=job.progress,
                on_start=sink.on_start,
            )
        except Refusal as why:  # controller mode: refused before anything was sent
            with self._lock:
                job.streaming = False
            return self._refuse(job, why)
        with self._lock:
            self._q, self._state = res.last_q.copy(), res.last_state
            job.streaming = False
        return self._conclude(schedule, res, sink.base_ns, min_distance, plan.summary().ops)

    def _schedule(
        self,
        plan: Plan,
        q0: np.ndarray,
        st0: SceneState,
        speed: float,
        s: ExecutionSettings,
        stop: CheckBudget | None = None,
    ) -> Schedule:
        """Names and timing: the states to stream; raises :class:`Refusal` (``stop``: called
        before each op, may raise :class:`CheckCanceled` or :class:`CheckBudgetExceeded`)."""
        try:
            return build_schedule(
                self.scene,
                plan,
                rate=float(s.rate),
                start_q=q0,
                start_state=st0,
                speed_scale=speed,
                checker=self.checker,
                resolution=float(s.check_resolution),
                stop=stop,
            )
        except ScheduleError as e:
            raise Refusal(str(e), op_index=e.op_index) from None

    def _precheck(
        self,
        plan: Plan,
        schedule: Schedule,
        q0: np.ndarray,
        st0: SceneState,
        s: ExecutionSettings,
        stop: CheckBudget | None = None,
    ) -> float | None:
        """Limits, collisions and jumps along the whole plan, then along the streamed path.

        Returns the plan's minimum clearance (None when it failed); raises :class:`Refusal`
        unless ``allow_unchecked``.  ``stop`` is called before each op and each motion (see
        :meth:`_schedule`)."""
        resolution = float(s.check_resolution)
        # the start, the jumps between motions and the states after reparents ...
        pre = check_plan_with(
            self.checker,
            plan,
            start=q0,
            state=st0,
            resolution=resolution,
            jump_tolerance=float(s.jump_tolerance),
            clearance="none",
            check_motions=False,
            stop=stop,
        )
        op_index, waypoint_index, violations = pre.op_index, pre.waypoint_index, pre.violations
        ok = pre.ok
        clearance = None
        if ok:  # ... then every motion certified along the exact interpolation that is streamed
            along = check_schedule_path(schedule, self.checker, resolution, stop=stop)
            clearance = along.min_clearance
            if not along.ok:
                ok, op_index, waypoint_index, violations = False, along.op_index, along.waypoint_index, along.violations
        if ok:
            return clearance
        where = "start configuration" if op_index is None else f"op {op_index}"
        if waypoint_index is not None:
            where += f", waypoint {waypoint_index}"
        msg = f"plan invalid at {where}: {'; '.join(violations)}"
        if not s.allow_unchecked:
            raise Refusal(msg, op_index=op_index, waypoint_index=waypoint_index, violations=list(violations))
        self.out.log(
            "warning",
            f"allow_unchecked is set: streaming a plan that failed the check ({msg}); "
            "online checks still stop the stream at the first invalid state",
        )
        return None

    def _conclude(
        self, schedule: Schedule, res: StreamResult, base_ns: int, min_distance: float | None, n_ops: int
    ) -> JobResult:
        """``n_ops``: the plan's ops as :meth:`Plan.summary` counts them (a start header is not an op)."""
        """The final report (sent) and the job's result."""
        end_tick = res.violation_tick if res.violation_tick is not None else max(res.last_tick, 0)
        t_end = schedule.time(end_tick) if len(schedule) else 0.0
        stamp_ns = base_ns + int(round(t_end * 1e9))
        op_at = int(schedule.op_index[end_tick]) if len(schedule) else -1
        wp_at = int(schedule.waypoint_index[end_tick]) if len(schedule) else -1
        if res.status is StreamStatus.DONE:
            report = Report(True, [], -1, -1, schedule.duration, min_distance, res.checks, stamp_ns)
            message = (
                f"executed {n_ops} ops: {len(schedule)} states in {schedule.duration:.3f} s, "
                f"{res.events} events, {res.checks} states checked, no violation"
            )
            self.out.log(
                "info", message + f" (jitter p99 {res.jitter_percentile_us(99):.0f} us, {res.missed_ticks} late ticks)"
            )
            self.out.report(report)
            return JobResult(True, "succeeded", message, res.ops_done, report, res, schedule)
        if res.status is StreamStatus.VIOLATION:
            assert res.violation is not None
            viol = list(res.violation.violations)
            message = f"stopped at op {op_at}, waypoint {wp_at}, t = {t_end:.4f} s: {'; '.join(viol)}"
            status = "aborted"
            self.out.log("error", message)
        else:
            viol = []
            held = "the arm holds where it stopped" if self.runner is not None else "the last published state is held"
            message = f"cancelled at op {op_at}, t = {t_end:.4f} s; {held}"
            status = "canceled"
            self.out.log("warning", message)
        report = Report(
            res.status is StreamStatus.CANCELLED, viol, op_at, wp_at, t_end, min_distance, res.checks, stamp_ns
        )
        open_action = _open_action(schedule.events[: res.events])
        if open_action is not None:  # the action that was running when the stream stopped failed
            self.out.action(open_action, stamp_ns, failed=message)
        self.out.report(report)
        return JobResult(False, status, message, res.ops_done, report, res, schedule)


def _open_action(events: list[StreamEvent]) -> StreamEvent | None:
    """The last action started and not finished among ``events``."""
    open_action: StreamEvent | None = None
    for ev in events:
        if ev.kind is EventKind.ACTION_STARTED:
            open_action = ev
        elif ev.kind is EventKind.ACTION_FINISHED:
            open_action = None
    return open_action
