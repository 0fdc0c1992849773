"""Subscriptions that know who sent each message: the publisher's GID, and its node in the graph.

Any process on a DDS domain can publish on any topic.  A node that must act only
on one sender (the planner and the monitor follow only *their* executor's
``tmkit/world``; the monitor judges only that executor's stream) needs the
sender of every message.  The middleware has it (``rmw_message_info_t``'s
``publisher_gid``), but rclpy 7.1 (Jazzy) does not pass it on: its message info
has the timestamps and sequence numbers only.  :class:`SourcedReader` therefore
takes these subscriptions' messages itself, through rcl's
``rcl_take_serialized_message`` (which fills the whole message info), on a thread
of its own that waits on them with an rclpy wait set, and hands each message with
its sender to the node's callback *in the node's executor* (through a guard
condition), in publication order across all its subscriptions: each wake-up takes
everything the subscriptions hold and sorts it by the publishers' source timestamps,
so an event published between two states on another topic is handed over between
them however late the thread woke (a backlog is not taken topic by topic).

:class:`Senders` maps a GID to the node that owns it (``get_publishers_info_by_topic``
gives node name, namespace and endpoint GID).  The graph may learn of a new
publisher a moment after its first message arrives (discovery fills the graph after
the data path, later on a loaded machine): an unknown GID is looked up for
:data:`RESOLVE_WAIT` seconds, then its latest message is held and looked up again at
least every 0.5 s for up to :data:`PENDING_MAX` seconds (on the reader's thread, never
the executor's) before it is delivered as from an unknown sender.

What this tells is the node *name* a publisher announced: it keeps out other
processes, mistakes and casual forgery; a peer that announces the executor's own
name, or forges DDS traffic, needs SROS2 to keep out (see docs/security.md).
"""

from __future__ import annotations

import contextlib
import ctypes
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.type_support import check_is_valid_msg_type

__all__ = ["BATCH_MAX", "RESOLVE_WAIT", "Sender", "Senders", "SourcedReader", "expected_node", "gid_hex"]

#: Wait (s) for the graph to name a publisher whose message came first, before the message
#: is held (the reader goes on with other messages meanwhile).
RESOLVE_WAIT = 0.2
#: How long (s) the latest message of a publisher the graph does not name yet is held and
#: looked up again (at least every 0.5 s), before it is delivered as from an unknown sender.
#: Discovery fills the graph after the data path under load; holding the message instead of
#: dropping it means a world sent once (the executor sends one per change) is not lost.
PENDING_MAX = 60.0
#: What the graph says of an endpoint whose node it has not discovered yet.
_UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
_UNKNOWN_NAMESPACE = "_NODE_NAMESPACE_UNKNOWN_"
#: rmw's GID size in Jazzy (RMW_GID_STORAGE_SIZE).
_GID_SIZE = 16
_RCL_RET_OK = 0
_RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401
#: Most messages taken in one batch before they are queued (bounds the delay of the first).
BATCH_MAX = 10000


class _Allocator(ctypes.Structure):
    _fields_ = [
        ("allocate", ctypes.c_void_p),
        ("deallocate", ctypes.c_void_p),
        ("reallocate", ctypes.c_void_p),
        ("zero_allocate", ctypes.c_void_p),
        ("state", ctypes.c_void_p),
    ]


class _Uint8Array(ctypes.Structure):  # rcutils_uint8_array_t == rmw_serialized_message_t
    _fields_ = [
        ("buffer", ctypes.POINTER(ctypes.c_uint8)),
        ("buffer_length", ctypes.c_size_t),
        ("buffer_capacity", ctypes.c_size_t),
        ("allocator", _Allocator),
    ]


