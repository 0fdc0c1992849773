"""The live view's ROS side: a node that feeds a :class:`~.model.ViewModel` from the topics.

Subscriptions use relative names, so ``--namespace /r1`` (``__ns``) follows
``/r1/joint_states``, ``/r1/tmkit/...``:

* ``joint_states`` (sensor_msgs/JointState): best effort, keep last 1, on a
  helper node that no executor spins: once per drawn frame :meth:`ViewNode.pump`
  takes the newest sample (raw bytes) and decodes only that one, so a 1 kHz
  stream wakes the view 30 times a second instead of 1000, and costs the
  publisher nothing extra (no acknowledgements from a best-effort reader);
* ``tmkit/reparent``, ``tmkit/action``, ``tmkit/check``: reliable, depth 1000;
* ``tmkit/plan`` (TaskMotionPlan): reliable, transient local (the latest plan).

The plan's timing comes from :func:`tmkit_executor.stream.build_schedule` with
the scene and the rate of the stream it is executed at, exactly as the
executor builds it.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .model import ViewError, ViewModel

__all__ = ["JointStateStats", "ViewNode"]

JOINT_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
PLAN_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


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
        from sensor_msgs.msg import JointState

        from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent, TaskMotionPlan

        self.model = model
        self.rate = rate
        self.stats = JointStateStats()
        self._pump_lock = threading.Lock()
        self._JointState = JointState
        # a node of its own that no executor spins: pump() takes the newest sample itself
        self._js_node = Node(
            f"{node_name}_joint_states", context=kwargs.get("context"), namespace=kwargs.get("namespace")
        )
        self.js_sub = self._js_node.create_subscription(
            JointState, "joint_states", lambda _m: None, JOINT_STATE_QOS, raw=True
        )
        self.create_subscription(Reparent, "tmkit/reparent", self._on_reparent, EVENT_QOS)
        self.create_subscription(ActionEvent, "tmkit/action", self._on_action, EVENT_QOS)
        self.create_subscription(CheckReport, "tmkit/check", self._on_check, EVENT_QOS)
        self.create_subscription(TaskMotionPlan, "tmkit/plan", self._on_plan, PLAN_QOS)
        self._ActionEvent = ActionEvent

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
            from rclpy.serialization import deserialize_message

            self.stats.received += 1
            msg = deserialize_message(data, self._JointState)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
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
        p = msg.pose
        pose = (
            p.position.x,
            p.position.y,
            p.position.z,
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
            p.orientation.w,
        )
        self.pump()  # the reparent happens at the state streamed just before it
        try:
            self.model.reparent(msg.frame, msg.new_parent, pose)
        except ViewError as e:
            self.model.note(f"tmkit/reparent: {e}")

    def _on_action(self, msg) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        started = msg.status == self._ActionEvent.STARTED
        self.model.set_action(int(msg.op_index), msg.action, started=started, stamp_ns=stamp if stamp > 0 else None)
        if msg.status == self._ActionEvent.FAILED:
            self.model.note(f"action failed: {msg.action}: {msg.message}")

    def _on_check(self, msg) -> None:
        if msg.op_index == -1 and (msg.ok or not msg.violations) and self.model.snapshot().violations:
            return  # a monitor's running summary names nothing new: the reported violation stays shown
        self.model.set_check(bool(msg.ok), list(msg.violations))

    def _on_plan(self, msg) -> None:
        from ..ros.executor_node import PlanRequest
        from ..stream import ScheduleError, build_schedule

        try:
            req = PlanRequest.from_msg(msg)
            sched = build_schedule(self.model.scene, req.plan, rate=self.rate)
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
