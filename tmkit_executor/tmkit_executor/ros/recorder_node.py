"""The recorder: subscribe to topics as they appear and store them in a rosbag2 bag.

It replaces ``ros2 bag record`` where rosbag2 is not installed, and writes the same
kind of bag (:mod:`tmkit_executor.bag`): standard rosbag2 directories, MCAP by
default or sqlite3, with message definitions, type hashes and offered QoS profiles.

* Topics are selected by names or ``fnmatch`` patterns (default ``/joint_states`` and
  ``/tmkit/*``); hidden topics (a name component starting with ``_``) only when named
  exactly.  The ROS graph is polled every ``discovery_period`` seconds, so topics that
  appear after recording started are picked up.
* A topic is subscribed once it has a publisher, with QoS adapted to the publishers
  (reliable unless one is best effort, transient local when all are, so a latched
  ``/tmkit/plan`` published before the recorder started is recorded too) and a deep
  history so that bursts do not overflow.
* Subscriptions are ``raw=True``: the callback only queues the CDR bytes and the
  receive time; a dedicated writer thread writes and periodically flushes.

Run it as a node (``tmkit node recorder --ros-args -p output:=run1`` or
``ros2 run tmkit_executor recorder_node ...``), as ``tmkit record -o run1``, or
in-process with :class:`Recorder` (``tmkit replay --record`` and the demo).
"""

from __future__ import annotations

import fnmatch
import importlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from tmkit_executor.bag import (
    STORAGES,
    BagError,
    BagRecorder,
    MessageDefinitions,
    RecordingSummary,
    TopicSpec,
    make_qos,
    qos_summary,
)
from tmkit_ros.params import AT_START, Param, declare

__all__ = ["DEFAULT_TOPICS", "Recorder", "RecorderConfig", "RecorderNode", "main", "run"]

#: seconds the spin loop rests between wake-ups (messages are batched meanwhile)
BATCH_PERIOD = 0.005

#: what is recorded when no topics are given
DEFAULT_TOPICS: tuple[str, ...] = ("/joint_states", "/tmkit/*")


@dataclass
class RecorderConfig:
    """Settings of a recording (the node's parameters)."""

    output: str
    topics: Sequence[str] = DEFAULT_TOPICS
    storage: str = "mcap"
    discovery_period: float = 0.1
    flush_period: float = 0.5
    overwrite: bool = False
    queue_depth: int = 1000

    def overrides(self) -> list[Parameter]:
        """The node parameters that give this configuration."""
        return [
            Parameter("output", value=str(self.output)),
            Parameter("topics", value=[str(t) for t in (self.topics or DEFAULT_TOPICS)]),
            Parameter("storage", value=self.storage),
            Parameter("discovery_period", value=float(self.discovery_period)),
            Parameter("flush_period", value=float(self.flush_period)),
            Parameter("overwrite", value=bool(self.overwrite)),
            Parameter("queue_depth", value=int(self.queue_depth)),
        ]


#: The recorder's parameters (all read at start); the defaults are :class:`RecorderConfig`'s.
PARAMETERS: tuple[Param, ...] = (
    Param("output", "", "Bag directory to create (must not exist unless overwrite).", AT_START),
    Param("topics", tuple(DEFAULT_TOPICS), "Topic names or fnmatch patterns to record.", AT_START),
    Param("storage", RecorderConfig.storage, "Storage plugin: mcap or sqlite3.", AT_START, constraints="mcap|sqlite3"),
    Param("discovery_period", RecorderConfig.discovery_period, "Seconds between polls of the ROS graph.", AT_START),
    Param("flush_period", RecorderConfig.flush_period, "Seconds between flushes to disk (crash safety).", AT_START),
    Param("overwrite", RecorderConfig.overwrite, "Replace an existing bag directory.", AT_START),
    Param("queue_depth", RecorderConfig.queue_depth, "History depth of each subscription.", AT_START),
)


