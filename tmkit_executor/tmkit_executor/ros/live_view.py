"""The live view's ROS side: a node that feeds a :class:`~tmkit_executor.view.model.ViewModel` from the topics.

Subscriptions use relative names, so ``--namespace /r1`` (``__ns``) follows
``/r1/joint_states``, ``/r1/tmkit/...``:

* ``joint_states`` (sensor_msgs/JointState): best effort, keep last 1, on a
  helper node that no executor spins: once per drawn frame :meth:`ViewNode.pump`
  takes the newest sample (raw bytes) and decodes only that one, so a 1 kHz
  stream wakes the view 30 times a second instead of 1000, and costs the
  publisher nothing extra (no acknowledgements from a best-effort reader);
* ``tmkit/reparent``, ``tmkit/action``, ``tmkit/check``: ``EVENT_QOS`` (reliable, depth 1000);
* ``tmkit/plan`` (TaskMotionPlan): ``PLAN_QOS`` (reliable, transient local: the latest plan).

Names, QoS profiles and stamp conversion come from :mod:`tmkit_ros.interfaces`.

The plan's timing comes from :func:`tmkit_executor.stream.build_schedule` with
the scene and the rate of the stream it is executed at, exactly as the
executor builds it.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent, TaskMotionPlan
from tmkit_ros.interfaces import (
    ACTION_TOPIC,
    CHECK_TOPIC,
    EVENT_QOS,
    JOINT_STATES_TOPIC,
    PLAN_QOS,
    PLAN_TOPIC,
    REPARENT_TOPIC,
    stamp_to_ns,
)
from tmkit_ros.planmsg import msg_to_plan
from tmkit_ros.worldmsg import pose7

from ..stream.build import build_schedule
from ..stream.schedule import ScheduleError
from ..view.model import ViewError, ViewModel

__all__ = ["VIEW_JOINT_STATE_QOS", "JointStateStats", "ViewNode"]

#: Differs from ``JOINT_STATE_QOS`` on purpose: the view only ever draws the newest state, so
#: best effort, keep last 1 (no acknowledgements cost the publisher, older samples are replaced).
VIEW_JOINT_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


@dataclass
class JointStateStats:
    """Counters of the joint-state subscription (read by the page's status line and benchmarks).

    ``received``: samples taken (the newest one at each frame; older ones are
    replaced in the keep-last-1 history, by design); ``latency_ms``: this node's
    clock minus the header stamp of the newest drawn state (the last one, the
    mean and the maximum).
    """

    received: int = 0
    decoded: int = 0
    latency_ms: float = float("nan")
    latency_sum_ms: float = 0.0
    latency_max_ms: float = 0.0
    latency_n: int = 0

    @property
    def latency_mean_ms(self) -> float:
        return self.latency_sum_ms / self.latency_n if self.latency_n else float("nan")


class ViewNode(Node):
    """Subscribes to the system's topics and updates ``model``; :meth:`pump` decodes the newest state."""

    def __init__(self, model: ViewModel, rate: float = 250.0, node_name: str = "tmkit_view", **kwargs):
        super().__init__(node_name, **kwargs)
        self.model = model
        self.rate = rate
        self.stats = JointStateStats()
        self._pump_lock = threading.Lock()
        # a node of its own that no executor spins: pump() takes the newest sample itself
        self._js_node = Node(
            f"{node_name}_joint_states", context=kwargs.get("context"), namespace=kwargs.get("namespace")
        )
        self.js_sub = self._js_node.create_subscription(
            JointState, JOINT_STATES_TOPIC, lambda _m: None, VIEW_JOINT_STATE_QOS, raw=True
        )
        self.create_subscription(Reparent, REPARENT_TOPIC, self._on_reparent, EVENT_QOS)
        self.create_subscription(ActionEvent, ACTION_TOPIC, self._on_action, EVENT_QOS)
        self.create_subscription(CheckReport, CHECK_TOPIC, self._on_check, EVENT_QOS)
        self.create_subscription(TaskMotionPlan, PLAN_TOPIC, self._on_plan, PLAN_QOS)

    # ------------------------------------------------------------------ callbacks

    def pump(self) -> bool:
        """Take the newest joint state (if one came since the last call) into the model; True when there was one."""
        with self._pump_lock:
            data = None
            sub = self.js_sub
            with sub.handle:
                while True:
                    info = sub.handle.take_message(sub.msg_type, True)
                    if info is None:
                        break
                    data = info[0]
            if data is None:
                return False
            self.stats.received += 1
            msg = deserialize_message(data, JointState)
            stamp = stamp_to_ns(msg.header.stamp)
            try:
                self.model.set_joint_positions(msg.name, msg.position, stamp_ns=stamp if stamp > 0 else None)
            except ViewError as e:
                self.model.note(f"joint_states: {e}")
                return False
            self.stats.decoded += 1
            if stamp > 0:
                s = self.stats
                s.latency_ms = (self.get_clock().now().nanoseconds - stamp) * 1e-6
                s.latency_sum_ms += s.latency_ms
                s.latency_max_ms = max(s.latency_max_ms, s.latency_ms)
                s.latency_n += 1
            return True

    def _on_reparent(self, msg) -> None:
        pose = pose7(msg.pose)
        self.pump()  # the reparent happens at the state streamed just before it
        try:
            self.model.reparent(msg.frame, msg.new_parent, pose)
        except ViewError as e:
            self.model.note(f"tmkit/reparent: {e}")

    def _on_action(self, msg) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        started = msg.status == ActionEvent.STARTED
        self.model.set_action(int(msg.op_index), msg.action, started=started, stamp_ns=stamp if stamp > 0 else None)
        if msg.status == ActionEvent.FAILED:
            self.model.note(f"action failed: {msg.action}: {msg.message}")

    def _on_check(self, msg) -> None:
        if msg.op_index == -1 and (msg.ok or not msg.violations) and self.model.snapshot().violations:
            return  # a monitor's running summary names nothing new: the reported violation stays shown
        self.model.set_check(bool(msg.ok), list(msg.violations))

    def _on_plan(self, msg) -> None:
        try:
            sched = build_schedule(self.model.scene, msg_to_plan(msg), rate=self.rate)
        except (ScheduleError, ValueError) as e:
            self.model.note(f"tmkit/plan: cannot draw the plan: {e}")
            return
        self.model.set_schedule(sched)

    def status_line(self) -> str:
        s = self.stats
        lat = "-" if s.latency_ms != s.latency_ms else f"{s.latency_ms:.1f} ms"
        return f"`{self.js_sub.topic_name}`: {s.received} received, newest state {lat} old when drawn"

    def destroy_node(self) -> None:
        self._js_node.destroy_node()
        super().destroy_node()
