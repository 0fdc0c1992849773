"""The recorder: subscribe to topics as they appear and store them in a rosbag2 bag.

It replaces ``ros2 bag record`` where rosbag2 is not installed, and writes the same
kind of bag (:mod:`tmkit_executor.bag`): standard rosbag2 directories, MCAP by
default or sqlite3, with message definitions, type hashes and offered QoS profiles.

* Topics are selected by names or ``fnmatch`` patterns (default ``/joint_states``,
  ``/tmkit/*``, ``/tf``, ``/tf_static`` and ``/robot_description``: a bag that RViz and
  Foxglove draw); hidden topics (a name component starting with ``_``) only when named
  exactly.  The ROS graph is polled every ``discovery_period`` seconds, so topics that
  appear after recording started are picked up.
* A topic is subscribed once it has a publisher, with QoS adapted to the publishers
  (reliable unless one is best effort, transient local when all are, so a latched
  ``/tmkit/plan`` published before the recorder started is recorded too) and a deep
  history so that bursts do not overflow.
* Every message is taken with its publisher (:class:`tmkit_ros.sourced.RawSubscription`:
  the CDR bytes, the receive time and the publisher's GID, named by the graph); the bag's
  ``custom_data`` (``tmkit.publishers``) lists the publishers of each topic with their
  message counts, also those the graph showed whose messages never came (``tmkit bag info``
  prints them, ``tmkit bag2plan`` refuses a topic several nodes published on).  Nothing is
  filtered by default: a recording is a witness of what was on the wire.  ``world_source``
  and ``stream_source`` (node names, as the planner's and the monitor's parameters; ``*``
  = any publisher, the default) keep only that node's messages on ``tmkit/world``,
  ``tmkit/reparent``, ``tmkit/action`` and on ``joint_states``; the others are counted
  as ignored.
* No event is lost to discovery: the executor's event writers are transient local
  (``EVENT_WRITER_QOS``), and the recorder subscribes to ``tmkit/reparent`` and
  ``tmkit/action`` (when selected) at start, transient local, before any publisher: the
  writers of a run that starts later match a reader that exists, and one matched only
  after the first events went out still gets them.  (A volatile writer on these topics,
  not the executor's, is not matched, and the bag lists it as a publisher not recorded.)
  Of these event histories (not of a latched state such as ``tmkit/plan``), what was sent
  before the recorder started is not recorded (the publisher's source timestamp says when).
* The queue of CDR bytes and receive times goes to a dedicated writer thread, which writes
  and periodically flushes.

Run it as a node (``tmkit node recorder --ros-args -p output:=run1`` or
``ros2 run tmkit_executor recorder_node ...``), as ``tmkit record -o run1``, or
in-process with :class:`tmkit_executor.ros.recorder.Recorder` (``tmkit replay --record`` and the demo).
"""

from __future__ import annotations

import importlib
import json
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from tmkit_executor.bag import (
    PUBLISHERS_KEY,
    STORAGES,
    BagError,
    BagRecorder,
    MessageDefinitions,
    RecordingSummary,
    TopicSpec,
    make_qos,
    qos_summary,
)
from tmkit_ros.interfaces import EVENT_WRITER_QOS
from tmkit_ros.nodeutil import init_rclpy, node_main
from tmkit_ros.params import AT_START, Param, declare
from tmkit_ros.sourced import RawSubscription, Senders, expected_node, gid_hex

from .recording import PublisherRecord, TopicRecord, selects, spin

__all__ = ["DEFAULT_TOPICS", "RecorderConfig", "RecorderNode", "main", "run"]

#: what is recorded when no topics are given
DEFAULT_TOPICS: tuple[str, ...] = ("/joint_states", "/tmkit/*", "/tf", "/tf_static", "/robot_description")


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
    world_source: str = "*"
    stream_source: str = "*"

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
            Parameter("world_source", value=str(self.world_source)),
            Parameter("stream_source", value=str(self.stream_source)),
        ]


