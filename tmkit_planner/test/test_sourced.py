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


class _GateLock:
    """A lock whose first acquire by the reader's thread signals ``entered`` and waits for ``gate``."""

    def __init__(self):
        self._lock = threading.Lock()
        self.entered = threading.Event()
        self.gate = threading.Event()
        self._armed = True

    def __enter__(self):
        if self._armed and threading.current_thread().name == "sourced-reader":
            self._armed = False
            self.entered.set()
            assert self.gate.wait(30), "the test never opened the gate"
        self._lock.acquire()
        return self

    def __exit__(self, *exc):
        self._lock.release()


def test_a_backlog_on_two_topics_is_handed_over_in_publication_order():
    """The reader's thread is held after its first message while states and events go on
    being published on two topics: the backlog comes out interleaved as it was published,
    not all states first (a monitor would judge later states before the reparent between them)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    reader_node = rclpy.create_node("tmkit_test_reader", namespace="/r8", context=ctx)
    probe_node = rclpy.create_node("tmkit_test_probe", namespace="/r8", context=ctx)
    exe = rclpy.create_node("tmkit_executor", namespace="/r8", context=ctx)
    got: list[str] = []
    probed: list[str] = []
    reader = SourcedReader(reader_node)
    gate = _GateLock()
    reader._qlock = gate  # the one seam to hold the reader's thread mid-batch
    qos = QoSProfile(depth=100)
    reader.subscribe(String, "states", qos, lambda m, s: got.append(m.data))
    reader.subscribe(String, "events", qos, lambda m, s: got.append(m.data))
    for topic in ("states", "events"):
        probe_node.create_subscription(String, topic, lambda m: probed.append(m.data), qos)
    states = exe.create_publisher(String, "/r8/states", qos)
    events = exe.create_publisher(String, "/r8/events", qos)
    probe_spin = SingleThreadedExecutor(context=ctx)
    probe_spin.add_node(probe_node)
    spin = SingleThreadedExecutor(context=ctx)
    spin.add_node(reader_node)
    reader.start()
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (
            states.get_subscription_count() >= 2 and events.get_subscription_count() >= 2
        ):
            probe_spin.spin_once(timeout_sec=0.05)
        states.publish(String(data="s0"))
        assert gate.entered.wait(30), "the reader never took the first state"
        sent = ["s0"]
        for k in range(1, 9):
            pub, text = (events, f"e{k}") if k % 3 == 0 else (states, f"s{k}")
            pub.publish(String(data=text))
            sent.append(text)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(probed) < len(sent):
            probe_spin.spin_once(timeout_sec=0.05)
        assert sorted(probed) == sorted(sent), "the probe in the same process did not get every message"
        gate.gate.set()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(got) < len(sent):
            spin.spin_once(timeout_sec=0.05)
        assert got == sent
    finally:
        gate.gate.set()
        reader.close()
        for n in (reader_node, probe_node, exe):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_a_raw_subscription_takes_cdr_bytes_with_their_publishers():
    from tmkit_ros.sourced import RawSubscription, Senders

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    reader_node = rclpy.create_node("tmkit_test_raw_reader", context=ctx)
    exe = rclpy.create_node("tmkit_executor", context=ctx)
    forger = rclpy.create_node("tmkit_test_forger", context=ctx)
    sub = RawSubscription(reader_node, String, "/raw_t", QoSProfile(depth=100))
    senders = Senders(reader_node, "/raw_t")
    try:
        a = exe.create_publisher(String, "/raw_t", 100)
        b = forger.create_publisher(String, "/raw_t", 100)
        got: dict[str, str] = {}
        deadline = time.monotonic() + 30
        k = 0
        while time.monotonic() < deadline and len(got) < 2:
            a.publish(String(data=f"a{k}"))
            b.publish(String(data=f"b{k}"))
            k += 1
            sub.wait(0.05)
            for t in sub.take():
                assert t.source_ns > 0 and t.received_ns > 0
                name = senders.lookup(t.gid)
                if name:
                    got[sub.decode(t).data[:1]] = name
        assert got == {"a": "/tmkit_executor", "b": "/tmkit_test_forger"}
        assert set(senders.publishers().values()) == {"/tmkit_executor", "/tmkit_test_forger"}
    finally:
        sub.destroy()
        for n in (reader_node, exe, forger):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
