"""The executor's link to a robot in controller mode: ``joint_states`` in, a trajectory controller out.

:class:`RobotLinkNode` implements :class:`tmkit_executor.controller.link.RobotLink` on an
executor node:

* it subscribes ``joint_states`` (the robot's, taken as the truth); a state naming only
  some joints updates those, the others keep their last value; the first state must
  name every non-mimic joint of the scene; a position at most :data:`LIMIT_SLACK` beyond
  a joint limit (a finger pressing on its stop) is taken at the limit;
* it commands ``<controller>/joint_trajectory`` (``trajectory_msgs/JointTrajectory``,
  ros2_control's topic interface) or, where ``control_msgs`` is installed and
  ``controller_interface`` allows it, the ``<controller>/follow_joint_trajectory``
  action (``control_msgs/action/FollowJointTrajectory``): one goal per motion, a hold as a
  new goal (it preempts the running one); a goal the controller rejects or aborts (its
  result code and error_string) is :meth:`RobotLinkNode.motion_failed`;
* where the scene's gripper has a controller of its own (``robot.gripper_controller``), it
  sends the gripper's motions as ``control_msgs/action/GripperCommand`` goals to that action.

Importing this module registers the two as controller interfaces ``topic`` and ``action``
(:func:`tmkit_executor.controller.register_link`, made on the executor node); ``auto``, the
executor node's default, is the action where ``control_msgs`` is installed (:func:`auto_interface`).
The trajectories are built by :func:`tmkit_ros.planmsg.trajectory_msg`.

``control_msgs`` comes with a full ROS 2 install (``ros-jazzy-control-msgs``); where there is
none, tmkit's setup builds it in ``ros_ws`` from ``interfaces/control_msgs``.
"""

from __future__ import annotations

import importlib
import threading
import time

import numpy as np
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from tmkit_planner.scene import SceneModel
from tmkit_planner.scene.joints import nearest_turn
from tmkit_ros.interfaces import JOINT_STATES_TOPIC, stamp_to_ns
from tmkit_ros.planmsg import trajectory_msg
from tmkit_ros.sourced import Sender, SourcedReader, expected_node

from ..controller.gripper import own_gripper
from ..controller.link import LIMIT_SLACK, GripResult, Measured, register_link

__all__ = ["AUTO", "RobotLinkNode", "auto_interface", "control_msgs_action", "gripper_command_action"]

#: The interface the executor node picks itself: ``action`` where control_msgs is installed, else ``topic``.
AUTO = "auto"
#: Seconds a goal waits for the controller to be discovered before it is refused.
DISCOVERY_WAIT = 2.0
#: Under simulated time: wall seconds after which a wait for the robot's next state ends
#: even though the simulated clock has not advanced by its timeout (a sim that stopped).
STALLED_CLOCK_WAIT = 10.0
#: Under simulated time: wall seconds between two looks at the clock while waiting for a state.
SIM_TIME_POLL = 0.005
#: Under simulated time: wall seconds a state gets to arrive after the clock passed its wait's
#: end (``/clock`` and ``joint_states`` are two topics: a state sent before the clock moved on
#: may be taken after it).
SIM_TIME_GRACE = 0.05
TRAJECTORY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: The robot's joint_states: only the newest state matters.  A reader that falls behind the
#: robot's rate (a loaded machine, a callback delayed by other work in the process) takes the
#: newest state next, not a queue of old ones: what the executor tracks, holds at and
#: publishes as the world is then never more than one state behind the arm.
ROBOT_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)


def control_msgs_action():
    """``control_msgs.action.FollowJointTrajectory`` where it is installed, else None."""
    try:
        return importlib.import_module("control_msgs.action").FollowJointTrajectory
    except (ImportError, AttributeError):
        return None


def gripper_command_action():
    """``control_msgs.action.GripperCommand`` where it is installed, else None."""
    try:
        return importlib.import_module("control_msgs.action").GripperCommand
    except (ImportError, AttributeError):
        return None


def auto_interface() -> str:
    """What ``controller_interface:=auto`` is: ``action`` where control_msgs is installed, else ``topic``."""
    return "action" if control_msgs_action() is not None else "topic"