class _Gid(ctypes.Structure):  # rmw_gid_t
    _fields_ = [("implementation_identifier", ctypes.c_char_p), ("data", ctypes.c_uint8 * _GID_SIZE)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [
        ("source_timestamp", ctypes.c_int64),
        ("received_timestamp", ctypes.c_int64),
        ("publication_sequence_number", ctypes.c_uint64),
        ("reception_sequence_number", ctypes.c_uint64),
        ("publisher_gid", _Gid),
        ("from_intra_process", ctypes.c_bool),
    ]


_libs: tuple[Any, Any] | None = None
_libs_lock = threading.Lock()


def _load() -> tuple[Any, Any]:
    """librcl and librcutils, as rclpy already loaded them."""
    global _libs
    with _libs_lock:
        if _libs is None:
            rcl = ctypes.CDLL("librcl.so")
            rcu = ctypes.CDLL("librcutils.so")
            rcu.rcutils_get_default_allocator.restype = _Allocator
            rcu.rcutils_get_default_allocator.argtypes = []
            rcu.rcutils_uint8_array_init.restype = ctypes.c_int
            rcu.rcutils_uint8_array_init.argtypes = [
                ctypes.POINTER(_Uint8Array),
                ctypes.c_size_t,
                ctypes.POINTER(_Allocator),
            ]
            rcu.rcutils_uint8_array_fini.restype = ctypes.c_int
            rcu.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Uint8Array)]
            rcl.rcl_take_serialized_message.restype = ctypes.c_int
            rcl.rcl_take_serialized_message.argtypes = [
                ctypes.c_void_p,
                ctypes.POINTER(_Uint8Array),
                ctypes.POINTER(_MessageInfo),
                ctypes.c_void_p,
            ]
            _libs = (rcl, rcu)
        return _libs


def gid_hex(gid: bytes | list[int]) -> str:
    """A GID as the graph tools print it (dotted hex)."""
    return ".".join(f"{x:02x}" for x in bytes(gid))


def expected_node(node: Node, name: str) -> str:
    """The fully qualified node name a ``*_source`` parameter means: ``""`` is the executor of
    ``node``'s namespace (``<ns>/tmkit_executor``); a relative name is taken in ``node``'s namespace."""
    ns = node.get_namespace().rstrip("/")
    name = name.strip() or "tmkit_executor"
    return name.rstrip("/") if name.startswith("/") else f"{ns}/{name}"


@dataclass(frozen=True)
class Sender:
    """The publisher of one message: its GID and the node the graph says owns it ("" if unknown)."""

    gid: bytes
    node: str
    sequence: int

    @property
    def key(self) -> str:
        return self.gid.hex()

    def __str__(self) -> str:
        return self.node or f"an unknown publisher (GID {gid_hex(self.gid)})"


class Senders:
    """GID -> ``/ns/node`` of the publishers on a topic, from the graph (cached; thread-safe)."""

    def __init__(self, node: Node, topic: str):
        self.node = node
        self.topic = node.resolve_topic_name(topic)
        self._known: dict[bytes, str] = {}
        self._unknown: dict[bytes, float] = {}  # GID -> when it was last looked up in vain
        self._lock = threading.Lock()

    def _lookup(self) -> None:
        for info in self.node.get_publishers_info_by_topic(self.topic):
            if info.node_name == _UNKNOWN_NODE or info.node_namespace == _UNKNOWN_NAMESPACE:
                continue  # the endpoint is discovered, its node not yet: not a name to judge by
            gid = bytes(info.endpoint_gid)[:_GID_SIZE]
            ns = info.node_namespace.rstrip("/")
            self._known[gid] = f"{ns}/{info.node_name}"
        if len(self._known) > 1024:  # publishers come and go: keep those in the graph now
            live = {bytes(i.endpoint_gid)[:_GID_SIZE] for i in self.node.get_publishers_info_by_topic(self.topic)}
            self._known = {g: n for g, n in self._known.items() if g in live}

    def name(self, gid: bytes, wait: float = RESOLVE_WAIT, stop: threading.Event | None = None) -> str:
        """The node of publisher ``gid``; "" when the graph does not know it (after waiting once)."""
        with self._lock:
            if gid in self._known:
                return self._known[gid]
            first = gid not in self._unknown
            if not first and time.monotonic() - self._unknown[gid] < 0.5:
                return ""
        deadline = time.monotonic() + (wait if first else 0.0)
        while True:
            with self._lock:
                self._lookup()
                if gid in self._known:
                    self._unknown.pop(gid, None)
                    return self._known[gid]
            if time.monotonic() >= deadline or (stop is not None and stop.is_set()):
                break
            time.sleep(0.01)  # the graph is a cache filled by discovery: poll it briefly
        with self._lock:
            self._unknown[gid] = time.monotonic()
            if len(self._unknown) > 1024:
                self._unknown.pop(next(iter(self._unknown)))
        return ""


