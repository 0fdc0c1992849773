"""The publisher of every message (tmkit_ros.sourced), over real DDS in one process:
an executor-named node and a forger publish on one topic; each message arrives with its
sender's node, in the subscribing node's executor."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from std_msgs.msg import String

from tmkit_ros.sourced import SourcedReader, expected_node

pytestmark = pytest.mark.system


def test_each_message_comes_with_its_publishers_node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    reader_node = rclpy.create_node("tmkit_test_reader", namespace="/r7", context=ctx)
    exe = rclpy.create_node("tmkit_executor", namespace="/r7", context=ctx)
    forger = rclpy.create_node("tmkit_test_forger", context=ctx)
    got: list[tuple[str, str, str]] = []
    spin = SingleThreadedExecutor(context=ctx)
    spin.add_node(reader_node)
    reader = SourcedReader(reader_node)
    reader.subscribe(
        String, "t", QoSProfile(depth=100), lambda m, s: got.append((m.data, s.node, threading.current_thread().name))
    )
    reader.start()
    try:
        assert expected_node(reader_node, "") == "/r7/tmkit_executor"
        assert expected_node(reader_node, "other") == "/r7/other"
        assert expected_node(reader_node, "/x/y") == "/x/y"
        a = exe.create_publisher(String, "/r7/t", 100)
        b = forger.create_publisher(String, "/r7/t", 100)
        deadline = time.monotonic() + 30
        k = 0
        while time.monotonic() < deadline and not ({"a", "b"} <= {d[:1] for d, _, _ in got}):
            a.publish(String(data=f"a{k}"))
            b.publish(String(data=f"b{k}"))
            k += 1
            spin.spin_once(timeout_sec=0.05)
        senders = {d[:1]: n for d, n, _ in got}
        assert senders == {"a": "/r7/tmkit_executor", "b": "/tmkit_test_forger"}
        # delivered in the node's executor (this thread), in each publisher's order
        assert {t for _, _, t in got} == {threading.current_thread().name}
        a_seq = [int(d[1:]) for d, _, _ in got if d[0] == "a"]
        assert a_seq == sorted(a_seq)
    finally:
        reader.close()
        for n in (reader_node, exe, forger):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
