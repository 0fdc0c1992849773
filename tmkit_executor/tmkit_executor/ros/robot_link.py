"""The executor's link to a robot in controller mode: ``joint_states`` in, a trajectory controller out.

:class:`RobotLinkNode` implements :class:`tmkit_executor.controller.RobotLink` on an
executor node:

* it subscribes ``joint_states`` (the robot's, taken as the truth); a state naming only
  some joints updates those, the others keep their last value; the first state must
  name every non-mimic joint of the scene; a position at most :data:`LIMIT_SLACK` beyond
  a joint limit (a finger pressing on its stop) is taken at the limit;
* it commands ``<controller>/joint_trajectory`` (``trajectory_msgs/JointTrajectory``,
  ros2_control's topic interface) or, where ``control_msgs`` is installed and
  ``controller_interface`` allows it, the ``<controller>/follow_joint_trajectory``
  action (``control_msgs/action/FollowJointTrajectory``).  ``control_msgs`` is optional:
  the PyPI set of ROS wheels does not have it, a full ROS 2 install does
  (``apt install ros-jazzy-control-msgs``).
"""

from __future__ import annotations

import importlib
import threading
import time
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tmkit_planner.scene import SceneModel
from tmkit_planner.scene.joints import nearest_turn
from tmkit_ros.interfaces import JOINT_STATES_TOPIC, ns_to_stamp, stamp_to_ns
from tmkit_ros.sourced import Sender, SourcedReader, expected_node

from ..controller import LIMIT_SLACK, Measured

__all__ = ["CONTROLLER_INTERFACES", "RobotLinkNode", "control_msgs_action"]

CONTROLLER_INTERFACES = ("auto", "topic", "action")
#: Seconds a goal waits for the controller to be discovered before it is refused.
DISCOVERY_WAIT = 2.0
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


def _duration(seconds: float) -> Duration:
    ns = int(round(max(seconds, 0.0) * 1e9))
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def trajectory_msg(names: Sequence[str], times, positions, velocities, accelerations, start_ns: int) -> JointTrajectory:
    """A ``JointTrajectory`` of plain arrays; ``start_ns`` 0 means "start on arrival"."""
    m = JointTrajectory()
    m.header.stamp = ns_to_stamp(int(start_ns)) if start_ns else m.header.stamp
    m.joint_names = list(names)
    pts = []
    for i, t in enumerate(np.asarray(times, dtype=np.float64).tolist()):
        p = JointTrajectoryPoint()
        p.positions = [float(x) for x in positions[i]]
        if velocities is not None:
            p.velocities = [float(x) for x in velocities[i]]
            if accelerations is not None:
                p.accelerations = [float(x) for x in accelerations[i]]
        p.time_from_start = _duration(t)
        pts.append(p)
    m.points = pts
    return m


class RobotLinkNode:
    """Topics (and optionally the action) of one controller, on ``node`` (see the module docstring)."""

    def __init__(
        self,
        node,
        scene: SceneModel,
        controller: str,
        interface: str = "auto",
        callback_group=None,
        robot_source: str = "",
    ):
        if interface not in CONTROLLER_INTERFACES:
            raise ValueError(
                f"parameter controller_interface: {interface!r} is not one of {', '.join(CONTROLLER_INTERFACES)}"
            )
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
        self._fjt = control_msgs_action() if interface in ("auto", "action") else None
        if interface == "action" and self._fjt is None:
            raise ValueError("parameter controller_interface: 'action' needs control_msgs, which is not installed")
        self._client = None
        self._goal = None
        if self._fjt is not None:
            from tmkit_ros.actions import ActionClient

            self._client = ActionClient(node, self._fjt, self.action_name, callback_group=callback_group)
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

    def describe(self) -> str:
        name = self.action_name if self._client is not None else self.topic
        return f"{self.interface} {self.node.resolve_topic_name(name)}"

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
        with self._cond:
            ok = self._cond.wait_for(lambda: self._latest is not None and self._latest.seq > after_seq, timeout)
            return self._latest if ok else None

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
            if self._client is not None:
                if self._client.server_is_ready():
                    return None
                why = f"no action server {self.node.resolve_topic_name(self.action_name)}"
            else:
                if self.pub.get_subscription_count() > 0:
                    return None
                why = f"no subscriber on {self.node.resolve_topic_name(self.topic)}"
            if time.monotonic() > deadline:
                return f"{why} (waited {DISCOVERY_WAIT:g} s): is the controller running?"
            time.sleep(0.05)

    def send(self, names, times, positions, velocities, accelerations, start_ns: int) -> None:
        msg = trajectory_msg(names, times, positions, velocities, accelerations, start_ns)
        if self._client is not None:
            goal = self._fjt.Goal()
            goal.trajectory = msg
            self._goal = self._client.send_goal_async(goal)
        else:
            self.pub.publish(msg)

    def hold(self, names, positions) -> None:
        q = np.asarray(positions, dtype=np.float64)[None, :]
        msg = trajectory_msg(names, [0.0], q, np.zeros_like(q), None, 0)
        if self._client is not None:
            if self._goal is not None and self._goal.done() and self._goal.result() is not None:
                self._goal.result().cancel_goal_async()
            goal = self._fjt.Goal()
            goal.trajectory = msg
            self._goal = self._client.send_goal_async(goal)
        else:
            self.pub.publish(msg)