def _is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/"))


def selects(patterns: Sequence[str], topic: str) -> bool:
    """True when ``topic`` is selected by ``patterns`` (names or fnmatch patterns)."""
    if topic in patterns:
        return True
    if _is_hidden(topic):
        return False
    return any(fnmatch.fnmatchcase(topic, p) for p in patterns)


def _message_class(msgtype: str) -> type:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(Node):
    """The recorder node: parameters, graph polling and raw subscriptions; no bag code.

    Parameters (read only): ``output`` (bag directory, required), ``topics`` (names or
    patterns), ``storage`` (``mcap`` or ``sqlite3``), ``discovery_period`` (s),
    ``flush_period`` (s), ``overwrite`` (bool), ``queue_depth`` (subscription history).
    """

    def __init__(self, *, node_name: str = "tmkit_recorder", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        p = declare(self, PARAMETERS)
        self.config = RecorderConfig(
            output=p.output,
            topics=p.topics or DEFAULT_TOPICS,
            storage=p.storage,
            discovery_period=p.discovery_period,
            flush_period=p.flush_period,
            overwrite=p.overwrite,
            queue_depth=p.queue_depth,
        )
        c = self.config
        if not c.output:
            raise BagError("parameter 'output' (the bag directory) is required")
        if c.storage not in STORAGES:
            raise BagError(f"parameter 'storage' must be one of {', '.join(STORAGES)}, got {c.storage!r}")
        if not c.discovery_period > 0 or not c.flush_period > 0 or c.queue_depth < 1:
            raise BagError("discovery_period and flush_period must be positive and queue_depth at least 1")
        self.definitions = MessageDefinitions()
        self.bag = BagRecorder(
            c.output, c.storage, overwrite=c.overwrite, flush_period=c.flush_period, definitions=self.definitions
        )
        #: messages received (queued) per topic id
        self.received: list[int] = []
        self._topic_names: list[str] = []
        self._subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._takers: list[tuple[int, Any]] = []
        self._closed = False
        self.get_logger().info(f"recording {', '.join(c.topics)} to {c.output} ({c.storage})")
        self._timer = self.create_timer(c.discovery_period, self.poll_graph)
        self.poll_graph()

    # -- discovery
    @property
    def subscribed_topics(self) -> list[str]:
        """Topics subscribed so far, in order."""
        return list(self._topic_names)

    def poll_graph(self) -> None:
        """Subscribe to every selected topic that has publishers and is not yet recorded."""
        if self._closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not selects(self.config.topics, topic):
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue  # only subscribers so far: wait for a publisher (and its QoS)
            if len(types) > 1:
                self.get_logger().warning(f"{topic} has several types {types}; recording {types[0]}")
            try:
                self._subscribe(topic, types[0], pubs)
            except (BagError, ImportError, AttributeError, ValueError) as e:
                self._skipped.add(topic)
                self.get_logger().error(f"not recording {topic} ({types[0]}): {e}")

    def _subscribe(self, topic: str, msgtype: str, pubs: Sequence[Any]) -> None:
        cls = _message_class(msgtype)
        offered = tuple(
            make_qos(
                history=int(q.history),
                depth=int(q.depth),
                reliability=int(q.reliability),
                durability=int(q.durability),
                deadline_ns=q.deadline.nanoseconds,
                lifespan_ns=q.lifespan.nanoseconds,
                liveliness=int(q.liveliness),
                liveliness_lease_duration_ns=q.liveliness_lease_duration.nanoseconds,
                avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions,
            )
            for q in (pub.qos_profile for pub in pubs)
        )
        reliable = all(pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE for pub in pubs)
        latched = all(pub.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for pub in pubs)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.config.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        type_hash = str(pubs[0].topic_type_hash) if getattr(pubs[0], "topic_type_hash", None) else ""
        if not type_hash.startswith("RIHS01_"):
            type_hash = ""
        self.definitions.definition(msgtype)  # fail here, not in the writer, if unknown
        tid = self.bag.add_topic(TopicSpec(topic, msgtype, offered, type_hash))
        self.received.append(0)
        self._topic_names.append(topic)
        put = self.bag.put_item
        received = self.received
        now = time.time_ns

        def on_message(data: bytes, info: dict[str, Any]) -> None:
            put((tid, info.get("received_timestamp") or now(), data))
            received[tid] += 1

        sub = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self._subs[topic] = sub
        self._takers.append((tid, sub))
        self.get_logger().info(f"recording {topic} [{msgtype}] ({qos_summary(offered)})")

    def take_pending(self) -> int:
        """Take every message already waiting in the subscriptions, without the executor.

        The executor takes one message per subscription per wake-up; at 1 kHz that
        wake-up dominates the recorder's CPU.  After each wake-up the spin loop calls
        this to empty the subscriptions' queues in one go.  Returns the number taken.
        """
        put = self.bag.put_item
        received = self.received
        now = time.time_ns
        taken = 0
        for tid, sub in self._takers:
            handle = sub.handle
            with handle:
                while True:
                    got = handle.take_message(sub.msg_type, True)
                    if got is None:
                        break
                    put((tid, got[1].get("received_timestamp") or now(), got[0]))
                    received[tid] += 1
                    taken += 1
        return taken

    # -- shutdown
    def finish(self) -> RecordingSummary:
        """Stop subscribing, write what is queued, finish the bag, log per-topic counts."""
        self._closed = True
        self._timer.cancel()
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        summary = self.bag.close()
        for line in summary.lines():
            self.get_logger().info(line)
        for tid, topic in enumerate(self._topic_names):
            if summary.counts.get(topic, 0) != self.received[tid]:
                self.get_logger().error(
                    f"{topic}: received {self.received[tid]} but wrote {summary.counts.get(topic, 0)}"
                )
        return summary


def _drain(executor: SingleThreadedExecutor, node: RecorderNode, limit: float = 1.0) -> None:
    """Take what DDS already delivered: spin until no message arrived for two rounds."""
    deadline = time.monotonic() + limit
    last, quiet = -1, 0
    while quiet < 2 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        node.take_pending()
        total = sum(node.received)
        quiet = quiet + 1 if total == last else 0
        last = total


def _spin(
    executor: SingleThreadedExecutor, node: RecorderNode, stop: threading.Event, deadline: float | None = None
) -> None:
    # Wake up at most every BATCH_PERIOD and take everything waiting: DDS buffers the
    # samples meanwhile (history depth queue_depth), and one wake-up per message would
    # cost far more CPU than the writing itself.
    while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
        executor.spin_once(timeout_sec=0.05)
        node.take_pending()
        time.sleep(BATCH_PERIOD)
    _drain(executor, node)


class Recorder:
    """Record topics from inside another program (``tmkit replay --record``, the demo).

    It runs its own ROS context, node and executor in a background thread, so the
    caller needs no ROS setup and may use rclpy itself::

        with Recorder("run1", topics=["/joint_states", "/tmkit/*"]) as rec:
            rec.wait_for_topics(["/joint_states"], timeout=5)
            ...  # execute
        print(rec.summary.counts)
    """

    def __init__(
        self,
        output: str | Path,
        topics: Sequence[str] = DEFAULT_TOPICS,
        storage: str = "mcap",
        *,
        overwrite: bool = False,
        discovery_period: float = 0.1,
        flush_period: float = 0.5,
        queue_depth: int = 1000,
        domain_id: int | None = None,
    ) -> None:
        self.config = RecorderConfig(
            str(output),
            tuple(topics) or DEFAULT_TOPICS,
            storage,
            discovery_period,
            flush_period,
            overwrite,
            queue_depth,
        )
        self.domain_id = domain_id
        self.summary: RecordingSummary | None = None
        self._context: Context | None = None
        self._node: RecorderNode | None = None
        self._executor: SingleThreadedExecutor | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def start(self) -> Recorder:
        """Open the bag and start recording; raises :class:`BagError` (e.g. output exists)."""
        if self._thread is not None:
            raise RuntimeError("recorder already started")
        ctx = Context()
        rclpy.init(context=ctx, domain_id=self.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        try:
            self._node = RecorderNode(context=ctx, parameter_overrides=self.config.overrides())
        except BaseException:
            ctx.try_shutdown()
            raise
        self._context = ctx
        self._executor = SingleThreadedExecutor(context=ctx)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(
            target=_spin, args=(self._executor, self._node, self._stop), name="tmkit-recorder", daemon=True
        )
        self._thread.start()
        return self

    @property
    def path(self) -> Path:
        return Path(self.config.output)

    @property
    def subscribed_topics(self) -> list[str]:
        return self._node.subscribed_topics if self._node else []

    def wait_for_topics(self, topics: Sequence[str], timeout: float = 10.0) -> bool:
        """Wait until all ``topics`` are subscribed; False on timeout."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if set(topics) <= set(self.subscribed_topics):
                return True
            time.sleep(0.02)
        return False

    def counts(self) -> dict[str, int]:
        """Messages received so far, per topic."""
        node = self._node
        if node is None:
            return dict(self.summary.counts) if self.summary else {}
        return dict(zip(node.subscribed_topics, node.received, strict=True))

    def stop(self) -> RecordingSummary:
        """Stop recording and finish the bag; returns what was written."""
        if self.summary is not None:
            return self.summary
        if self._thread is None or self._node is None:
            raise RuntimeError("recorder not started")
        self._stop.set()
        self._thread.join()
        try:
            self.summary = self._node.finish()
        finally:
            assert self._executor is not None and self._context is not None
            self._executor.shutdown(timeout_sec=1.0)
            self._node.destroy_node()
            self._context.try_shutdown()
            self._node = None
        return self.summary

    def __enter__(self) -> Recorder:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()


def run(
    config: RecorderConfig | None = None,
    *,
    args: Sequence[str] | None = None,
    duration: float | None = None,
    echo: Callable[[str], None] | None = None,
    ready: Callable[[RecorderNode], None] | None = None,
) -> int:
    """Record in this process until SIGINT/SIGTERM (or ``duration`` seconds).

    With ``config`` the parameters come from it, otherwise from ``args``
    (``--ros-args -p output:=DIR ...``).  Per-topic counts are logged at the end;
    ``echo`` prints configuration errors (default: stderr).  Exit status: 0, 1 when a
    received message could not be written, 2 for a bad configuration (e.g. the output
    exists).  ``ready(node)`` is called once the bag is open and the node polls the
    ROS graph (topics appearing from then on are subscribed within ``discovery_period``).
    """
    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    node: RecorderNode | None = None
    try:
        try:
            kw = {"parameter_overrides": config.overrides()} if config is not None else {}
            node = RecorderNode(**kw)
        except BagError as e:
            (echo or (lambda m: print(m, file=sys.stderr)))(f"tmkit recorder: error: {e}")
            return 2
        previous = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: stop.set())
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if ready is not None:
            ready(node)
        try:
            _spin(executor, node, stop, None if duration is None else time.monotonic() + duration)
            summary = node.finish()
        except BagError as e:
            (echo or (lambda m: print(m, file=sys.stderr)))(f"tmkit recorder: error: {e}")
            return 1
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            executor.shutdown(timeout_sec=1.0)
        return 0 if summary.total == sum(node.received) else 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def main(args: list[str] | None = None) -> int:
    """Entry point: ``tmkit_recorder --ros-args -p output:=DIR [-p topics:=[...]] ...``."""
    return run(args=args if args is not None else sys.argv)


if __name__ == "__main__":
    raise SystemExit(main())
