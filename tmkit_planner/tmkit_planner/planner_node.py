"""The planner node: ``/tmkit/plan_task`` (service), ``/tmkit/plan_task_motion`` (action
with feedback and cancel), ``/tmkit/check_plan`` (service); publishes every new plan
on ``/tmkit/plan`` (transient local).

Concurrency: requests are served by a multi-threaded executor, each callback in its
own thread; planning calls run in ``workers`` worker processes (parameter; default
one per core, :mod:`tmkit_planner.pool`), first come first served, or with
``workers`` = 1 in the node behind one lock (a planning call holds a CPU core).  Every request gets an
answer; a client that gives up does not affect the node.  Checking requests are not
queued behind planning.

Run: ``ros2 run tmkit_planner planner_node --ros-args -p scene:=panda_blocks`` on a
full ROS 2 install, or ``tmkit node planner --ros-args ...`` here.
"""

from __future__ import annotations

import os
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from tmkit_msgs.action import PlanTaskMotion
from tmkit_msgs.msg import CheckReport, TaskMotionPlan
from tmkit_msgs.srv import CheckPlan, PlanTask

from . import planmsg
from .pool import PlanningPool, default_workers
from .service import PlanAnswer, PlanningService, PlanRequest
from .nodeutil import spin_until_shutdown
from .tamp import TampOptions

