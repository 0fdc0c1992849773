"""An execution as a bag recorded it: joint states and op events, decoded without ROS.

An executor streams a plan as ``sensor_msgs/JointState`` messages and marks its ops
with ``tmkit_msgs/ActionEvent`` and ``tmkit_msgs/Reparent`` events.
:func:`read_execution` gives them back as :class:`JointSamples` and :class:`Event`
lists.  Message times are the header stamps (the executor stamps states and events
with one clock); when a bag has unstamped messages the receive times are used
instead (:attr:`Execution.used_stamps`).

An :class:`Execution` is the record as read; the run in time (the state at any
time, the scene states its reparents lead to) is
:meth:`Schedule.from_execution <tmkit_executor.stream.Schedule.from_execution>`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .definitions import MessageDefinitions
from .errors import BagError
from .info import publishers
from .reader import read_decoded

__all__ = [
    "ACTION_FAILED",
    "ACTION_FINISHED",
    "ACTION_STARTED",
    "Event",
    "Execution",
    "JointSamples",
    "read_execution",
    "single_sources",
    "stamp_ns",
]

#: ``tmkit_msgs/ActionEvent`` status values
ACTION_STARTED, ACTION_FINISHED, ACTION_FAILED = 0, 1, 2


@dataclass(frozen=True, slots=True)
class Event:
    """An execution event: ``kind`` is ``"action"`` (with ``status``) or ``"reparent"``."""

    time_ns: int
    kind: str
    op_index: int
    text: str = ""
    frame: str = ""
    new_parent: str = ""
    status: int = ACTION_STARTED


@dataclass
class JointSamples:
    """Recorded joint states: times (ns, shape (n,)), names, positions (n, len(names))."""

    times: np.ndarray
    names: tuple[str, ...]
    positions: np.ndarray

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=np.int64).reshape(-1)
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(len(self.times), len(self.names))


def stamp_ns(header: Any) -> int:
    """Nanoseconds of a decoded ``std_msgs/Header``'s stamp."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


@dataclass
class Execution:
    """What a bag holds about one execution, as read (in time: ``Schedule.from_execution``)."""

    events: list[Event] = field(default_factory=list)
    samples: JointSamples | None = None
    used_stamps: bool = True


def single_sources(path: str | os.PathLike[str], topics: list[str]) -> None:
    """Refuse (:class:`BagError`, naming them) a bag in which one of ``topics`` holds the
    messages of several publishers: two sources interleave, and no one execution can be read
    from their mix.  A bag that does not say who published (not recorded by tmkit) passes."""
    pubs = publishers(path)
    if pubs is None:
        return
    for topic in topics:
        senders = [p for p in pubs.get(topic, ()) if p.messages]
        if len(senders) > 1:
            kind = "--stream-source" if topic.endswith("/joint_states") else "--world-source"
            raise BagError(
                f"{path}: {topic} holds the messages of {len(senders)} publishers: "
                f"{', '.join(str(p) for p in senders)}; they interleave, so no one execution can be read "
                f"from it. Record again keeping one: tmkit record {kind} NODE"
            )


def read_execution(
    path: str | os.PathLike[str],
    *,
    joint_topic: str = "/joint_states",
    action_topic: str = "/tmkit/action",
    reparent_topic: str = "/tmkit/reparent",
    definitions: MessageDefinitions | None = None,
) -> Execution:
    """Decode the joint states and events of a bag (ROS-free, :func:`~.reader.read_decoded`); a bag
    whose topics hold several publishers' messages is refused (:func:`single_sources`)."""
    single_sources(path, [joint_topic, action_topic, reparent_topic])
    raw_events: list[tuple[int, int, Event]] = []
    stamps: list[int] = []
    recv: list[int] = []
    rows: list[np.ndarray] = []
    names: tuple[str, ...] | None = None
    index: dict[tuple[str, ...], list[int]] = {}
    for m, msg in read_decoded(path, [joint_topic, action_topic, reparent_topic], definitions):
        if m.topic == joint_topic:
            js = msg
            n = tuple(js.name)
            pos = np.asarray(js.position, dtype=np.float64)
            if len(pos) != len(n):
                continue  # a state without positions for every name cannot be used
            if names is None:
                names = n
            if n != names:
                cols = index.get(n)
                if cols is None:
                    if set(n) != set(names):
                        raise ValueError(f"{path}: joint states name different joints ({n} vs {names})")
                    cols = index[n] = [n.index(x) for x in names]
                pos = pos[cols]
            rows.append(pos)
            stamps.append(stamp_ns(js.header))
            recv.append(m.timestamp_ns)
        elif m.topic == action_topic:
            a = msg
            ev = Event(stamp_ns(a.header), "action", int(a.op_index), text=a.action, status=int(a.status))
            raw_events.append((ev.time_ns, m.timestamp_ns, ev))
        else:
            r = msg
            ev = Event(stamp_ns(r.header), "reparent", int(r.op_index), frame=r.frame, new_parent=r.new_parent)
            raw_events.append((ev.time_ns, m.timestamp_ns, ev))
    # header stamps unless a stream is entirely unstamped (a stream clock may start at 0)
    use_stamps = (not stamps or any(s > 0 for s in stamps)) and (not raw_events or any(e[0] > 0 for e in raw_events))
    events = [
        e if use_stamps else Event(r, e.kind, e.op_index, e.text, e.frame, e.new_parent, e.status)
        for _s, r, e in raw_events
    ]
    samples = None
    if names is not None:
        times = np.array(stamps if use_stamps else recv, dtype=np.int64)
        samples = JointSamples(times, names, np.vstack(rows))
    return Execution(events, samples, use_stamps)
