"""The executor node: stream task-motion plans as checked ``sensor_msgs/JointState``.

A thin ROS shell over :mod:`tmkit_executor.stream` (see ``docs/executor.md``):

* action ``tmkit/execute_plan`` (``tmkit_msgs/action/ExecutePlan``), one goal
  at a time (a goal arriving while a plan executes is rejected);
* ``joint_states`` (``sensor_msgs/JointState``) at ``rate`` while executing,
  at ``idle_rate`` otherwise (the current state, for late subscribers);
* ``tmkit/reparent`` (``tmkit_msgs/Reparent``), ``tmkit/action``
  (``tmkit_msgs/ActionEvent``), ``tmkit/check`` (``tmkit_msgs/CheckReport``);
* ``tmkit/world`` (``tmkit_msgs/WorldState``, transient local): the world it owns
  (robot configuration, every frame's parent and pose), at start, after every
  reparent and at the end of every goal; each change has the next version;
* ``robot_description`` (``std_msgs/String``, transient local): the URDF, mesh
  URIs as ``file://`` paths;
* ``tmkit/scene_markers`` (``visualization_msgs/MarkerArray``) at ``marker_rate``;
* with ``auto_execute``, every new plan on ``tmkit/plan`` (transient local).

All names are relative: ``__ns:=/r1`` gives a separate stack.

Run: ``tmkit node executor --ros-args -p scene:=panda_blocks`` (or
``ros2 run tmkit_executor executor_node`` on a full ROS 2 install).
"""

from __future__ import annotations

import array
import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent, TaskMotionPlan
from tmkit_planner import planfile
from tmkit_planner.checker import DEFAULT_JUMP_TOLERANCE, DEFAULT_RESOLUTION, Checker, check_plan_with
from tmkit_planner.guard import RequestGuard, RequestRefused
from tmkit_planner.planfile import Plan, PlanFileError
from tmkit_planner.planstart import StartHeaderMismatch, settle_start_header
from tmkit_planner.ros.nodeutil import declare, spin_until_shutdown
from tmkit_planner.ros.planmsg import msg_to_plan
from tmkit_planner.ros.worldmsg import WORLD_QOS, WORLD_TOPIC, WorldStateMsg, world_to_msg
from tmkit_planner.scene import ConfigurationError, SceneError, SceneModel, SceneState, load_scene
from tmkit_planner.trajcheck import validate_timed_plan
from tmkit_planner.world import WorldModel, WorldState