class _Sub:
    def __init__(self, node: Node, msg_type, topic: str, qos: QoSProfile, callback, latest_only: bool = False):
        check_is_valid_msg_type(msg_type)  # imports the type support
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile())
        self.msg_type = msg_type
        self.callback = callback
        self.latest_only = latest_only
        self.senders = Senders(node, topic)


class SourcedReader:
    """Subscriptions whose callbacks get ``(msg, sender)``; see the module docstring.

    ``subscribe`` before :meth:`start`; :meth:`close` before the node is destroyed.
    ``on_reader_thread``: call the callbacks on the reader's own thread (in the same order),
    not in the node's executor: for a high-rate stream whose callbacks are thread-safe and
    quick (the executor's wake-up per message costs more than the message itself).
    """

    def __init__(self, node: Node, callback_group=None, on_reader_thread: bool = False):
        self.node = node
        self._on_reader_thread = bool(on_reader_thread)
        self._subs: list[_Sub] = []
        self._queue: deque = deque()
        self._qlock = threading.Lock()
        self._drain_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake = _rclpy.GuardCondition(node.context.handle)
        self._deliver = node.create_guard_condition(self._drain, callback_group=callback_group)
        self.dropped_errors = 0
        # (subscription, GID) -> the latest message of a publisher the graph does not name yet
        self._pending: dict[tuple[int, bytes], tuple[_Sub, Any, bytes, int, float]] = {}
        # (subscription, GID) -> the newest undelivered message of a latest_only subscription
        self._newest: dict[tuple[int, bytes], tuple[Callable, Any, Sender]] = {}

    def subscribe(
        self,
        msg_type,
        topic: str,
        qos: QoSProfile,
        callback: Callable[[Any, Sender], None],
        latest_only: bool = False,
    ) -> None:
        """``latest_only``: of a publisher's messages not delivered yet, only the newest is (a
        robot's states: a node that falls behind takes the newest, not a backlog)."""
        if self._thread is not None:
            raise RuntimeError("subscribe before start()")
        self._subs.append(_Sub(self.node, msg_type, topic, qos, callback, latest_only))

    def start(self) -> SourcedReader:
        self._thread = threading.Thread(target=self._run, name="sourced-reader", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        with contextlib.suppress(Exception):  # the context is shut down already: the wait returns by itself
            self._wake.trigger_guard_condition()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for s in self._subs:
            s.handle.destroy_when_not_in_use()
        self._subs = []

    # ------------------------------------------------------------------ the reader's thread
    def _run(self) -> None:
        rcl, rcu = _load()
        buf = _Uint8Array()
        alloc = rcu.rcutils_get_default_allocator()
        if rcu.rcutils_uint8_array_init(ctypes.byref(buf), 4096, ctypes.byref(alloc)) != 0:
            raise MemoryError("cannot allocate the serialized-message buffer")
        ws = _rclpy.WaitSet(len(self._subs), 1, 0, 0, 0, 0, self.node.context.handle)
        try:
            while not self._stop.is_set():
                ws.clear_entities()
                for s in self._subs:
                    ws.add_subscription(s.handle)
                ws.add_guard_condition(self._wake)
                try:
                    ws.wait(500_000_000)  # 0.5 s: also notices a context shut down under it
                except Exception:
                    if self._stop.is_set() or not self.node.context.ok():
                        return
                    raise
                got = self._take_batch(rcl, buf)
                got |= self._retry_pending()
                if got:
                    if self._on_reader_thread:
                        self._drain()
                    else:
                        self._deliver.trigger()
        finally:
            rcu.rcutils_uint8_array_fini(ctypes.byref(buf))

    def _take_batch(self, rcl, buf: _Uint8Array) -> bool:
        """Take what every subscription holds, pass after pass until one finds nothing, and
        queue it in publication order (the publishers' source timestamps); True when any was queued.

        A message published before one taken here was delivered before it (one host, one
        receive path), so it is in its subscription when the empty pass runs: a reparent
        the executor sent between two states is queued between them, not after a backlog of
        states taken first (a monitor judging those states with the old attachment)."""
        batch: list[tuple[int, int, _Sub, Any, bytes, int]] = []
        while not self._stop.is_set() and len(batch) < BATCH_MAX:
            n = len(batch)
            for s in self._subs:
                self._take_all(rcl, s, buf, batch)
            if len(batch) == n:
                break
        batch.sort(key=lambda x: (x[0], x[1]))  # stable on arrival for equal timestamps
        got = False
        for _, _, s, msg, gid, seq in batch:
            name = s.senders.name(gid, stop=self._stop)
            with self._qlock:
                if not name:  # held until the graph names it (a newer message replaces it)
                    self._pending[(id(s), gid)] = (s, msg, gid, seq, time.monotonic())
                    continue
                self._pending.pop((id(s), gid), None)  # this newer message supersedes a held one
                if s.latest_only:
                    self._newest[(id(s), gid)] = (s.callback, msg, Sender(gid, name, seq))
                else:
                    self._queue.append((s.callback, msg, Sender(gid, name, seq)))
            got = True
        return got

    def _take_all(self, rcl, s: _Sub, buf: _Uint8Array, batch: list) -> None:
        """Append ``(source timestamp, arrival index, sub, msg, gid, sequence)`` of each message ``s`` holds."""
        while not self._stop.is_set() and len(batch) < BATCH_MAX:
            info = _MessageInfo()
            ret = rcl.rcl_take_serialized_message(s.handle.pointer, ctypes.byref(buf), ctypes.byref(info), None)
            if ret == _RCL_RET_SUBSCRIPTION_TAKE_FAILED:
                return
            if ret != _RCL_RET_OK:
                self.dropped_errors += 1
                return
            data = ctypes.string_at(buf.buffer, buf.buffer_length)
            try:
                msg = deserialize_message(data, s.msg_type)
            except Exception:
                self.dropped_errors += 1
                continue
            gid = bytes(info.publisher_gid.data)
            batch.append((int(info.source_timestamp), len(batch), s, msg, gid, int(info.publication_sequence_number)))

    def _retry_pending(self) -> bool:
        """Deliver held messages whose publisher the graph now names (or that waited
        :data:`PENDING_MAX`, as from an unknown sender); True when any was queued."""
        if not self._pending:
            return False
        got = False
        now = time.monotonic()
        for key, (s, msg, gid, seq, t0) in list(self._pending.items()):
            name = s.senders.name(gid, wait=0.0, stop=self._stop)
            if name or now - t0 > PENDING_MAX:
                with self._qlock:
                    if self._pending.get(key, (None,))[0] is not s or self._pending[key][1] is not msg:
                        continue
                    del self._pending[key]
                    self._queue.append((s.callback, msg, Sender(gid, name, seq)))
                got = True
        return got

    # ------------------------------------------------------------------ the node's executor
    def _drain(self) -> None:
        with self._drain_lock:  # in queue order, one batch at a time
            while True:
                with self._qlock:
                    if not self._queue:
                        if not self._newest:
                            return
                        self._queue.extend(self._newest.values())
                        self._newest.clear()
                    cb, msg, sender = self._queue.popleft()
                try:
                    cb(msg, sender)
                except Exception as e:  # a callback's bug must not stop delivery
                    self.node.get_logger().error(f"callback failed: {type(e).__name__}: {e}")