#: QoS of /tmkit/plan: late subscribers (an executor started later) get the last plan.
PLAN_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def _start_dict(js) -> dict[str, float]:
    if len(js.name) != len(js.position):
        raise ValueError(f"start: {len(js.name)} joint names but {len(js.position)} positions")
    return dict(zip(js.name, (float(x) for x in js.position)))


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("tmkit_planner")
        p = self._param
        scene = p("scene", "panda_blocks", "Default scene: bundled name, path to a scene YAML file")
        domain = p("domain", "", "Default PDDL domain: path or bundled name; empty = the semantics' own")
        semantics = p("semantics", "blocks", "Domain semantics: 'blocks' or a Python file")
        timeout = p("timeout", 60.0, "Default planning time limit (s) when a request gives 0")
        seed = p("seed", 0, "Default motion-layer seed when a request gives a negative seed")
        self.output_dir = p("output_dir", "", "Directory to write each plan file to; empty = do not write")
        planner = p("planner", "RRTConnect", "OMPL geometric planner (RRTConnect, RRT, PRM, BiTRRT, ...)")
        horizon = p("max_horizon", 40, "Longest task plan considered")
        motion_timeout = p("motion_timeout", 2.0, "Time limit (s) of one motion query")
        self.frame_id = p("frame_id", "world", "frame_id of published plans")
        workers = p("workers", default_workers(), "Planning worker processes (1 = plan in the node, one at a time)")
        settings = dict(scene=scene, domain=domain, semantics=semantics, timeout=timeout, seed=seed,
                        options=TampOptions(planner=planner, max_horizon=horizon, motion_timeout=motion_timeout))
        self.service = PlanningService(**settings)
        self.pool = PlanningPool(workers, **settings) if workers > 1 else None
        self._plan_lock = threading.Lock()
        self._count = 0
        group = ReentrantCallbackGroup()
        self.plan_pub = self.create_publisher(TaskMotionPlan, "/tmkit/plan", PLAN_QOS)
        self.create_service(PlanTask, "/tmkit/plan_task", self._on_plan_task, callback_group=group)
        self.create_service(CheckPlan, "/tmkit/check_plan", self._on_check_plan, callback_group=group)
        self._action = ActionServer(
            self,
            PlanTaskMotion,
            "/tmkit/plan_task_motion",
            execute_callback=self._on_plan_goal,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=lambda handle: CancelResponse.ACCEPT,
            callback_group=group,
        )
        # load the default scene now, so the first request does not pay for it
        try:
            sc = self.service.scene("")
            self.get_logger().info(f"ready: scene '{sc.name}' ({len(sc.joint_names)} joints), semantics '{semantics}'")
        except Exception as e:  # keep serving: requests may name another scene
            self.get_logger().error(f"default scene '{scene}' does not load: {e}")

    def _param(self, name: str, default, description: str):
        return self.declare_parameter(name, default, ParameterDescriptor(description=description)).value

    # ------------------------------------------------------------------ planning
    def _run(self, req: PlanRequest, progress=None, cancel=None) -> PlanAnswer:
        self.get_logger().info(f"planning: goal {req.goal or '<from problem>'} on scene '{req.scene or self.service.default_scene}'")
        if self.pool is not None:  # in a free worker process (queued when all are busy)
            ans = self.pool.plan(req, progress=progress, cancel=cancel)
        else:
            with self._plan_lock:  # one planning call at a time; others wait here (queued)
                ans = self.service.plan(req, progress=progress, cancel=cancel)
        if ans.success:
            self._count += 1
            self.get_logger().info(ans.message)
            msg = self._plan_msg(ans)
            self.plan_pub.publish(msg)
            if self.output_dir:
                try:
                    os.makedirs(self.output_dir, exist_ok=True)
                    path = os.path.join(self.output_dir, time.strftime("plan-%Y%m%d-%H%M%S") + f"-{self._count}.tmp")
                    with open(path, "w", encoding="utf-8") as f:
                        f.write(ans.plan_file)
                    self.get_logger().info(f"wrote {path}")
                except OSError as e:
                    self.get_logger().error(f"cannot write the plan file to {self.output_dir}: {e}")
        else:
            self.get_logger().warning(f"planning failed ({ans.status}): {ans.message}")
        return ans

    def _plan_msg(self, ans: PlanAnswer) -> TaskMotionPlan:
        res = ans.result
        trajs = {i: tr.to_msg(self.frame_id) for i, tr in res.trajectories.items()}
        return planmsg.plan_to_msg(res.plan, trajectories=trajs, stamp=self.get_clock().now().to_msg(), frame_id=self.frame_id)

    def _fill(self, out, ans: PlanAnswer) -> None:
        out.success = ans.success
        out.message = ans.message
        out.planning_time = float(ans.planning_time)
        out.statistics = [KeyValue(key=k, value=v) for k, v in ans.statistics.items()]
        if ans.success:
            msg = self._plan_msg(ans)
            out.plan_file = ans.plan_file
            out.plan = msg
            out.trajectories = [op.motion for op in msg.ops if op.type == op.MOTION_PLAN]

    @staticmethod
    def _request(r) -> PlanRequest:
        return PlanRequest(
            domain=r.domain, problem=r.problem, goal=r.goal, scene=r.scene,
            start=_start_dict(r.start) if r.start.name else {}, timeout=float(r.timeout), seed=int(r.seed),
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
            start = _start_dict(request.start) if request.start.name else None
            ans = self.service.check(request.plan_file, request.scene, start, float(request.resolution))
        except Exception as e:
            response.ok, response.message = False, f"{type(e).__name__}: {e}"
            return response
        response.ok = ans.ok
        response.message = ans.message
        rep = CheckReport()
        rep.header.stamp = self.get_clock().now().to_msg()
        rep.ok = ans.ok
        r = ans.report
        if r is not None:
            rep.op_index = -1 if r.op_index is None else int(r.op_index)
            rep.waypoint_index = -1 if r.waypoint_index is None else int(r.waypoint_index)
            rep.violations = list(r.violations)
            rep.min_distance = float("nan") if r.min_distance is None else float(r.min_distance)
            rep.states_checked = int(r.states_checked)
        else:
            rep.op_index = rep.waypoint_index = -1
            rep.violations = [ans.message]
            rep.min_distance = float("nan")
        response.report = rep
        return response


def main(args: list[str] | None = None) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(args=args if args is not None else sys.argv)
    node = PlannerNode()

    def on_exit() -> None:
        if rclpy.ok():
            node.get_logger().info("shutting down")
        if node.pool is not None:
            node.pool.close()

    spin_until_shutdown(node, MultiThreadedExecutor(num_threads=max(4, (os.cpu_count() or 2) + 2)), on_exit)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