#: The recorder's parameters (all read at start); the defaults are :class:`RecorderConfig`'s.
PARAMETERS: tuple[Param, ...] = (
    Param("output", "", "Bag directory to create (must not exist unless overwrite).", AT_START),
    Param("topics", tuple(DEFAULT_TOPICS), "Topic names or fnmatch patterns to record.", AT_START),
    Param("storage", RecorderConfig.storage, "Storage plugin: mcap or sqlite3.", AT_START, constraints="mcap|sqlite3"),
    Param("discovery_period", RecorderConfig.discovery_period, "Seconds between polls of the ROS graph.", AT_START),
    Param("flush_period", RecorderConfig.flush_period, "Seconds between flushes to disk (crash safety).", AT_START),
    Param("overwrite", RecorderConfig.overwrite, "Replace an existing bag directory.", AT_START),
    Param(
        "queue_depth",
        RecorderConfig.queue_depth,
        "History depth of each best-effort subscription (reliable topics are read keeping all: "
        "what the recorder has not taken yet waits in DDS).",
        AT_START,
    ),
    Param(
        "world_source",
        RecorderConfig.world_source,
        "Node whose tmkit/world, tmkit/reparent and tmkit/action messages are recorded (fully qualified, "
        "or relative to this node's namespace; empty = tmkit_executor of the namespace); others' are "
        "counted as ignored. '*' (quoted: -p \"world_source:='*'\") = every publisher.",
        AT_START,
    ),
    Param(
        "stream_source",
        RecorderConfig.stream_source,
        "Node whose joint_states are recorded, as world_source; '*' = every publisher.",
        AT_START,
    ),
)

#: Topics (their last name components) whose messages come from ``world_source``, and from ``stream_source``.
WORLD_SOURCE_TOPICS = ("tmkit/world", "tmkit/reparent", "tmkit/action")
STREAM_SOURCE_TOPICS = ("joint_states",)
#: Event topics: of a transient-local writer's history on them, only what was sent after the
#: recorder started is recorded (the events of this recording, not of earlier runs).
EVENT_TOPICS = ("tmkit/reparent", "tmkit/action")
#: Messages held per publisher the graph does not name yet, when a source is to be kept.
HELD_MAX = 10000


#: The event topics subscribed at start (relative names and types), before any publisher appears.
EVENT_TYPES = (("tmkit/reparent", "tmkit_msgs/msg/Reparent"), ("tmkit/action", "tmkit_msgs/msg/ActionEvent"))


