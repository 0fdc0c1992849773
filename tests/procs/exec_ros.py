"""Helpers the executor/monitor system tests import: a recorder of the executor's topics
and an ExecutePlan action client, both a real rclpy node in the test process."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE)


def ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


@dataclass
class Recorded:
    joint_states: list[tuple[int, tuple[str, ...], tuple[float, ...]]] = field(default_factory=list)
    reparents: list[Reparent] = field(default_factory=list)
    actions: list[ActionEvent] = field(default_factory=list)
    checks: list[CheckReport] = field(default_factory=list)


class Ros:
    """One rclpy context and node in the test process, spun on a background thread."""

    def __init__(self, name: str = "tmkit_test"):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.rec = Recorded()
        self.lock = threading.Lock()
        n = self.node
        n.create_subscription(JointState, "/joint_states", self._js, QOS)
        n.create_subscription(Reparent, "/tmkit/reparent", lambda m: self._add(self.rec.reparents, m), QOS)
        n.create_subscription(ActionEvent, "/tmkit/action", lambda m: self._add(self.rec.actions, m), QOS)
        n.create_subscription(CheckReport, "/tmkit/check", lambda m: self._add(self.rec.checks, m), QOS)
        self.client = ActionClient(n, ExecutePlan, "/tmkit/execute_plan")
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _js(self, m: JointState) -> None:
        with self.lock:
            self.rec.joint_states.append((ns(m.header.stamp), tuple(m.name), tuple(m.position)))

    def _add(self, lst: list, m) -> None:
        with self.lock:
            lst.append(m)

    def clear(self) -> None:
        with self.lock:
            self.rec = Recorded()

    def wait_for(self, pred, timeout: float = 20.0, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred():
                return
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting for {what}")

    def wait_publishers(self, topic: str, n: int = 1, timeout: float = 20.0) -> None:
        self.wait_for(lambda: self.node.count_publishers(topic) >= n, timeout, f"{n} publishers on {topic}")

    def wait_subscribers(self, topic: str, n: int = 1, timeout: float = 20.0) -> None:
        self.wait_for(lambda: self.node.count_subscribers(topic) >= n, timeout, f"{n} subscribers on {topic}")

    def send_goal(self, goal: ExecutePlan.Goal, feedback: list | None = None, timeout: float = 20.0):
        """Send a goal; returns the goal handle (accepted or not)."""
        assert self.client.wait_for_server(timeout_sec=timeout), "no /tmkit/execute_plan server"
        fut = self.client.send_goal_async(goal, feedback_callback=(feedback.append if feedback is not None else None))
        self.wait_for(fut.done, timeout, "goal response")
        return fut.result()

    def result(self, handle, timeout: float = 60.0):
        fut = handle.get_result_async()
        self.wait_for(fut.done, timeout, "goal result")
        return fut.result()

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
