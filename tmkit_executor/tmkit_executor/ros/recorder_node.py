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
in-process with :class:`Recorder` (``tmkit replay --record`` and the demo).
"""

from __future__ import annotations

import fnmatch
import importlib
import json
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

__all__ = ["DEFAULT_TOPICS", "Recorder", "RecorderConfig", "RecorderNode", "main", "run"]

#: seconds the spin loop rests between wake-ups (messages are batched meanwhile)
BATCH_PERIOD = 0.005

#: seconds the recorder goes on taking what DDS delivers after it is told to stop: enough for
#: what was in flight on loopback, short enough that a publisher still sending does not hold
#: the stop (the drain ends earlier once two rounds bring nothing)
STOP_DRAIN = 0.3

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


#: rmw's "this middleware gives no publication sequence numbers" (UINT64_MAX)
_SEQUENCE_UNSUPPORTED = 2**64 - 1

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


class _Publisher:
    """What the recorder knows of one publisher on one topic."""

    __slots__ = ("gid", "held", "ignored", "last_sequence", "lost", "messages", "node")

    def __init__(self, gid: bytes):
        self.gid = gid
        self.node = ""
        self.messages = 0
        self.ignored = 0
        #: messages this publisher sent that never reached the recorder: gaps in its sequence
        #: numbers after the first one taken (the publisher's history overwrote them, or a
        #: best-effort sample was dropped)
        self.lost = 0
        self.last_sequence = 0
        self.held: list[Any] = []  # taken before the graph named it (only when a source is kept)

    def sequence(self, seq: int) -> None:
        """Count the messages between the last one taken and this one (``seq``) as lost."""
        if 0 < seq < _SEQUENCE_UNSUPPORTED:
            if self.last_sequence and seq > self.last_sequence + 1:
                self.lost += seq - self.last_sequence - 1
            self.last_sequence = max(self.last_sequence, seq)

    def to_dict(self) -> dict[str, Any]:
        return {
            "node": self.node,
            "gid": gid_hex(self.gid),
            "messages": self.messages,
            "ignored": self.ignored,
            "lost": self.lost,
        }


class _Topic:
    """One recorded topic: its subscription, the rule of what is kept, its publishers."""

    def __init__(self, tid: int, sub: RawSubscription, senders: Senders, source: str, since_ns: int | None):
        self.tid = tid
        self.sub = sub
        self.senders = senders
        #: the node whose messages are kept ("*": every publisher's)
        self.source = source
        #: messages sent before this (ns, source timestamps) are past events, not recorded (None: all)
        self.since_ns = since_ns
        self.publishers: dict[bytes, _Publisher] = {}
        #: subscribed at start as the executor's writers offer, before any publisher appeared
        self.early = False
        #: nodes the graph showed publishing, by GID (also those whose messages never came)
        self.seen: dict[bytes, str] = {}
        self.before_start = 0

    def publisher(self, gid: bytes) -> _Publisher:
        p = self.publishers.get(gid)
        if p is None:
            p = self.publishers[gid] = _Publisher(gid)
        return p

    def summary(self) -> list[dict[str, Any]]:
        out = [p.to_dict() for p in self.publishers.values()]
        for gid, node in self.seen.items():
            if gid not in self.publishers:
                out.append({"node": node, "gid": gid_hex(gid), "messages": 0, "ignored": 0, "lost": 0})
        return out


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
        self._topics: dict[str, _Topic] = {}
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

    def _adapt(self, t: _Topic, name: str) -> None:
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
        self._topics[topic] = _Topic(tid, sub, Senders(self, topic), source, self.start_ns if history else None)
        kept = "" if source == "*" else f", only {source}'s"
        self.get_logger().info(f"recording {topic} [{msgtype}] ({qos_summary(offered)}{kept})")

    def wait_for_messages(self, timeout: float) -> None:
        """Wait until a subscription holds a message, at most ``timeout`` s."""
        RawSubscription.wait_any([t.sub for t in self._topics.values()], timeout)

    def take_pending(self) -> int:
        """Take every message waiting in the subscriptions, with its publisher; returns the number queued."""
        return sum(self._take(t) for t in list(self._topics.values()))

    def _take(self, t: _Topic) -> int:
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

    def _release(self, t: _Topic, p: _Publisher) -> None:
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


def _drain(executor: SingleThreadedExecutor, node: RecorderNode, limit: float = STOP_DRAIN) -> None:
    """Take what DDS already delivered: spin until no message arrived for two rounds, or ``limit`` s."""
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
        node.wait_for_messages(0.05)  # the subscriptions are not the executor's: it runs the graph polls
        node.take_pending()
        executor.spin_once(timeout_sec=0.0)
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
            self._executor.shutdown(timeout_sec=0.2)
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
            _spin(executor, node, stop, None if duration is None else time.monotonic() + duration)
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