def _stored_qos(q: QoSProfile) -> Any:
    """A QoS profile as the bag stores it."""
    return make_qos(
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


def _ends_with(topic: str, names: Sequence[str]) -> bool:
    """True when ``topic`` is one of ``names`` in the root namespace or in any other."""
    return any(topic == f"/{n}" or topic.endswith(f"/{n}") for n in names)


def _message_class(msgtype: str) -> type:
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(Node):
    """The recorder node: parameters, graph polling and sourced raw subscriptions; no bag code.

    Parameters (read only): ``output`` (bag directory, required), ``topics`` (names or
    patterns), ``storage`` (``mcap`` or ``sqlite3``), ``discovery_period`` (s),
    ``flush_period`` (s), ``overwrite`` (bool), ``queue_depth`` (subscription history),
    ``world_source`` and ``stream_source`` (whose messages to keep; ``*`` every publisher's).
    """

    def __init__(self, *, node_name: str = "tmkit_recorder", **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        #: messages sent before this (wall clock, ns) are not part of the recording
        self.start_ns = time.time_ns()
        p = declare(self, PARAMETERS)
        self.config = RecorderConfig(
            output=p.output,
            topics=p.topics or DEFAULT_TOPICS,
            storage=p.storage,
            discovery_period=p.discovery_period,
            flush_period=p.flush_period,
            overwrite=p.overwrite,
            queue_depth=p.queue_depth,
            world_source=p.world_source,
            stream_source=p.stream_source,
        )
        c = self.config
        if not c.output:
            raise BagError("parameter 'output' (the bag directory) is required")
        if c.storage not in STORAGES:
            raise BagError(f"parameter 'storage' must be one of {', '.join(STORAGES)}, got {c.storage!r}")
        if not c.discovery_period > 0 or not c.flush_period > 0 or c.queue_depth < 1:
            raise BagError("discovery_period and flush_period must be positive and queue_depth at least 1")
        self.world_source = "*" if c.world_source.strip() == "*" else expected_node(self, c.world_source)
        stream = c.stream_source.strip()
        self.stream_source = "*" if stream == "*" else expected_node(self, stream) if stream else self.world_source
        self.definitions = MessageDefinitions()
        self.bag = BagRecorder(
            c.output, c.storage, overwrite=c.overwrite, flush_period=c.flush_period, definitions=self.definitions
        )
        #: messages received (queued) per topic id
        self.received: list[int] = []
        self._topic_names: list[str] = []
        self._topics: dict[str, TopicRecord] = {}
        self._skipped: set[str] = set()
        self._published_summary = ""
        self._closed = False
        kept = (
            ""
            if self.world_source == self.stream_source == "*"
            else (f"; keeping the messages of {self.world_source} (world and events) and {self.stream_source} (states)")
        )
        self.get_logger().info(f"recording {', '.join(c.topics)} to {c.output} ({c.storage}){kept}")
        self._timer = self.create_timer(c.discovery_period, self.poll_graph)
        self._subscribe_events()
        self.poll_graph()

    # -- discovery
    @property
    def subscribed_topics(self) -> list[str]:
        """Topics subscribed so far, in order."""
        return list(self._topic_names)

    def source_of(self, topic: str) -> str:
        """The node whose messages on ``topic`` are kept (``*``: every publisher's)."""
        if _ends_with(topic, STREAM_SOURCE_TOPICS):
            return self.stream_source
        if _ends_with(topic, WORLD_SOURCE_TOPICS):
            return self.world_source
        return "*"

    def poll_graph(self) -> None:
        """Subscribe to every selected topic that has publishers and is not yet recorded; name
        the publishers of recorded topics and keep the bag's list of them up to date."""
        if self._closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._topics or topic in self._skipped or not selects(self.config.topics, topic):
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
        for name, t in self._topics.items():
            if t.early:
                self._adapt(t, name)
            t.seen.update(t.senders.publishers())
            for p in t.publishers.values():
                if not p.node:
                    p.node = t.senders.lookup(p.gid)
                    if p.node and p.held:
                        self._release(t, p)
        self._write_publishers()

    def _write_publishers(self) -> None:
        text = json.dumps({name: t.summary() for name, t in self._topics.items()}, sort_keys=True)
        if text != self._published_summary:
            self._published_summary = text
            self.bag.set_custom(PUBLISHERS_KEY, text)

    def _reader_qos(self, reliable: bool, latched: bool) -> QoSProfile:
        """The QoS of a recording subscription.

        Reliable: keep all. A reader whose history is full does not acknowledge what it could not
        store, so a reliable publisher sends it again later: when the recorder is starved of CPU
        (a busy machine) the samples wait in DDS, kept by a publisher that keeps all, instead of
        being pushed out of a keep-last history by newer ones before the recorder takes them.
        Best effort: keep the last ``queue_depth``.
        """
        return QoSProfile(
            history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST,
            depth=self.config.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def _subscribe(self, topic: str, msgtype: str, pubs: Sequence[Any]) -> None:
        offered = tuple(_stored_qos(pub.qos_profile) for pub in pubs)
        reliable = all(pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE for pub in pubs)
        latched = all(pub.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for pub in pubs)
        qos = self._reader_qos(reliable, latched)
        type_hash = str(pubs[0].topic_type_hash) if getattr(pubs[0], "topic_type_hash", None) else ""
        if not type_hash.startswith("RIHS01_"):
            type_hash = ""
        # a latched state (tmkit/plan, tmkit/world) is recorded whenever it was sent; of an event
        # history, only what was sent after the recorder started (discovery does not tell a
        # writer's depth, so the topic's name says which it is)
        self._add(topic, msgtype, qos, offered, type_hash, latched and _ends_with(topic, EVENT_TOPICS))

    def _subscribe_events(self) -> None:
        """Subscribe at once to the executor's event topics selected (before any publisher: the
        writers of a run that starts later match a reader that exists, and their history reaches it)."""
        for name, msgtype in EVENT_TYPES:
            topic = self.resolve_topic_name(name)
            if topic not in self._topics and selects(self.config.topics, topic):
                qos = self._reader_qos(reliable=True, latched=True)
                self._add(topic, msgtype, qos, (_stored_qos(EVENT_WRITER_QOS),), "", True)
                self._topics[topic].early = True

    def _adapt(self, t: TopicRecord, name: str) -> None:
        """An early event subscription (transient local, reliable) meets a publisher it cannot
        match (volatile or best effort: not the executor's): subscribe as that one allows, as a
        topic subscribed on its appearance would be (its events are not kept for late joiners)."""
        pubs = self.get_publishers_info_by_topic(name)
        ok = all(
            p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
            and p.qos_profile.reliability == ReliabilityPolicy.RELIABLE
            for p in pubs
        )
        if ok:
            return
        self._take(t)
        t.sub.destroy()
        reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
        qos = self._reader_qos(reliable, latched=False)
        t.sub = RawSubscription(self, t.sub.msg_type, name, qos)
        t.early = False
        self.get_logger().info(f"recording {name} as its publishers offer ({qos_summary((_stored_qos(qos),))})")

    def _add(
        self, topic: str, msgtype: str, qos: QoSProfile, offered: tuple[Any, ...], type_hash: str, history: bool
    ) -> None:
        cls = _message_class(msgtype)
        self.definitions.definition(msgtype)  # fail here, not in the writer, if unknown
        sub = RawSubscription(self, cls, topic, qos)
        tid = self.bag.add_topic(TopicSpec(topic, msgtype, offered, type_hash))
        self.received.append(0)
        self._topic_names.append(topic)
        source = self.source_of(topic)
        self._topics[topic] = TopicRecord(tid, sub, Senders(self, topic), source, self.start_ns if history else None)
        kept = "" if source == "*" else f", only {source}'s"
        self.get_logger().info(f"recording {topic} [{msgtype}] ({qos_summary(offered)}{kept})")

    def wait_for_messages(self, timeout: float) -> None:
        """Wait until a subscription holds a message, at most ``timeout`` s."""
        RawSubscription.wait_any([t.sub for t in self._topics.values()], timeout)

    def take_pending(self) -> int:
        """Take every message waiting in the subscriptions, with its publisher; returns the number queued."""
        return sum(self._take(t) for t in list(self._topics.values()))

    def _take(self, t: TopicRecord) -> int:
        put = self.bag.put_item
        received = self.received
        now = time.time_ns
        taken = 0
        for m in t.sub.take():
            if t.since_ns is not None and m.source_ns < t.since_ns:
                t.before_start += 1
                continue
            p = t.publisher(m.gid)
            p.sequence(m.sequence)
            if t.source != "*":
                if not p.node:
                    p.node = t.senders.lookup(m.gid)
                if not p.node:  # kept until the graph names it
                    p.held.append(m)
                    if len(p.held) > HELD_MAX:
                        p.held.pop(0)
                        p.ignored += 1
                    continue
                if p.node != t.source:
                    p.ignored += 1
                    continue
            put((t.tid, m.received_ns or now(), m.data))
            p.messages += 1
            received[t.tid] += 1
            taken += 1
        return taken

    def _release(self, t: TopicRecord, p: PublisherRecord) -> None:
        """The messages held until the graph named ``p``: recorded if it is the source, else ignored."""
        held, p.held = p.held, []
        if p.node != t.source:
            p.ignored += len(held)
            return
        for m in held:
            self.bag.put_item((t.tid, m.received_ns or time.time_ns(), m.data))
            p.messages += 1
            self.received[t.tid] += 1

    # -- shutdown
    def finish(self) -> RecordingSummary:
        """Stop subscribing, write what is queued, finish the bag, log per-topic counts and publishers."""
        self._closed = True
        self._timer.cancel()
        self.take_pending()
        for t in self._topics.values():
            for p in t.publishers.values():
                if not p.node:
                    p.node = t.senders.lookup(p.gid)
                if p.held:
                    if p.node:
                        self._release(t, p)
                    else:
                        p.ignored += len(p.held)
                        p.held = []
        self._write_publishers()
        for t in self._topics.values():
            t.sub.destroy()
        summary = self.bag.close()
        for line in summary.lines():
            self.get_logger().info(line)
        for name, t in self._topics.items():
            pubs = [p for p in t.publishers.values() if p.messages]
            if len(pubs) > 1:
                self.get_logger().warning(
                    f"{name}: messages of {len(pubs)} publishers: "
                    + ", ".join(f"{p.node or 'unknown (GID ' + gid_hex(p.gid) + ')'} ({p.messages})" for p in pubs)
                )
            if t.before_start:
                self.get_logger().info(
                    f"{name}: {t.before_start} messages sent before the recorder started not recorded"
                )
            for p in t.publishers.values():
                if p.lost:
                    self.get_logger().warning(
                        f"{name}: {p.lost} messages of {p.node or 'GID ' + gid_hex(p.gid)} never reached the recorder "
                        "(gaps in its sequence numbers: its history overwrote them before they were delivered, "
                        "or they were sent best effort)"
                    )
            ignored = sum(p.ignored for p in t.publishers.values())
            if ignored:
                self.get_logger().info(f"{name}: {ignored} messages of publishers other than {t.source} not recorded")
        for tid, topic in enumerate(self._topic_names):
            if summary.counts.get(topic, 0) != self.received[tid]:
                self.get_logger().error(
                    f"{topic}: received {self.received[tid]} but wrote {summary.counts.get(topic, 0)}"
                )
        return summary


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
    init_rclpy(list(args) if args is not None else None)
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
            spin(executor, node, stop, None if duration is None else time.monotonic() + duration)
            summary = node.finish()
        except BagError as e:
            (echo or (lambda m: print(m, file=sys.stderr)))(f"tmkit recorder: error: {e}")
            return 1
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            executor.shutdown(timeout_sec=0.2)
        return 0 if summary.total == sum(node.received) else 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def main(args: list[str] | None = None) -> int:
    """Entry point: ``tmkit_recorder --ros-args -p output:=DIR [-p topics:=[...]] ...``."""
    return node_main("tmkit_recorder", lambda: run(args=args if args is not None else sys.argv))


if __name__ == "__main__":
    raise SystemExit(main())
