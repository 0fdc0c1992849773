"""The planner node: ``tmkit/plan_task`` (service), ``tmkit/plan_task_motion`` (action
with feedback and cancel), ``tmkit/check_plan`` (service); publishes every new plan
on ``tmkit/plan`` (transient local).  All names are relative: ``__ns:=/r1`` gives a
separate stack.

It plans from the world: by default from the latest ``tmkit_msgs/WorldState`` it
has received on ``tmkit/world`` (the executor publishes one after every change:
robot configuration and object placement, the symbolic initial state derived from
it), from the scene file's start while no world has been published; a request may
give its own start world.  Every answer says which world version it planned from.

It adopts a world only from the executor it follows (parameter ``world_source``, a
node name; default ``tmkit_executor`` of the planner's namespace), checked against
the publisher of every message (:mod:`tmkit_ros.sourced`), and only after
:func:`tmkit_planner.scene.worldgate.validate_world` accepts it against the planner's
scene, with versions that only increase from that publisher.  A refused world never
replaces the one adopted before; each reason is logged once.

Concurrency: requests are served by a multi-threaded executor, each callback in its
own thread, and queued by :class:`tmkit_planner.service.queue.RequestQueue` (no ROS in it):
planning calls run in ``workers`` worker processes (parameter; default one per core,
:mod:`tmkit_planner.service.pool`), first come first served, or with ``workers`` = 1 in the
node behind one lock (a planning call holds a CPU core).  Every request gets an answer; a
client that gives up does not affect the node.  What can be refused without planning
(bounds, files, scene, start world, a goal that does not ground) is refused in the callback at
once (:meth:`PlanningService.precheck`), never queued behind planning; a worker that fails or
dies costs only its own request; beyond :data:`MAX_IN_FLIGHT` planning requests at once, more
are answered "busy" at once.  Checking requests are not queued behind planning: a CheckPlan
is checked on one of :data:`~tmkit_planner.service.queue.CHECK_WORKERS` threads of its own
(beyond :data:`~tmkit_planner.service.queue.MAX_CHECKS_IN_FLIGHT` at once, more are answered
"busy" at once), its work bounded by the plan's ops and the check's CPU time
(:data:`tmkit_planner.defaults.MAX_PLAN_OPS`, :data:`tmkit_planner.defaults.CHECK_CPU_LIMIT`).
SIGINT/SIGTERM cancels a running planning call or check and ends the node within 2 s.

Run: ``ros2 run tmkit_planner planner_node --ros-args -p scene:=panda_blocks`` on a
full ROS 2 install, or ``tmkit node planner --ros-args ...`` here.
"""

from __future__ import annotations

import os
import sys
import threading
import time

from diagnostic_msgs.msg import KeyValue
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from tmkit_msgs.action import PlanTaskMotion
from tmkit_msgs.msg import TaskMotionPlan
from tmkit_msgs.srv import CheckPlan, PlanTask
from tmkit_ros import planmsg
from tmkit_ros.interfaces import (
    CHECK_PLAN_SERVICE,
    PLAN_QOS,
    PLAN_TASK_MOTION_SERVICE,
    PLAN_TASK_SERVICE,
    PLAN_TOPIC,
    WORLD_READER_QOS,
    WORLD_TOPIC,
    check_report,
)
from tmkit_ros.nodeutil import init_rclpy, node_main, spin_until_shutdown
from tmkit_ros.params import AT_START, Param, declare
from tmkit_ros.planmsg import joint_state_to_dict
from tmkit_ros.sourced import Sender, SourcedReader, expected_node
from tmkit_ros.worldmsg import WorldFollower, WorldStateMsg, msg_to_world

from .. import defaults
from ..scene.world import WorldState
from ..scene.worldgate import WorldGate, check_values
from ..service import PlanAnswer, PlanningService, TaskRequest
from ..service.pool import PlanningPool, default_workers
from ..service.queue import CheckFailed, RequestQueue
from ..tamp import TampOptions