from ..stream import (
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
from . import markers as markers_mod

__all__ = ["EVENT_QOS", "JOINT_STATE_QOS", "PLAN_QOS", "ExecutorNode", "Job", "JobResult", "PlanRequest", "main"]

#: ``/joint_states``: reliable, keep last 100 (reliable writers also serve best-effort readers).
JOINT_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: Events and reports: reliable, keep last 1000 (a plan's events are never dropped).
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: ``/tmkit/plan``: reliable, transient local, depth 1 (the latest plan for late joiners).
PLAN_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _f64(values: np.ndarray) -> array.array:
    a = array.array("d")
    a.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return a


@dataclass
class PlanRequest:
    """What to execute: a plan (its motions may be timed) or plan-file text."""

    plan: Plan | None = None
    text: str | None = None
    filename: str = "<plan_file>"
    speed_scale: float = 0.0  # 0: the node's speed_scale parameter
    source: str = "goal"
    error: str | None = None  # the request could not be read (refused with this message)

    @classmethod
    def from_msg(cls, msg: TaskMotionPlan, **kw) -> PlanRequest:
        """The plan of a ``TaskMotionPlan``; motions whose points have times are timed."""
        return cls(plan=msg_to_plan(msg), **kw)


@dataclass
class JobResult:
    """The outcome of one executed (or refused) plan."""

    success: bool
    status: str  # succeeded, rejected, aborted, canceled
    message: str
    ops_executed: int
    report: CheckReport
    stream: StreamResult | None = None
    schedule: Schedule | None = None
    world_version: int = 0  # the world published when the goal ended


class Job:
    """One plan being validated and streamed on its own thread."""

    def __init__(self, request: PlanRequest):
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


class _RosSink:
    """Publishes a schedule's states and events; stamps are node-clock base + schedule offset."""

    def __init__(self, node: ExecutorNode, schedule: Schedule):
        self.node = node
        self.schedule = schedule
        self.base_ns = 0
        self.msg = JointState()
        self.msg.name = list(schedule.joint_names)
        self.pub = node.joint_state_pub
        period = float(node.get_parameter("report_period").value)
        # a running CheckReport every report_period of plan time (ticks); 0 = none
        self.report_every = max(1, int(round(period / schedule.period))) if period > 0 else 0

    def on_start(self, t0_mono_ns: int) -> None:
        # the node clock at the monotonic instant t0 of tick 0
        self.base_ns = self.node.get_clock().now().nanoseconds + (t0_mono_ns - time.monotonic_ns())

    def state(self, tick: int, q: np.ndarray, qd: np.ndarray, offset_ns: int) -> None:
        m = self.msg
        m.header.stamp = _stamp(self.base_ns + offset_ns)
        m.position = _f64(q)
        m.velocity = _f64(qd)
        self.pub.publish(m)
        if self.report_every and tick > 0 and tick % self.report_every == 0:
            # every state up to this one passed the online check (a violation stops before publishing)
            sch = self.schedule
            self.node.check_pub.publish(
                self.node._report(
                    True,
                    [],
                    int(sch.op_index[tick]),
                    int(sch.waypoint_index[tick]),
                    sch.time(tick),
                    None,
                    tick + 1,
                    self.base_ns + offset_ns,
                )
            )

    def event(self, ev: StreamEvent, offset_ns: int) -> None:
        stamp = _stamp(self.base_ns + offset_ns)
        if ev.kind is EventKind.REPARENT:
            r = Reparent()
            r.header.stamp = stamp
            r.header.frame_id = ev.new_parent
            r.op_index = ev.op_index
            r.frame = ev.frame
            r.new_parent = ev.new_parent
            assert ev.pose is not None
            x, y, z, qx, qy, qz, qw = ev.pose
            r.pose.position.x, r.pose.position.y, r.pose.position.z = x, y, z
            r.pose.orientation.x, r.pose.orientation.y, r.pose.orientation.z, r.pose.orientation.w = qx, qy, qz, qw
            self.node.reparent_pub.publish(r)
            sch = self.schedule
            k = min(max(ev.tick - 1, 0), len(sch) - 1) if len(sch) else -1
            q = sch.positions[k] if k >= 0 else sch.start_q
            self.node.publish_world(q, sch.states[ev.state_index], self.base_ns + offset_ns)
        else:
            a = ActionEvent()
            a.header.stamp = stamp
            a.op_index = ev.op_index
            a.action = ev.action
            a.status = ActionEvent.STARTED if ev.kind is EventKind.ACTION_STARTED else ActionEvent.FINISHED
            self.node.action_pub.publish(a)


def _descriptor(
    description: str, read_only: bool = False, fp: tuple[float, float] | None = None
) -> ParameterDescriptor:
    d = ParameterDescriptor(description=description, read_only=read_only)
    if fp is not None:
        d.floating_point_range = [FloatingPointRange(from_value=fp[0], to_value=fp[1], step=0.0)]
    return d


class ExecutorNode(Node):
    """Executes plans: validates, times, streams and checks them.

    ``serve=False`` leaves out the action server and the ``/tmkit/plan``
    subscription (``tmkit replay`` and the benchmark drive :meth:`start_job`
    directly).
    """

    def __init__(self, node_name: str = "tmkit_executor", serve: bool = True, **kwargs):
        super().__init__(node_name, **kwargs)
        start_only = "read at start"
        safety = "a safety setting, fixed for the node's life"

        def p(name, default, description, read_only=None, fp=None, ir=None):
            declare(self, name, default, description, read_only=read_only, fp=fp, ir=ir)

        p("scene", "panda_blocks", "Bundled scene name or scene YAML path.", read_only=start_only)
        p(
            "start",
            "",
            "One-waypoint plan file with the start configuration; empty: the scene's start.",
            read_only=start_only,
        )
        p(
            "rate",
            float(DEFAULT_RATE),
            "Stream rate of joint_states while executing (Hz); used from the next goal on.",
            fp=(1.0, 10000.0),
        )
        p(
            "speed_scale",
            1.0,
            "Velocity scale for untimed motions in (0, 1]; a goal's nonzero speed_scale wins.",
            fp=(0.001, 1.0),
        )
        p(
            "allow_unchecked",
            False,
            "Stream plans that fail the pre-check (limits, collisions, jumps) with a warning; "
            "online checks still stop the stream.",
            read_only=safety,
        )
        p("auto_execute", False, "Execute every new plan published on tmkit/plan.")
        p(
            "idle_rate",
            10.0,
            "Rate of joint_states with the current state while idle (Hz); 0 disables.",
            read_only=start_only,
            fp=(0.0, 1000.0),
        )
        p("marker_rate", 10.0, "Rate of tmkit/scene_markers (Hz); 0 disables.", read_only=start_only, fp=(0.0, 100.0))
        p("markers_include_robot", False, "Also draw the robot's collision geometries in tmkit/scene_markers.")
        p("frame_id", "world", "Frame of the scene markers and worlds (the scene's root).", read_only=start_only)
        p(
            "stream_priority",
            0,
            "SCHED_FIFO priority (1-99) of the stream thread; 0 keeps normal scheduling. "
            "Needs CAP_SYS_NICE or an rtprio limit; falls back with a warning.",
            ir=(0, 99),
        )
        p(
            "check_resolution",
            DEFAULT_RESOLUTION,
            "Maximum joint step between states checked before streaming (rad).",
            read_only=safety,
            fp=(1e-5, 1.0),
        )
        p(
            "jump_tolerance",
            DEFAULT_JUMP_TOLERANCE,
            "Largest allowed gap between a motion's first waypoint and the current state (rad).",
            read_only=safety,
            fp=(0.0, 1.0),
        )
        p(
            "report_period",
            1.0,
            "Seconds of plan time between running CheckReports while streaming; 0 disables.",
            fp=(0.0, 3600.0),
        )
        p(
            "publish_robot_description",
            True,
            "Publish the URDF on robot_description (transient local).",
            read_only=start_only,
        )

        scene_name = self.get_parameter("scene").value
        self.scene: SceneModel = load_scene(scene_name)
        self.checker = Checker(self.scene)  # used by the stream thread only
        self._marker_checker = Checker(self.scene)  # used by the marker timer only
        start = self.get_parameter("start").value
        if start:
            try:
                self._q = self.scene.q_from_dict(planfile.parse_file(start).configuration())
            except (OSError, ValueError) as e:
                raise ConfigurationError(f"parameter start: {start}: {e}") from None
        else:
            self._q = self.scene.start_q.copy()
        self._state: SceneState = self.scene.initial_state
        self._lock = threading.Lock()
        self._job: Job | None = None
        self._busy = False
        self._markers_sent = False
        self.world = WorldModel.start(self.scene, self._q, self._state, frame_id=self.get_parameter("frame_id").value)

        self.joint_state_pub = self.create_publisher(JointState, "joint_states", JOINT_STATE_QOS)
        self.reparent_pub = self.create_publisher(Reparent, "tmkit/reparent", EVENT_QOS)
        self.action_pub = self.create_publisher(ActionEvent, "tmkit/action", EVENT_QOS)
        self.check_pub = self.create_publisher(CheckReport, "tmkit/check", EVENT_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, "tmkit/scene_markers", 10)
        self.world_pub = self.create_publisher(WorldStateMsg, WORLD_TOPIC, WORLD_QOS)
        self._world_lock = threading.Lock()
        self.publish_world(self._q, self._state)
        if self.get_parameter("publish_robot_description").value:
            self.description_pub = self.create_publisher(String, "robot_description", WORLD_QOS)
            try:
                self.description_pub.publish(String(data=markers_mod.robot_description(self.scene)))
            except (OSError, FileNotFoundError) as e:
                self.get_logger().error(f"robot_description not published: {e}")

        self._timers_group = MutuallyExclusiveCallbackGroup()
        idle_rate = float(self.get_parameter("idle_rate").value)
        if idle_rate > 0:
            self.create_timer(1.0 / idle_rate, self._publish_idle, callback_group=self._timers_group)
        marker_rate = float(self.get_parameter("marker_rate").value)
        if marker_rate > 0:
            self.create_timer(1.0 / marker_rate, self._publish_markers, callback_group=self._timers_group)

        self._action_server: ActionServer | None = None
        if serve:
            group = ReentrantCallbackGroup()
            self._action_server = ActionServer(
                self,
                ExecutePlan,
                "tmkit/execute_plan",
                execute_callback=self._execute,
                goal_callback=self._on_goal,
                cancel_callback=self._on_cancel,
                callback_group=group,
            )
            self.create_subscription(TaskMotionPlan, "tmkit/plan", self._on_plan, PLAN_QOS, callback_group=group)
        self.get_logger().info(
            f"executor ready: scene {self.scene.name} ({len(self.scene.joint_names)} joints), "
            f"rate {self.get_parameter('rate').value:g} Hz"
            + (f", serving {self.resolve_topic_name('tmkit/execute_plan')}" if serve else "")
            + (", auto_execute on" if self.get_parameter("auto_execute").value else "")
        )

    # ------------------------------------------------------------------ state

    def current(self) -> tuple[np.ndarray, SceneState]:
        """The robot configuration and scene state now (live while streaming)."""
        job = self._job
        if job is not None and job.streaming and job.schedule is not None and job.progress.tick > 0:
            k = min(job.progress.tick, len(job.schedule)) - 1
            return job.schedule.positions[k], job.schedule.states[job.schedule.state_index[k]]
        return self._q, self._state

    def publish_world(self, q: np.ndarray, state: SceneState, stamp_ns: int | None = None) -> WorldState:
        """Make (q, state) the world; publish it on tmkit/world (the version grows when it changed)."""
        with self._world_lock:
            ns = self.get_clock().now().nanoseconds if stamp_ns is None else int(stamp_ns)
            w = self.world.update(self.scene, q, state, ns)
            if self.context.ok():
                self.world_pub.publish(world_to_msg(w))
            return w

    @property
    def busy(self) -> bool:
        return self._busy

    def _publish_idle(self) -> None:
        with self._lock:
            job = self._job
            if job is not None and job.streaming:
                return
            m = JointState()
            m.header.stamp = self.get_clock().now().to_msg()
            m.name = list(self.scene.joint_names)
            m.position = _f64(self._q)
            m.velocity = _f64(np.zeros(self.scene.nq))
            self.joint_state_pub.publish(m)

    def _publish_markers(self) -> None:
        q, st = self.current()
        try:
            shapes = markers_mod.scene_shapes(
                self._marker_checker,
                np.array(q),
                st,
                include_robot=bool(self.get_parameter("markers_include_robot").value),
            )
        except Exception as e:  # never let drawing take the node down
            self.get_logger().warning(f"scene markers: {e}", throttle_duration_sec=10.0)
            return
        arr = markers_mod.to_marker_array(
            shapes,
            self.get_clock().now().to_msg(),
            self.get_parameter("frame_id").value,
            delete_first=not self._markers_sent,
        )
        self._markers_sent = True
        self.marker_pub.publish(arr)

    # ------------------------------------------------------------------ jobs

    def try_reserve(self) -> bool:
        """Claim the executor for one job; False when a plan is already executing."""
        with self._lock:
            if self._busy:
                return False
            self._busy = True
            return True

    def start_job(
        self, request: PlanRequest, reserved: bool = False, on_done: Callable[[JobResult], None] | None = None
    ) -> Job:
        """Validate and stream ``request`` on a new thread; returns at once.

        Raises RuntimeError when a plan is already executing (unless the caller
        reserved the executor with :meth:`try_reserve`).
        """
        if not reserved and not self.try_reserve():
            raise RuntimeError("a plan is already executing; one goal at a time")
        job = Job(request)
        self._job = job

        def target() -> None:
            try:
                job.result = self._run(job)
            except Exception as e:  # a bug must not leave the executor busy
                self.get_logger().error(f"execution failed: {type(e).__name__}: {e}")
                job.result = self._refuse(job, f"internal error: {type(e).__name__}: {e}", status="aborted")
            finally:
                with self._lock:
                    job.streaming = False
                    q, st = self._q.copy(), self._state
                try:  # the world at the end (or abort) of every goal, before its result goes out
                    w = self.publish_world(q, st)
                    if job.result is not None:
                        job.result.world_version = w.version
                except Exception as e:
                    if self.context.ok():  # not during shutdown
                        self.get_logger().error(f"cannot publish the world: {type(e).__name__}: {e}")
                with self._lock:
                    self._busy = False
                job.done.set()
                if on_done is not None and job.result is not None:
                    on_done(job.result)

        job.thread = threading.Thread(target=target, name="tmkit-stream", daemon=True)
        job.thread.start()
        return job

    def _report(
        self,
        ok: bool,
        violations: list[str],
        op_index: int = -1,
        waypoint_index: int = -1,
        t: float = 0.0,
        min_distance: float | None = None,
        states_checked: int = 0,
        stamp_ns: int | None = None,
    ) -> CheckReport:
        r = CheckReport()
        r.header.stamp = _stamp(stamp_ns) if stamp_ns is not None else self.get_clock().now().to_msg()
        r.header.frame_id = self.get_parameter("frame_id").value
        r.ok = ok
        r.op_index = int(op_index)
        r.waypoint_index = int(waypoint_index)
        r.time = float(t)
        r.violations = [str(v) for v in violations]
        r.min_distance = math.nan if min_distance is None or not math.isfinite(min_distance) else float(min_distance)
        r.states_checked = int(states_checked)
        return r

    def _refuse(
        self,
        job: Job,
        message: str,
        op_index: int | None = None,
        status: str = "rejected",
        violations: list[str] | None = None,
        waypoint_index: int | None = None,
    ) -> JobResult:
        report = self._report(
            False,
            violations or [message],
            -1 if op_index is None else op_index,
            -1 if waypoint_index is None else waypoint_index,
        )
        self.check_pub.publish(report)
        self.get_logger().error(f"plan from {job.request.source} refused: {message}")
        return JobResult(False, status, message, 0, report)

    def _run(self, job: Job) -> JobResult:
        req = job.request
        log = self.get_logger()
        if req.error is not None:
            return self._refuse(job, req.error)
        # 1. the plan
        plan = req.plan
        if plan is None:
            try:
                plan = planfile.parse_string(req.text or "", filename=req.filename)
            except PlanFileError as e:
                extra = f" (and {len(e.errors) - 1} more errors)" if len(e.errors) > 1 else ""
                return self._refuse(job, f"{e}{extra}", violations=[str(x) for x in e.errors])
        if not plan.ops:
            return self._refuse(job, "the plan has no ops (empty TaskMotionPlan and empty plan_file)")
        rate = float(self.get_parameter("rate").value)
        try:
            RequestGuard().speed_scale(req.speed_scale)  # the same bounds as every request: [0.001, 1] or 0
        except RequestRefused as e:
            return self._refuse(job, str(e))
        speed = req.speed_scale if req.speed_scale else float(self.get_parameter("speed_scale").value)
        q0, st0 = self._q.copy(), self._state
        resolution = float(self.get_parameter("check_resolution").value)
        # a leading one-waypoint motion is the plan's start header: where the robot must already be
        try:
            plan = settle_start_header(
                plan,
                dict(zip(self.scene.joint_names, q0.tolist(), strict=True)),
                float(self.get_parameter("jump_tolerance").value),
            )
        except StartHeaderMismatch as e:
            return self._refuse(job, str(e), op_index=0, waypoint_index=0)
        # 2. timed motions: finite, increasing, bounded times, velocities within the limits
        why = validate_timed_plan(self.scene, plan)
        if why is not None:
            return self._refuse(job, why.message, op_index=why.op_index, waypoint_index=why.waypoint_index)
        # 3. names and timing
        try:
            schedule = build_schedule(
                self.scene,
                plan,
                rate=rate,
                start_q=q0,
                start_state=st0,
                speed_scale=speed,
                checker=self.checker,
                resolution=resolution,
            )
        except ScheduleError as e:
            return self._refuse(job, str(e), op_index=e.op_index)
        job.schedule = schedule
        # 3. limits, collisions and jumps along the whole plan
        min_distance: float | None = None
        pre = check_plan_with(
            self.checker,
            plan,
            start=q0,
            state=st0,
            resolution=resolution,
            jump_tolerance=float(self.get_parameter("jump_tolerance").value),
            clearance="waypoints",
        )
        if pre.ok:  # the polyline is fine: now the interpolated path that is streamed
            along = check_schedule_path(schedule, self.checker, resolution)
            if not along.ok:
                pre.ok, pre.op_index, pre.waypoint_index, pre.violations = (
                    False,
                    along.op_index,
                    along.waypoint_index,
                    along.violations,
                )
        if pre.ok:
            min_distance = pre.min_distance
        else:
            where = "start configuration" if pre.op_index is None else f"op {pre.op_index}"
            if pre.waypoint_index is not None:
                where += f", waypoint {pre.waypoint_index}"
            msg = f"plan invalid at {where}: {'; '.join(pre.violations)}"
            if not self.get_parameter("allow_unchecked").value:
                return self._refuse(
                    job, msg, op_index=pre.op_index, violations=pre.violations, waypoint_index=pre.waypoint_index
                )
            log.warning(
                f"allow_unchecked is set: streaming a plan that failed the check ({msg}); "
                "online checks still stop the stream at the first invalid state"
            )
        # 4. stream
        sink = _RosSink(self, schedule)
        with self._lock:
            job.streaming = True
        log.info(
            f"executing plan from {req.source}: {plan.summary()}, {len(schedule)} states at {rate:g} Hz "
            f"({schedule.duration:.3f} s, speed_scale {speed:g})"
        )
        why = set_realtime_priority(int(self.get_parameter("stream_priority").value))
        if why:
            log.warning(f"stream_priority: {why}; streaming with normal scheduling", once=True)
        res = run_stream(
            schedule, sink, checker=self.checker, cancel=job.cancel, progress=job.progress, on_start=sink.on_start
        )
        with self._lock:
            self._q, self._state = res.last_q.copy(), res.last_state
            job.streaming = False
        # 5. report and events
        end_tick = res.violation_tick if res.violation_tick is not None else max(res.last_tick, 0)
        t_end = schedule.time(end_tick) if len(schedule) else 0.0
        stamp_ns = sink.base_ns + int(round(t_end * 1e9))
        op_at = int(schedule.op_index[end_tick]) if len(schedule) else -1
        wp_at = int(schedule.waypoint_index[end_tick]) if len(schedule) else -1
        if res.status is StreamStatus.DONE:
            report = self._report(True, [], -1, -1, schedule.duration, min_distance, res.checks, stamp_ns)
            message = (
                f"executed {schedule.n_ops} ops: {len(schedule)} states in {schedule.duration:.3f} s, "
                f"{res.events} events, {res.checks} states checked, no violation"
            )
            status, success = "succeeded", True
            log.info(message + f" (jitter p99 {res.jitter_percentile_us(99):.0f} us, {res.missed_ticks} late ticks)")
        else:
            if res.status is StreamStatus.VIOLATION:
                assert res.violation is not None
                viol = res.violation.violations
                message = f"stopped at op {op_at}, waypoint {wp_at}, t = {t_end:.4f} s: {'; '.join(viol)}"
                status = "aborted"
                log.error(message)
            else:
                viol = []
                message = f"cancelled at op {op_at}, t = {t_end:.4f} s; the last published state is held"
                status = "canceled"
                log.warning(message)
            report = self._report(
                res.status is StreamStatus.CANCELLED, viol, op_at, wp_at, t_end, min_distance, res.checks, stamp_ns
            )
            self._publish_failed(schedule, res, message, stamp_ns)
            success = False
        self.check_pub.publish(report)
        return JobResult(success, status, message, res.ops_done, report, res, schedule)

    def _publish_failed(self, schedule: Schedule, res: StreamResult, message: str, stamp_ns: int) -> None:
        """ActionEvent FAILED for the action that was running when the stream stopped."""
        open_action: StreamEvent | None = None
        for ev in schedule.events[: res.events]:
            if ev.kind is EventKind.ACTION_STARTED:
                open_action = ev
            elif ev.kind is EventKind.ACTION_FINISHED:
                open_action = None
        if open_action is None:
            return
        a = ActionEvent()
        a.header.stamp = _stamp(stamp_ns)
        a.op_index = open_action.op_index
        a.action = open_action.action
        a.status = ActionEvent.FAILED
        a.message = message
        self.action_pub.publish(a)

    # ------------------------------------------------------------------ action server

    def _on_goal(self, goal: ExecutePlan.Goal) -> GoalResponse:
        if not self.try_reserve():
            self.get_logger().warning("rejected a goal: a plan is already executing (one goal at a time)")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle) -> CancelResponse:
        job = self._job
        if job is not None and not job.done.is_set():
            job.cancel.set()
        return CancelResponse.ACCEPT

    def _execute(self, goal_handle) -> ExecutePlan.Result:
        goal: ExecutePlan.Goal = goal_handle.request
        if goal.plan.ops:
            try:
                req = PlanRequest.from_msg(goal.plan, speed_scale=goal.speed_scale, source="goal")
            except ValueError as e:
                req = PlanRequest(error=f"bad TaskMotionPlan: {e}", source="goal")
        else:
            try:
                RequestGuard().text("plan_file", goal.plan_file, RequestGuard().limits.max_plan_chars)
                req = PlanRequest(text=goal.plan_file, speed_scale=goal.speed_scale, source="goal")
            except RequestRefused as e:
                req = PlanRequest(error=str(e), source="goal")
        job = self.start_job(req, reserved=True)
        fb = ExecutePlan.Feedback()
        while not job.done.wait(0.1):
            if goal_handle.is_cancel_requested:
                job.cancel.set()
            if job.schedule is not None and job.streaming:
                p = job.progress
                fb.op_index = int(p.op_index)
                fb.op_count = job.op_count
                fb.action = job.schedule.action_of_op(p.op_index)
                fb.progress = float(p.fraction)
                goal_handle.publish_feedback(fb)
        assert job.result is not None
        return self._finish(goal_handle, job.result)

    def _finish(self, goal_handle, r: JobResult) -> ExecutePlan.Result:
        result = ExecutePlan.Result()
        result.success = r.success
        result.message = r.message
        result.ops_executed = r.ops_executed
        result.report = r.report
        result.world_version = int(r.world_version)
        if r.status == "succeeded":
            goal_handle.succeed()
        elif r.status == "canceled" and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    # ------------------------------------------------------------------ /tmkit/plan

    def _on_plan(self, msg: TaskMotionPlan) -> None:
        if not self.get_parameter("auto_execute").value:
            return
        try:
            req = PlanRequest.from_msg(msg, source=self.resolve_topic_name("tmkit/plan"))
        except ValueError as e:
            self.get_logger().error(f"ignored a plan on tmkit/plan: {e}")
            return
        if not self.try_reserve():
            self.get_logger().warning("ignored a plan on tmkit/plan: a plan is already executing")
            return
        self.start_job(req, reserved=True)

    def shutdown(self) -> None:
        """Stop a running stream (as a cancel) and wait for its thread."""
        job = self._job
        if job is not None and not job.done.is_set():
            job.cancel.set()
            job.done.wait(1.0)


def main(args: list[str] | None = None) -> int:
    """Run the executor node until shutdown; returns the exit code."""
    sys.setswitchinterval(0.0005)  # the stream thread gets the GIL back quickly
    rclpy.init(args=args)
    try:
        node = ExecutorNode()
    except (SceneError, ConfigurationError, FileNotFoundError) as e:
        print(f"tmkit executor: error: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    spin_until_shutdown(node, MultiThreadedExecutor(num_threads=4), stop=node.shutdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