#: FollowJointTrajectory's result codes by value (control_msgs/action/FollowJointTrajectory)
RESULT_CODES = {
    0: "SUCCESSFUL",
    -1: "INVALID_GOAL",
    -2: "INVALID_JOINTS",
    -3: "OLD_HEADER_TIMESTAMP",
    -4: "PATH_TOLERANCE_VIOLATED",
    -5: "GOAL_TOLERANCE_VIOLATED",
}
#: action_msgs/GoalStatus values
_STATUS = {4: "succeeded", 5: "canceled", 6: "aborted"}


class RobotLinkNode:
    """Topics (and optionally the action) of one controller, on ``node`` (see the module docstring)."""

    def __init__(
        self,
        node,
        scene: SceneModel,
        controller: str,
        interface: str = AUTO,
        callback_group=None,
        robot_source: str = "",
    ):
        if interface == AUTO:
            interface = auto_interface()
        if interface not in ("topic", "action"):
            raise ValueError(f"parameter controller_interface: {interface!r} is not one of {AUTO}, topic, action")
        self.node = node
        self.scene = scene
        self.names = scene.joint_names
        self._index = {n: i for i, n in enumerate(self.names)}
        self._mimic = {scene.joint_names[m.index] for m in scene.mimics}
        self._q = np.array(scene.start_q, dtype=np.float64)
        self._continuous = np.asarray(scene.continuous, dtype=bool)
        self._wraps = bool(self._continuous.any())
        self._lower, self._upper = np.asarray(scene.lower), np.asarray(scene.upper)
        self._seen: set[str] = set()
        self._latest: Measured | None = None
        self._seq = 0
        self._cond = threading.Condition()
        self.topic = f"{controller}/joint_trajectory"
        self.pub = node.create_publisher(JointTrajectory, self.topic, TRAJECTORY_QOS)
        self.action_name = f"{controller}/follow_joint_trajectory"
        self._fjt = control_msgs_action() if interface == "action" else None
        if interface == "action" and self._fjt is None:
            raise ValueError("parameter controller_interface: 'action' needs control_msgs, which is not installed")
        self._client = None
        self._goal = None  # the future of the last FollowJointTrajectory goal's response
        self._result = None  # ... and of its result
        self._held = False  # the last goal is a hold (its end is no motion's)
        self._lock = threading.Lock()
        if self._fjt is not None:
            from tmkit_ros.actions import ActionClient

            self._client = ActionClient(node, self._fjt, self.action_name, callback_group=callback_group)
        self.gripper = own_gripper(scene)
        self._grip_client = None
        self._grip_goal = None
        self._grip_result = None
        if self.gripper is not None:
            self._gc = gripper_command_action()
            if self._gc is None:
                raise ValueError(
                    f"{scene.filename}: robot.gripper_controller needs control_msgs (GripperCommand), which is "
                    "not installed"
                )
            from tmkit_ros.actions import ActionClient

            self._grip_client = ActionClient(node, self._gc, self.gripper.action, callback_group=callback_group)
        self._reader: SourcedReader | None = None
        self.robot_source = ""
        self._ignored: set[str] = set()
        if robot_source.strip():
            self.robot_source = expected_node(node, robot_source)
            self._reader = SourcedReader(node, callback_group=callback_group)
            self._reader.subscribe(JointState, JOINT_STATES_TOPIC, ROBOT_STATE_QOS, self._on_sourced, latest_only=True)
            self._reader.start()
        else:
            node.create_subscription(
                JointState, JOINT_STATES_TOPIC, self._on_state, ROBOT_STATE_QOS, callback_group=callback_group
            )

    def close(self) -> None:
        """Stop taking states (before the node is destroyed)."""
        if self._reader is not None:
            self._reader.close()

    @property
    def interface(self) -> str:
        return "action" if self._client is not None else "topic"

    @property
    def gripper_interface(self) -> str:
        """``action NAME`` (the gripper's own controller) or ``trajectory`` (its joints go with the arm's)."""
        if self.gripper is None:
            return "trajectory"
        return f"action {self.node.resolve_topic_name(self.gripper.action)}"

    def describe(self) -> str:
        name = self.action_name if self._client is not None else self.topic
        return f"{self.interface} {self.node.resolve_topic_name(name)}, gripper: {self.gripper_interface}"

    # ------------------------------------------------------------------ feedback

    def _on_sourced(self, m: JointState, sender: Sender) -> None:
        if sender.node == self.robot_source:
            self._on_state(m)
        elif sender.key not in self._ignored and len(self._ignored) < 1024:
            self._ignored.add(sender.key)
            self.node.get_logger().warning(
                f"ignoring {JOINT_STATES_TOPIC} from {sender}: the robot's states come from "
                f"{self.robot_source} (robot_source)"
            )

    def _on_state(self, m: JointState) -> None:
        if len(m.position) != len(m.name):
            return
        with self._cond:
            q = self._q.copy()
            for n, x in zip(m.name, m.position, strict=True):
                i = self._index.get(n)
                if i is not None:
                    q[i] = x
                    self._seen.add(n)
            # a continuous joint's angle as the step from the last state, the short way (a driver
            # may report it wrapped into (-pi, pi]); the plan's and the world's angles are unbounded
            if self._wraps:
                q = nearest_turn(q, self._q, self._continuous)
            if not all(n in self._seen for n in self.names if n not in self._mimic):
                self._q = q
                return  # not every joint known yet
            q = self.scene.apply_mimics(q, given=[self._index[n] for n in m.name if n in self._index])
            self._q = q
            # a joint measured at most LIMIT_SLACK beyond its limit (a servo pressing on it) is at the limit
            c = np.clip(q, self._lower, self._upper)
            q = np.where(np.abs(q - c) <= LIMIT_SLACK, c, q)
            self._seq += 1
            self._latest = Measured(q, stamp_to_ns(m.header.stamp), self._seq, self.now_ns())
            self._cond.notify_all()

    def latest(self) -> Measured | None:
        with self._cond:
            return self._latest

    def wait_state(self, after_seq: int, timeout: float) -> Measured | None:
        """The first state after ``after_seq``, or None when none came within ``timeout``
        seconds of the node's clock: under simulated time (``use_sim_time`` and a ``/clock``)
        simulated seconds, so a robot simulated slower than real time is not a lost one.  A
        simulated clock that stops (its sim gone) still ends the wait after
        :data:`STALLED_CLOCK_WAIT` wall seconds."""
        clock = self.node.get_clock()
        if not getattr(clock, "ros_time_is_active", False):
            with self._cond:
                ok = self._cond.wait_for(lambda: self._latest is not None and self._latest.seq > after_seq, timeout)
                return self._latest if ok else None
        end_ns = clock.now().nanoseconds + int(timeout * 1e9)
        wall_end = time.monotonic() + max(timeout, STALLED_CLOCK_WAIT)
        passed: float | None = None  # wall time at which the clock passed end_ns
        with self._cond:
            while True:
                m = self._latest
                if m is not None and m.seq > after_seq:
                    return m
                now = time.monotonic()
                if passed is None and clock.now().nanoseconds >= end_ns:
                    passed = now
                # a state sent before the clock passed may still be on its way (another topic):
                # it gets SIM_TIME_GRACE wall seconds to arrive
                if (passed is not None and now - passed >= SIM_TIME_GRACE) or now >= wall_end:
                    return None
                self._cond.wait(SIM_TIME_POLL)

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    # ------------------------------------------------------------------ commands

    def ready(self) -> str | None:
        """None when the controller is there; waits up to :data:`DISCOVERY_WAIT` for it (a goal
        that arrives just after start-up may come before DDS discovery has matched it).
        Without ``robot_source``, several publishers of joint_states are named in a warning."""
        if not self.robot_source:
            topic = self.node.resolve_topic_name(JOINT_STATES_TOPIC)
            pubs = self.node.get_publishers_info_by_topic(topic)
            if len(pubs) > 1:
                who = ", ".join(sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in pubs))
                self.node.get_logger().warning(
                    f"{len(pubs)} publishers on {topic} ({who}): the executor takes every one as the robot; "
                    "set robot_source to the robot's driver"
                )
        deadline = time.monotonic() + DISCOVERY_WAIT
        while True:
            why = None
            if self._client is not None:
                if not self._client.server_is_ready():
                    why = f"no action server {self.node.resolve_topic_name(self.action_name)}"
            elif self.pub.get_subscription_count() == 0:
                why = f"no subscriber on {self.node.resolve_topic_name(self.topic)}"
            if why is None and self._grip_client is not None and not self._grip_client.server_is_ready():
                why = f"no action server {self.node.resolve_topic_name(self.gripper.action)} (robot.gripper_controller)"
            if why is None:
                return None
            if time.monotonic() > deadline:
                return f"{why} (waited {DISCOVERY_WAIT:g} s): is the controller running?"
            time.sleep(0.05)

    def _send_goal(self, msg: JointTrajectory, hold: bool) -> None:
        goal = self._fjt.Goal()
        goal.trajectory = msg
        # tolerances are left to the controller's own configuration (the executor tracks its own)
        with self._lock:
            self._goal = self._client.send_goal_async(goal)
            self._result = None
            self._held = hold

    def send(self, names, times, positions, velocities, accelerations, start_ns: int) -> None:
        # accelerations go with velocities only (the controller interpolates with both or with velocities)
        acc = accelerations if velocities is not None else None
        msg = trajectory_msg(names, positions, times, velocities, acc, start_ns=start_ns)
        if self._client is not None:
            self._send_goal(msg, hold=False)
        else:
            self.pub.publish(msg)

    def hold(self, names, positions) -> None:
        q = np.asarray(positions, dtype=np.float64)[None, :]
        msg = trajectory_msg(names, q, [0.0], np.zeros_like(q))
        if self._client is not None:
            self._send_goal(msg, hold=True)  # a new goal preempts the running one
        else:
            self.pub.publish(msg)

    def motion_failed(self) -> str | None:
        """Why the controller gave up the last motion's FollowJointTrajectory goal (rejected it, or
        ended it other than by success), else None (the topic interface has no verdict)."""
        with self._lock:
            fut, held = self._goal, self._held
            if fut is None or held or not fut.done():
                return None
            handle = fut.result()
            name = self.node.resolve_topic_name(self.action_name)
            if handle is None or not handle.accepted:
                return f"the controller rejected the FollowJointTrajectory goal ({name})"
            if self._result is None:
                self._result = handle.get_result_async()
            if not self._result.done():
                return None
            res = self._result.result()
        if res is None:
            return None
        status = _STATUS.get(res.status, f"status {res.status}")
        code = res.result.error_code
        if status == "succeeded" and code == 0:
            return None
        return f"the controller ({name}) {status} the motion: {RESULT_CODES.get(code, f'error_code {code}')}" + (
            f": {res.result.error_string}" if res.result.error_string else ""
        )

    # ------------------------------------------------------------------ gripper

    def grip(self, position: float, max_effort: float) -> None:
        goal = self._gc.Goal()
        goal.command.position = float(position)
        goal.command.max_effort = float(max_effort)
        with self._lock:
            self._grip_goal = self._grip_client.send_goal_async(goal)
            self._grip_result = None

    def grip_result(self) -> GripResult | None:
        with self._lock:
            fut = self._grip_goal
            if fut is None or not fut.done():
                return None
            handle = fut.result()
            if handle is None or not handle.accepted:
                return GripResult("rejected")
            if self._grip_result is None:
                self._grip_result = handle.get_result_async()
            if not self._grip_result.done():
                return None
            res = self._grip_result.result()
        if res is None:
            return None
        r = res.result
        return GripResult(
            _STATUS.get(res.status, "aborted"),
            float(r.position),
            float(r.effort),
            bool(r.stalled),
            bool(r.reached_goal),
        )

    def cancel_grip(self) -> None:
        with self._lock:
            fut = self._grip_goal
        if fut is not None and fut.done() and fut.result() is not None and fut.result().accepted:
            fut.result().cancel_goal_async()


def _topic_link(node, scene: SceneModel, controller: str, **options) -> RobotLinkNode:
    return RobotLinkNode(node, scene, controller, "topic", **options)


def _action_link(node, scene: SceneModel, controller: str, **options) -> RobotLinkNode:
    return RobotLinkNode(node, scene, controller, "action", **options)


register_link(
    "topic",
    _topic_link,
    host="node",
    summary="<controller>/joint_trajectory (trajectory_msgs/JointTrajectory), ros2_control's topic interface",
)
register_link(
    "action",
    _action_link,
    host="node",
    summary="<controller>/follow_joint_trajectory (control_msgs/action/FollowJointTrajectory; needs control_msgs)",
)
