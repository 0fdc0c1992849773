"""What the executor and the monitor produce, as messages on their nodes' publishers.

:class:`ExecutorOutput` (states, events, reports, worlds) and :class:`MonitorOutput`
(reports) implement the ROS-free output protocols of :mod:`tmkit_executor.execution`
and :mod:`tmkit_executor.monitoring`; log lines go to the node's logger.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from sensor_msgs.msg import JointState

from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent
from tmkit_planner.scene.world import WorldState
from tmkit_ros.interfaces import check_report, ns_to_stamp
from tmkit_ros.planmsg import f64_array
from tmkit_ros.worldmsg import world_to_msg

from ..report import Report
from ..stream import EventKind, StreamEvent

if TYPE_CHECKING:
    from rclpy.node import Node

    from tmkit_planner.scene import SceneModel

__all__ = ["ExecutorPublishers", "ExecutorTopics", "MonitorPublishers", "MonitorTopics", "log", "report_msg"]


class MonitorPublishers(Protocol):
    """What :class:`MonitorTopics` needs of its node."""

    check_pub: Any

    def get_logger(self) -> Any: ...


class ExecutorPublishers(MonitorPublishers, Protocol):
    """What :class:`ExecutorTopics` needs of its node."""

    scene: SceneModel
    frame_id: str
    context: Any
    joint_state_pub: Any
    reparent_pub: Any
    action_pub: Any
    world_pub: Any
    tf: Any  # tmkit_ros.tf.TfPublisher, or None

    def get_clock(self) -> Any: ...


def log(node: Node | MonitorPublishers, level: str, text: str) -> None:
    """``text`` in ``node``'s log at ``level`` (info, warning or error)."""
    logger = node.get_logger()  # one call site per severity (rclpy wants that)
    if level == "info":
        logger.info(text)
    elif level == "warning":
        logger.warning(text)
    else:
        logger.error(text)


def report_msg(r: Report, frame_id: str = "world") -> CheckReport:
    """The ``tmkit_msgs/CheckReport`` of a report (with a monitor's counts when it has them)."""
    msg = check_report(
        r.ok,
        r.violations,
        stamp_ns=r.stamp_ns,
        frame_id=frame_id,
        op_index=r.op_index,
        waypoint_index=r.waypoint_index,
        time=r.time,
        min_distance=r.min_distance,
        states_checked=r.states_checked,
    )
    m = r.monitor
    if m is not None:
        msg.states_received = int(m["received"])
        msg.states_skipped = int(m["skipped"])
        msg.states_unchecked = int(m["unchecked"])
        msg.states_left = int(m["left"])
        msg.states_lost = int(m["lost"])
        msg.uncertified_steps = int(m["uncertified_steps"])
        msg.violation_count = int(m["violations"])
        msg.max_lag = float(m["max_lag_s"])
        msg.final = bool(m.get("final", False))
    return msg


class ExecutorTopics:
    """An executor's output published on the node's topics."""

    def __init__(self, node: ExecutorPublishers):
        self.node = node
        self.msg = JointState()  # one message for every streamed state (the scene's joint order)
        self.msg.name = list(node.scene.joint_names)

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def joint_state(self, q: np.ndarray, qd: np.ndarray, stamp_ns: int) -> None:
        m = self.msg
        m.header.stamp = ns_to_stamp(stamp_ns)
        m.position = f64_array(q)
        m.velocity = f64_array(qd)
        self.node.joint_state_pub.publish(m)
        if self.node.tf is not None:
            self.node.tf.publish(q, stamp_ns)

    def reparent(self, ev: StreamEvent, stamp_ns: int) -> None:
        r = Reparent()
        r.header.stamp = ns_to_stamp(stamp_ns)
        r.header.frame_id = ev.new_parent
        r.op_index = ev.op_index
        r.frame = ev.frame
        r.new_parent = ev.new_parent
        assert ev.pose is not None
        x, y, z, qx, qy, qz, qw = ev.pose
        r.pose.position.x, r.pose.position.y, r.pose.position.z = x, y, z
        r.pose.orientation.x, r.pose.orientation.y, r.pose.orientation.z, r.pose.orientation.w = qx, qy, qz, qw
        self.node.reparent_pub.publish(r)

    def action(self, ev: StreamEvent, stamp_ns: int, failed: str | None = None) -> None:
        a = ActionEvent()
        a.header.stamp = ns_to_stamp(stamp_ns)
        a.op_index = ev.op_index
        a.action = ev.action
        if failed is not None:
            a.status, a.message = ActionEvent.FAILED, failed
        else:
            a.status = ActionEvent.STARTED if ev.kind is EventKind.ACTION_STARTED else ActionEvent.FINISHED
        self.node.action_pub.publish(a)

    def report(self, report: Report) -> None:
        self.node.check_pub.publish(report_msg(report, self.node.frame_id))

    def world(self, world: WorldState) -> None:
        if self.node.tf is not None:
            self.node.tf.set_state(world.scene_state(self.node.scene))  # frames on /tf from now on
        if self.node.context.ok():
            self.node.world_pub.publish(world_to_msg(world))

    def log(self, level: str, text: str) -> None:
        if level == "error" and not self.node.context.ok():
            return  # during shutdown
        log(self.node, level, text)


class MonitorTopics:
    """A monitor's reports on tmkit/check."""

    def __init__(self, node: MonitorPublishers):
        self.node = node

    def report(self, report: Report) -> None:
        self.node.check_pub.publish(report_msg(report))

    def log(self, level: str, text: str) -> None:
        log(self.node, level, text)