#: Longest wait for a request's ``min_world_version`` (s).
WORLD_WAIT = 5.0
#: Executor threads.  A planning request holds its callback's thread until its answer is
#: back (queued in the pool or planning), and a request is only taken from DDS when a
#: thread is free: with too few threads, later requests (refusals included) wait untaken,
#: and beyond the service's DDS history (10) they are dropped unanswered.
EXECUTOR_THREADS = 64
#: Planning requests in flight at once; more are answered "busy" at once, so threads stay
#: free to take (and refuse or answer) every request.
MAX_IN_FLIGHT = EXECUTOR_THREADS - 16
#: QoS of the services.  The default keeps the last 10 requests and responses: a burst of
#: answers (refusals take milliseconds) to more clients than that, not yet acknowledged by
#: them, overwrote older responses in the writer's history, and those requests were never
#: answered.  The depth bounds requests and answers in flight, as MAX_IN_FLIGHT does.
SERVICE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=4 * EXECUTOR_THREADS,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: The planner's parameters; the defaults are tmkit_planner.defaults'.
PARAMETERS: tuple[Param, ...] = (
    Param("scene", defaults.SCENE, "Default scene: bundled name or path to a scene YAML file.", AT_START),
    Param("domain", "", "Default PDDL domain: path or bundled name; empty = the semantics' own.", AT_START),
    Param("semantics", defaults.SEMANTICS, "Domain semantics: 'blocks' or a Python file.", AT_START),
    Param("timeout", defaults.TIMEOUT, "Default planning time limit (s) when a request gives 0.", fp=(0.001, 86400.0)),
    Param("seed", defaults.SEED, "Default motion-layer seed when a request gives a negative seed.", ir=(0, 2**31 - 1)),
    Param("output_dir", "", "Directory to write each plan file to; empty = do not write.", AT_START),
    Param("planner", defaults.MOTION_PLANNER, "OMPL geometric planner (RRTConnect, RRT, PRM, BiTRRT, ...).", AT_START),
    Param("max_horizon", defaults.MAX_HORIZON, "Longest task plan considered.", AT_START, ir=(1, 1000)),
    Param(
        "motion_timeout", defaults.MOTION_TIMEOUT, "Time limit (s) of one motion query.", AT_START, fp=(0.001, 3600.0)
    ),
    Param(
        "deterministic",
        False,
        "Bound planning by work (OMPL iterations, IK attempts), not wall time: the same request on the same "
        "world gives the same plan on any load (a request's deterministic field turns it on for that request).",
        AT_START,
    ),
    Param(
        "gripper_motions",
        True,
        "Where the robot has finger joints, the fingers close on an object before its grasp and open before "
        "its release, as motions of their own (false: TMKit's kinematic grasps, the fingers never move).",
        AT_START,
    ),
    Param("frame_id", "world", "frame_id of published plans.", AT_START),
    Param(
        "allowed_roots",
        "",
        "Directories (':'-separated) whose files requests may name; empty = bundled data and package share dirs.",
        AT_START,
    ),
    Param(
        "use_world",
        True,
        "Plan from the latest world on tmkit/world when a request gives no start world "
        "(false: always from the scene file's start).",
        AT_START,
    ),
    Param(
        "world_source",
        "",
        "Node whose worlds on tmkit/world are adopted (fully qualified, or relative to this node's "
        "namespace); empty = tmkit_executor of this namespace.",
        AT_START,
    ),
    Param(
        "workers",
        default_workers(),
        "Planning worker processes (1: plan in the node, one at a time).",
        AT_START,
        ir=(1, 256),
    ),
)


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("tmkit_planner")
        p = self.params = declare(self, PARAMETERS)
        self.output_dir = p.output_dir
        self.frame_id = p.frame_id
        self.use_world = p.use_world
        self.world_source = expected_node(self, p.world_source)
        workers = p.workers
        settings = dict(
            scene=p.scene,
            domain=p.domain,
            semantics=p.semantics,
            timeout=p.timeout,
            seed=p.seed,
            allowed_roots=p.allowed_roots,
            options=TampOptions(
                planner=p.planner,
                max_horizon=p.max_horizon,
                motion_timeout=p.motion_timeout,
                deterministic=p.deterministic,
                gripper_motions=p.gripper_motions,
            ),
        )
        self.service = PlanningService(**settings)
        self.pool = PlanningPool(workers, **settings) if workers > 1 else None
        self.queue = RequestQueue(
            self.service, self.pool, self.get_logger(), max_in_flight=MAX_IN_FLIGHT, output_dir=self.output_dir
        )
        self._stopping = self.queue.stopping
        self._world_cv = threading.Condition()
        self._world: WorldStateMsg | None = None
        self._worlds: WorldFollower | None = None
        self._gate_lock = threading.Lock()
        group = ReentrantCallbackGroup()
        self.plan_pub = self.create_publisher(TaskMotionPlan, PLAN_TOPIC, PLAN_QOS)
        # load the default scene now, so the first request does not pay for it
        sc = None
        try:
            sc = self.service.scene("")
            self._worlds = WorldFollower(WorldGate(sc), self.world_source, self.get_logger())
        except Exception as e:  # keep serving: requests may name another scene
            self.get_logger().error(f"default scene '{p.scene}' does not load: {e}")
        self._reader = SourcedReader(self, callback_group=group)
        self._reader.subscribe(WorldStateMsg, WORLD_TOPIC, WORLD_READER_QOS, self._on_world)
        self._reader.start()
        self.create_service(
            PlanTask, PLAN_TASK_SERVICE, self._on_plan_task, qos_profile=SERVICE_QOS, callback_group=group
        )
        self.create_service(
            CheckPlan, CHECK_PLAN_SERVICE, self._on_check_plan, qos_profile=SERVICE_QOS, callback_group=group
        )
        self._action = ActionServer(
            self,
            PlanTaskMotion,
            PLAN_TASK_MOTION_SERVICE,
            execute_callback=self._on_plan_goal,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=lambda handle: CancelResponse.ACCEPT,
            callback_group=group,
        )
        if sc is not None:  # said once everything it serves exists
            self.get_logger().info(
                f"ready: scene '{sc.name}' ({len(sc.joint_names)} joints), semantics '{p.semantics}', "
                f"worlds from {self.world_source}"
            )

    def destroy_node(self) -> None:
        self._reader.close()
        super().destroy_node()

    # ------------------------------------------------------------------ world
    def _on_world(self, msg: WorldStateMsg, sender: Sender) -> None:
        """Adopt ``msg`` if it comes from the executor followed and passes the gate; else log why, once."""
        with self._gate_lock:
            if self._worlds is None:
                return  # no scene to check worlds against (logged at start)
            if self._worlds.offer(msg, sender) is None:
                return
        with self._world_cv:  # the latest adopted (a restarted executor starts again at version 1)
            self._world = msg
            self._world_cv.notify_all()

    def latest_world(self, min_version: int = 0, wait: float = WORLD_WAIT) -> WorldStateMsg | None:
        """The latest world received; with ``min_version``, wait up to ``wait`` s for one that new.
        Raises ValueError when it does not come."""
        with self._world_cv:
            if min_version > 0:
                ok = self._world_cv.wait_for(
                    lambda: (self._world is not None and self._world.version >= min_version) or self._stopping.is_set(),
                    timeout=wait,
                )
                if not ok or self._world is None or self._world.version < min_version:
                    have = "none" if self._world is None else str(self._world.version)
                    raise ValueError(
                        f"min_world_version {min_version}: no such world received on {WORLD_TOPIC} "
                        f"within {wait:g} s (latest: {have})"
                    )
            return self._world

    def _start_world(self, r, scene_spec: str) -> WorldState | None:
        """The start world of a request: its own, the latest received, or None (the scene file's start)."""
        given = msg_to_world(r.start_world)
        if not given.empty:
            check_values(given)  # a NaN is "not finite", named, not a collision found later
            return given
        latest = self.latest_world(int(r.min_world_version))
        if latest is None or not self.use_world:
            return None
        w = msg_to_world(latest)
        try:
            name = self.service.scene(scene_spec).name
        except Exception:
            return w  # the planning call reports the bad scene
        if w.scene and w.scene != name:
            self.get_logger().info(
                f"the current world is of scene '{w.scene}'; planning on scene '{name}' from its file's start"
            )
            return None
        return w

    # ------------------------------------------------------------------ planning
    def _run(self, req: TaskRequest, progress=None, cancel=None) -> PlanAnswer:
        self.service.default_timeout = self.params.timeout
        self.service.default_seed = self.params.seed
        return self.queue.plan(req, progress, cancel)

    def _plan_msg(self, ans: PlanAnswer) -> TaskMotionPlan:
        res = ans.result
        return planmsg.plan_to_msg(
            res.plan, stamp=self.get_clock().now().to_msg(), frame_id=self.frame_id, assumed=ans.assumed_world
        )

    def _fill(self, out, ans: PlanAnswer) -> None:
        out.success = ans.success
        out.message = ans.message
        out.planning_time = float(ans.planning_time)
        out.world_version = int(ans.world_version)
        out.statistics = [KeyValue(key=k, value=v) for k, v in ans.statistics.items()]
        if ans.success:  # converted once: published on tmkit/plan and answered
            msg = self._plan_msg(ans)
            self.plan_pub.publish(msg)
            out.plan_file = ans.plan_file
            out.plan = msg
            out.trajectories = [op.motion for op in msg.ops if op.type == op.MOTION_PLAN]

    def _request(self, r) -> TaskRequest:
        return TaskRequest(
            domain=r.domain,
            problem=r.problem,
            goal=r.goal,
            scene=r.scene,
            start=joint_state_to_dict(r.start) if r.start.name else {},
            timeout=float(r.timeout),
            seed=int(r.seed),
            world=self._start_world(r, r.scene),
            deterministic=bool(getattr(r, "deterministic", False)),  # PlanTaskMotion goals: the node's setting
        )

    def _on_plan_task(self, request: PlanTask.Request, response: PlanTask.Response) -> PlanTask.Response:
        try:
            ans = self._run(self._request(request))
        except Exception as e:  # never let a request take the node down
            self.get_logger().error(f"plan_task failed: {type(e).__name__}: {e}")
            ans = PlanAnswer(False, "invalid_request", f"{type(e).__name__}: {e}")
        self._fill(response, ans)
        return response

    def _on_plan_goal(self, handle) -> PlanTaskMotion.Result:
        t0 = time.monotonic()
        fb = PlanTaskMotion.Feedback()
        phase_of = {"horizon": "task", "candidate": "motion", "motion": "motion", "learned": "task"}

        def progress(kind: str, info: dict) -> None:
            fb.phase = phase_of.get(kind, kind)
            if kind == "horizon":
                fb.horizon = int(info["horizon"])
            elif kind == "candidate":
                fb.candidates = int(info["n"])
            elif kind == "motion":
                fb.motion_attempts += 1
            elif kind == "learned":
                fb.constraints += 1
            fb.elapsed = time.monotonic() - t0
            handle.publish_feedback(fb)

        result = PlanTaskMotion.Result()
        try:
            fb.phase = "loading"
            handle.publish_feedback(fb)
            ans = self._run(self._request(handle.request), progress=progress, cancel=lambda: handle.is_cancel_requested)
        except Exception as e:
            ans = PlanAnswer(False, "invalid_request", f"{type(e).__name__}: {e}")
        self._fill(result, ans)
        result.status = ans.status
        if ans.status == "canceled":
            handle.canceled()
        elif ans.success:
            handle.succeed()
        else:
            handle.abort()
        return result

    # ------------------------------------------------------------------ checking
    def _on_check_plan(self, request: CheckPlan.Request, response: CheckPlan.Response) -> CheckPlan.Response:
        try:
            ans = self.queue.check(
                request.plan_file,
                request.scene,
                lambda: joint_state_to_dict(request.start) if request.start.name else None,
                float(request.resolution),
            )
        except CheckFailed as e:
            response.ok, response.message = False, str(e)
            return response
        response.ok = ans.ok
        response.message = ans.message
        r = ans.report
        stamp = self.get_clock().now().to_msg()
        if r is None:
            rep = check_report(ans.ok, [ans.message], stamp=stamp, frame_id="")
        else:
            rep = check_report(
                ans.ok,
                r.violations,
                stamp=stamp,
                frame_id="",
                op_index=r.op_index,
                waypoint_index=r.waypoint_index,
                min_distance=r.min_distance,
                states_checked=r.states_checked,
            )
        response.report = rep
        return response


def main(args: list[str] | None = None) -> int:
    return node_main("tmkit_planner", lambda: _main(args))


def _main(args: list[str] | None) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    init_rclpy(args if args is not None else sys.argv)
    node = PlannerNode()

    def stop() -> None:
        node.queue.stop()  # a running planning call or check is canceled at its next step
        with node._world_cv:
            node._world_cv.notify_all()
        print("tmkit_planner: shutting down", file=sys.stderr, flush=True)
        if node.pool is not None:
            node.pool.close()
        node._reader.close()

    spin_until_shutdown(node, MultiThreadedExecutor(num_threads=EXECUTOR_THREADS), stop=stop)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
