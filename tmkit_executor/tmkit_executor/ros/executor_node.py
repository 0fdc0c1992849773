"""The executor node: stream task-motion plans as checked ``sensor_msgs/JointState``.

A thin ROS shell over :class:`tmkit_executor.execution.Executor` (see ``docs/executor.md``):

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

With ``mode:=controller`` it publishes no ``joint_states``: it commands a
ros2_control ``joint_trajectory_controller`` (``<controller>/joint_trajectory``, or the
``FollowJointTrajectory`` action where ``control_msgs`` is installed) and takes the
robot's ``joint_states`` as the truth (:mod:`tmkit_executor.controller`,
:mod:`tmkit_executor.ros.robot_link`), and publishes each goal's tracking errors on
``tmkit/tracking`` (``std_msgs/String``, JSON).  ``controller_interface`` names the link, looked
up in the registry of controller interfaces (:func:`tmkit_executor.controller.create_link`).

All names are relative: ``__ns:=/r1`` gives a separate stack.

Run: ``tmkit node executor --ros-args -p scene:=panda_blocks`` (or
``ros2 run tmkit_executor executor_node`` on a full ROS 2 install).
"""

from __future__ import annotations

import json
import sys

import numpy as np
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent, TaskMotionPlan
from tmkit_planner.checker import Checker
from tmkit_planner.checker.budget import ops_refusal
from tmkit_planner.scene import ConfigurationError, SceneError, SceneModel, load_scene
from tmkit_ros.interfaces import (
    ACTION_TOPIC,
    CHECK_TOPIC,
    EVENT_QOS,
    EVENT_WRITER_QOS,
    EXECUTE_PLAN_ACTION,
    JOINT_STATE_QOS,
    JOINT_STATES_TOPIC,
    LATCHED_QOS,
    PLAN_QOS,
    PLAN_TOPIC,
    REPARENT_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    SCENE_MARKERS_TOPIC,
    WORLD_QOS,
    WORLD_TOPIC,
)
from tmkit_ros.nodeutil import init_rclpy, node_main, spin_until_shutdown, start_parameter
from tmkit_ros.params import declare
from tmkit_ros.planmsg import f64_array, msg_assumed_world, msg_to_plan
from tmkit_ros.tf import TfPublisher
from tmkit_ros.worldmsg import WorldStateMsg

from .. import execution
from ..controller import ControllerRunner, RobotLink, create_link
from ..execution import Executor, Job, JobResult, plan_text_refusal
from ..report import Report
from . import markers as markers_mod
from .executor_params import PARAMETERS, check_mode, controller_interface, controller_settings, settings
from .output import ExecutorTopics, report_msg

__all__ = ["TRACKING_TOPIC", "ExecutionRequest", "ExecutorNode", "Job", "JobResult", "main", "subscribe_tracking"]

#: Seconds between two looks of a goal's execute loop at a cancel request (and its feedback).
CANCEL_POLL = 0.1
#: controller mode: the tracking errors of each goal (std_msgs/String, JSON: samples, max_rad, rms_rad per joint)
TRACKING_TOPIC = "tmkit/tracking"


def subscribe_tracking(node: Node, callback) -> None:
    """Call ``callback(dict)`` with each goal's tracking errors published on :data:`TRACKING_TOPIC`."""
    node.create_subscription(String, TRACKING_TOPIC, lambda m: callback(json.loads(m.data)), EVENT_QOS)


class ExecutionRequest(execution.ExecutionRequest):
    """:class:`tmkit_executor.execution.ExecutionRequest` ("run a plan"), and read from a message."""

    @classmethod
    def from_msg(cls, msg: TaskMotionPlan, **kw) -> ExecutionRequest:
        """The plan of a ``TaskMotionPlan`` and the world it was made for; motions whose points
        have times are timed.  Raises ValueError for a bad op or a malformed assumed world."""
        return cls(plan=msg_to_plan(msg), world=msg_assumed_world(msg), **kw)


