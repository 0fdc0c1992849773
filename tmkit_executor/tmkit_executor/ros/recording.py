"""The parts of a recording below the recorder node
(:class:`tmkit_executor.ros.recorder_node.RecorderNode`): which topics a selection takes
(:func:`selects`), what is kept of each recorded topic and its publishers
(:class:`TopicRecord`, :class:`PublisherRecord`), and the loop that takes what the node
receives (:func:`spin`, :func:`drain`), shared by the node's process
(:func:`tmkit_executor.ros.recorder_node.run`) and the in-process
:class:`tmkit_executor.ros.recorder.Recorder`: batched wake-ups while recording, a drain of
what DDS already delivered at stop."""

from __future__ import annotations

import fnmatch
import threading
import time
from collections.abc import Sequence
from typing import Any, Protocol

from rclpy.executors import SingleThreadedExecutor

from tmkit_ros.sourced import RawSubscription, Senders, gid_hex

__all__ = [
    "BATCH_PERIOD",
    "SEQUENCE_UNSUPPORTED",
    "STOP_DRAIN",
    "PublisherRecord",
    "Recording",
    "TopicRecord",
    "drain",
    "selects",
    "spin",
]

#: seconds the spin loop rests between wake-ups (messages are batched meanwhile)
BATCH_PERIOD = 0.005

#: seconds the recorder goes on taking what DDS delivers after it is told to stop: enough for
#: what was in flight on loopback, short enough that a publisher still sending does not hold
#: the stop (the drain ends earlier once two rounds bring nothing)
STOP_DRAIN = 0.3


#: rmw's "this middleware gives no publication sequence numbers" (UINT64_MAX)
SEQUENCE_UNSUPPORTED = 2**64 - 1


def _is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/"))


def selects(patterns: Sequence[str], topic: str) -> bool:
    """True when ``topic`` is selected by ``patterns`` (names or fnmatch patterns)."""
    if topic in patterns:
        return True
    if _is_hidden(topic):
        return False
    return any(fnmatch.fnmatchcase(topic, p) for p in patterns)


class PublisherRecord:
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
        if 0 < seq < SEQUENCE_UNSUPPORTED:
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


class TopicRecord:
    """One recorded topic: its subscription, the rule of what is kept, its publishers."""

    def __init__(self, tid: int, sub: RawSubscription, senders: Senders, source: str, since_ns: int | None):
        self.tid = tid
        self.sub = sub
        self.senders = senders
        #: the node whose messages are kept ("*": every publisher's)
        self.source = source
        #: messages sent before this (ns, source timestamps) are past events, not recorded (None: all)
        self.since_ns = since_ns
        self.publishers: dict[bytes, PublisherRecord] = {}
        #: subscribed at start as the executor's writers offer, before any publisher appeared
        self.early = False
        #: nodes the graph showed publishing, by GID (also those whose messages never came)
        self.seen: dict[bytes, str] = {}
        self.before_start = 0

    def publisher(self, gid: bytes) -> PublisherRecord:
        p = self.publishers.get(gid)
        if p is None:
            p = self.publishers[gid] = PublisherRecord(gid)
        return p

    def summary(self) -> list[dict[str, Any]]:
        out = [p.to_dict() for p in self.publishers.values()]
        for gid, node in self.seen.items():
            if gid not in self.publishers:
                out.append({"node": node, "gid": gid_hex(gid), "messages": 0, "ignored": 0, "lost": 0})
        return out


class Recording(Protocol):
    """What the loop needs of a recorder node (:class:`~tmkit_executor.ros.recorder_node.RecorderNode`)."""

    #: messages received (queued) per topic id
    received: list[int]

    def wait_for_messages(self, timeout: float) -> None: ...

    def take_pending(self) -> int: ...


def drain(executor: SingleThreadedExecutor, node: Recording, limit: float = STOP_DRAIN) -> None:
    """Take what DDS already delivered: spin until no message arrived for two rounds, or ``limit`` s."""
    deadline = time.monotonic() + limit
    last, quiet = -1, 0
    while quiet < 2 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        node.take_pending()
        total = sum(node.received)
        quiet = quiet + 1 if total == last else 0
        last = total


def spin(
    executor: SingleThreadedExecutor, node: Recording, stop: threading.Event, deadline: float | None = None
) -> None:
    """Take what ``node`` receives until ``stop`` is set (or ``deadline``, monotonic), then :func:`drain`."""
    # Wake up at most every BATCH_PERIOD and take everything waiting: DDS buffers the
    # samples meanwhile (history depth queue_depth), and one wake-up per message would
    # cost far more CPU than the writing itself.
    while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
        node.wait_for_messages(0.05)  # the subscriptions are not the executor's: it runs the graph polls
        node.take_pending()
        executor.spin_once(timeout_sec=0.0)
        time.sleep(BATCH_PERIOD)
    drain(executor, node)