class ExecutorNode(Node):
    """Executes plans: validates, times, streams and checks them (:class:`~tmkit_executor.execution.Executor`).

    ``serve=False`` leaves out the action server and the ``/tmkit/plan``
    subscription (``tmkit replay`` and the benchmark drive :meth:`start_job`
    directly).
    """

    def __init__(self, node_name: str = "tmkit_executor", serve: bool = True, **kwargs):
        super().__init__(node_name, **kwargs)
        self.params = declare(self, PARAMETERS)
        self.frame_id = self.params.frame_id
        self.scene: SceneModel = load_scene(self.params.scene)
        start_q = start_parameter(self.scene, self.params.start)
        self._marker_checker = Checker(self.scene)  # used by the marker timer only
        self._markers_sent = False

        try:
            self.mode = check_mode(self.params)
        except ValueError as e:
            raise ConfigurationError(str(e)) from None
        self.link: RobotLink | None = None
        runner = None
        self.joint_state_pub = None
        if self.mode == "stream":
            self.joint_state_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, JOINT_STATE_QOS)
        else:
            try:
                controller_settings(self.params, self.scene.joint_names)  # bad tolerances fail at start
                # the registered controller interface (ros/robot_link.py: topic, action) on this node
                self.link = create_link(
                    controller_interface(self.params),
                    self,
                    self.scene,
                    self.params.controller,
                    callback_group=ReentrantCallbackGroup(),
                    robot_source=self.params.robot_source,
                )
            except ValueError as e:
                raise ConfigurationError(str(e)) from None
            runner = ControllerRunner(
                self.scene, self.link, lambda: controller_settings(self.params, self.scene.joint_names)
            )
        self._world_from_robot = False
        self.reparent_pub = self.create_publisher(Reparent, REPARENT_TOPIC, EVENT_WRITER_QOS)
        self.action_pub = self.create_publisher(ActionEvent, ACTION_TOPIC, EVENT_WRITER_QOS)
        self.check_pub = self.create_publisher(CheckReport, CHECK_TOPIC, EVENT_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, SCENE_MARKERS_TOPIC, 10)
        self.world_pub = self.create_publisher(WorldStateMsg, WORLD_TOPIC, WORLD_QOS)
        # TF like robot_state_publisher, from the states this node publishes (its own mode)
        self.tf = (
            TfPublisher(self, self.scene, self.frame_id, self.params.tf_rate)
            if runner is None and self.params.publish_tf
            else None
        )
        out = ExecutorTopics(self)
        self.core = Executor(
            self.scene,
            out,
            lambda: settings(self.params),
            start_q,
            frame_id=self.frame_id,
            runner=runner,
            **self._stream_time(),
        )
        if runner is not None:
            runner.log = out.log
            self.tracking_pub = self.create_publisher(String, TRACKING_TOPIC, EVENT_QOS)
            runner.on_stats = lambda st: self.tracking_pub.publish(String(data=json.dumps(st.as_dict())))
        self.core.publish_world(*self.core.current())
        if self.params.publish_robot_description:
            self.description_pub = self.create_publisher(String, ROBOT_DESCRIPTION_TOPIC, LATCHED_QOS)
            try:
                self.description_pub.publish(String(data=markers_mod.robot_description(self.scene)))
            except (OSError, FileNotFoundError) as e:
                self.get_logger().error(f"robot_description not published: {e}")

        self._timers_group = MutuallyExclusiveCallbackGroup()
        idle_rate = self.params.idle_rate
        if idle_rate > 0:
            self.create_timer(1.0 / idle_rate, self._publish_idle, callback_group=self._timers_group)
        marker_rate = self.params.marker_rate
        if marker_rate > 0:
            self.create_timer(1.0 / marker_rate, self._publish_markers, callback_group=self._timers_group)

        self._action_server: ActionServer | None = None
        if serve:
            group = ReentrantCallbackGroup()
            self._action_server = ActionServer(
                self,
                ExecutePlan,
                EXECUTE_PLAN_ACTION,
                execute_callback=self._execute,
                goal_callback=self._on_goal,
                cancel_callback=self._on_cancel,
                callback_group=group,
            )
            self.create_subscription(TaskMotionPlan, PLAN_TOPIC, self._on_plan, PLAN_QOS, callback_group=group)
        self.get_logger().info(
            f"executor ready: scene {self.scene.name} ({len(self.scene.joint_names)} joints), "
            f"rate {self.params.rate:g} Hz"
            + (f", serving {self.resolve_topic_name(EXECUTE_PLAN_ACTION)}" if serve else "")
            + (", auto_execute on" if self.params.auto_execute else "")
            + (f", controller mode: {self._describe_link()}" if self.link is not None else "")
        )

    def _describe_link(self) -> str:
        """The link's own description (``describe()``), else its interface's name."""
        describe = getattr(self.link, "describe", None)
        return describe() if describe is not None else self.params.controller_interface

    def report_msg(self, r: Report) -> CheckReport:
        """The ``tmkit_msgs/CheckReport`` of an executor report (in the node's frame)."""
        return report_msg(r, self.frame_id)

    # ------------------------------------------------------------------ jobs

    def start_job(self, request: execution.ExecutionRequest, reserved: bool = False, on_done=None) -> Job:
        """Validate and stream ``request`` on a new thread; returns at once (see :meth:`Executor.start_job`)."""
        return self.core.start_job(request, reserved=reserved, on_done=on_done)

    def _publish_idle(self) -> None:
        if self.link is None:
            self.core.when_idle(self._publish_state_now)
            return
        m = self.link.latest()  # controller mode: the robot's state is the current one
        if m is not None and self.core.follow(m.q) and not self._world_from_robot:
            self._world_from_robot = True
            self.core.publish_world(m.q, self.core.current()[1])

    def _stream_time(self) -> dict:
        """The time the stream keeps: the monotonic clock, or under ``use_sim_time`` the node's
        clock (``/clock``), so that a plan streams at the pace of the clock the graph keeps."""
        if not self.get_parameter("use_sim_time").value:
            return {}
        clk = self.get_clock()

        def sleep(seconds: float) -> None:
            clk.sleep_for(Duration(nanoseconds=max(int(seconds * 1e9), 0)))

        return {"clock": lambda: clk.now().nanoseconds, "sleep": sleep}

    def _publish_state_now(self, q: np.ndarray) -> None:
        now = self.get_clock().now()
        m = JointState()
        m.header.stamp = now.to_msg()
        m.name = list(self.scene.joint_names)
        m.position = f64_array(q)
        m.velocity = f64_array(np.zeros(self.scene.nq))
        self.joint_state_pub.publish(m)
        if self.tf is not None:
            self.tf.publish(q, now.nanoseconds)

    def _publish_markers(self) -> None:
        q, st = self.core.current()
        try:
            shapes = markers_mod.scene_shapes(
                self._marker_checker,
                np.array(q),
                st,
                include_robot=self.params.markers_include_robot,
            )
        except Exception as e:  # never let drawing take the node down
            self.get_logger().warning(f"scene markers: {e}", throttle_duration_sec=10.0)
            return
        arr = markers_mod.to_marker_array(
            shapes, self.get_clock().now().to_msg(), self.frame_id, delete_first=not self._markers_sent
        )
        self._markers_sent = True
        self.marker_pub.publish(arr)

    # ------------------------------------------------------------------ action server

    def _on_goal(self, goal: ExecutePlan.Goal) -> GoalResponse:
        if not self.core.try_reserve():
            self.get_logger().warning("rejected a goal: a plan is already executing (one goal at a time)")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle) -> CancelResponse:
        # the goal's execute loop passes it to the job once the goal is CANCELING (within
        # CANCEL_POLL): a job that ended canceled then always ends a goal that is canceling
        return CancelResponse.ACCEPT

    def _execute(self, goal_handle) -> ExecutePlan.Result:
        goal: ExecutePlan.Goal = goal_handle.request
        too_many = ops_refusal(len(goal.plan.ops), "plan")
        if too_many is not None:  # before the message is converted
            req = ExecutionRequest(error=too_many, source="goal")
        elif goal.plan.ops:
            try:
                req = ExecutionRequest.from_msg(goal.plan, speed_scale=goal.speed_scale, source="goal")
            except ValueError as e:
                req = ExecutionRequest(error=f"bad TaskMotionPlan: {e}", source="goal")
        else:
            refused = plan_text_refusal(goal.plan_file)
            if refused is None:
                req = ExecutionRequest(text=goal.plan_file, speed_scale=goal.speed_scale, source="goal")
            else:
                req = ExecutionRequest(error=refused, source="goal")
        job = self.start_job(req, reserved=True)
        fb = ExecutePlan.Feedback()
        while not job.done.wait(CANCEL_POLL):
            if goal_handle.is_cancel_requested:
                job.cancel.set()  # a stream stops at its next tick, a pre-check at its next op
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
        result.report = self.report_msg(r.report)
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
        if not self.params.auto_execute:
            return
        try:
            req = ExecutionRequest.from_msg(msg, source=self.resolve_topic_name(PLAN_TOPIC))
        except ValueError as e:
            self.get_logger().error(f"ignored a plan on {PLAN_TOPIC}: {e}")
            return
        if not self.core.try_reserve():
            self.get_logger().warning(f"ignored a plan on {PLAN_TOPIC}: a plan is already executing")
            return
        self.start_job(req, reserved=True)

    def shutdown(self) -> None:
        """Stop a running stream (as a cancel) and wait for its thread."""
        self.core.cancel(wait=1.0)

    def destroy_node(self) -> None:
        close = getattr(self.link, "close", None)  # a link stops taking states before the node goes
        if close is not None:
            close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the executor node until shutdown; returns the exit code."""
    return node_main("tmkit_executor", lambda: _main(args))


def _main(args: list[str] | None) -> int:
    sys.setswitchinterval(0.0005)  # the stream thread gets the GIL back quickly
    init_rclpy(args)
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
