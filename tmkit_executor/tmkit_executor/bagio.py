"""ROS-free rosbag2 writing, reading, inspection and recovery (MCAP or sqlite3).

Everything here works on plain bytes: messages are stored exactly as they came off the
wire (CDR, as an ``rclpy`` subscription with ``raw=True`` hands them over), so nothing
is re-serialized.  Bags are standard rosbag2 directories (``metadata.yaml`` plus one
``.mcap`` or ``.db3`` file, format version 9 as in ROS 2 Jazzy) written with
:mod:`rosbags`, and carry for every topic

* the complete message definition in rosbag2's ``ros2msg`` encoding: the ``.msg`` text of
  the type, then every type it depends on, each behind a line of 80 ``=`` and a
  ``MSG: pkg/msg/Type`` line (found through the ament index, so ``tmkit_msgs`` and the
  standard interfaces are covered alike);
* the type description hash (``RIHS01_...``), read from the ``.json`` type description
  that rosidl installs next to each ``.msg`` (computed by :mod:`rosbags` otherwise);
* the QoS profiles offered by the publishers at the time the topic was subscribed.

Crash safety (see ``tmkit_executor/docs/recording.md``): :class:`BagWriter` writes a
provisional ``metadata.yaml`` as soon as the bag is opened and whenever a topic is
added, and :meth:`BagWriter.flush` (called periodically by :class:`BagRecorder`) closes
the current MCAP chunk and writes it, followed by a footer without summary, over the
previous footer in one ``pwrite`` (so the file on disk is always a complete MCAP file),
or commits the sqlite3 transaction.  A recorder killed with SIGKILL therefore leaves a
bag that opens as it is and loses at most the last flush period; :func:`recover_bag`
adds the index and summary (and repairs a file cut inside a write).
"""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import sqlite3
import struct
import threading
import time
import zlib
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from io import BytesIO, StringIO
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

__all__ = [
    "BAG_VERSION",
    "STORAGES",
    "BagError",
    "BagInfo",
    "BagRecorder",
    "BagWriter",
    "MessageDefinitions",
    "RecordedMessage",
    "RecordingSummary",
    "RecoveryReport",
    "TopicInfo",
    "TopicSpec",
    "bag_info",
    "is_incomplete",
    "make_qos",
    "qos_summary",
    "read_messages",
    "recover_bag",
]

#: rosbag2 metadata version written (ROS 2 Jazzy's).
BAG_VERSION = 9
#: storage identifier -> rosbags plugin
STORAGES: dict[str, StoragePlugin] = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
_SUFFIX = {"mcap": ".mcap", "sqlite3": ".db3"}

#: custom_data key present in the provisional metadata.yaml of a bag still being written
INCOMPLETE_KEY = "tmkit.recording"
INCOMPLETE_VALUE = "incomplete: the recorder has not finished this bag (run `tmkit bag recover`)"

_DELIM = "=" * 80
_PRIMITIVES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    ]
)


class BagError(RuntimeError):
    """A bag cannot be written, read or recovered; the message says why."""


# --------------------------------------------------------------------------- message definitions


def _split_type(msgtype: str) -> tuple[str, str]:
    parts = msgtype.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f"not a message type name: {msgtype!r} (expected pkg/msg/Type)")


def _canonical(msgtype: str) -> str:
    pkg, name = _split_type(msgtype)
    return f"{pkg}/msg/{name}"


def _dependencies(pkg: str, text: str) -> list[str]:
    """Message types used by the fields of a ``.msg`` text, in order of first use.

    Constants are always of primitive types, so only field types need a look: the
    first token of a line, less any array suffix (``[]``, ``[3]``, ``[<=3]``) and
    string bound (``<=10``).
    """
    deps: list[str] = []
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if len(tokens) < 2:
            continue
        base = re.sub(r"(<=\d+)?(\[[^\]]*\])?$", "", tokens[0])
        if base in _PRIMITIVES or re.fullmatch(r"w?string<=\d+", base):
            continue
        dep = _canonical(base) if "/" in base else f"{pkg}/msg/{base}"
        if dep not in deps:
            deps.append(dep)
    return deps


class MessageDefinitions:
    """Message definitions, type hashes and a :mod:`rosbags` typestore for ROS 2 types.

    ``.msg`` files are looked up as ``<share>/<pkg>/msg/<Type>.msg`` in the ament index
    (``AMENT_PREFIX_PATH``) and then in ``extra_share_dirs``.  Results are cached.
    """

    def __init__(self, extra_share_dirs: Sequence[str | os.PathLike[str]] = ()) -> None:
        self._extra = [Path(p) for p in extra_share_dirs]
        self._text: dict[str, str] = {}
        self._full: dict[str, str] = {}
        self._hash: dict[str, str] = {}
        self._typestore: Any = None
        self._lock = threading.Lock()

    def msg_path(self, msgtype: str) -> Path:
        """The ``.msg`` file of ``msgtype``; :class:`BagError` when it is not installed."""
        pkg, name = _split_type(msgtype)
        candidates: list[Path] = []
        try:
            from ament_index_python import PackageNotFoundError, get_package_share_directory

            with suppress(PackageNotFoundError):
                candidates.append(Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg")
        except ImportError:  # pragma: no cover - ament_index_python ships with rclpy
            pass
        for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
            if prefix:
                candidates.append(Path(prefix) / "share" / pkg / "msg" / f"{name}.msg")
        candidates += [d / pkg / "msg" / f"{name}.msg" for d in self._extra]
        for c in candidates:
            if c.is_file():
                return c
        raise BagError(
            f"no message definition for {msgtype}: {pkg}/msg/{name}.msg is not in the ament index "
            "(is the workspace sourced?)"
        )

    def text(self, msgtype: str) -> str:
        """The ``.msg`` text of one type, as installed."""
        key = _canonical(msgtype)
        if key not in self._text:
            self._text[key] = self.msg_path(key).read_text(encoding="utf-8")
        return self._text[key]

    def dependencies(self, msgtype: str) -> list[str]:
        """All message types ``msgtype`` depends on, depth first, each once."""
        seen: list[str] = []

        def visit(t: str) -> None:
            pkg, _ = _split_type(t)
            for dep in _dependencies(pkg, self.text(t)):
                if dep not in seen:
                    seen.append(dep)
                    visit(dep)

        visit(_canonical(msgtype))
        return seen

    def definition(self, msgtype: str) -> str:
        """The complete definition in rosbag2's ``ros2msg`` encoding."""
        key = _canonical(msgtype)
        if key not in self._full:
            parts = [self.text(key).rstrip("\n")]
            for dep in self.dependencies(key):
                parts.append(f"{_DELIM}\nMSG: {dep}\n{self.text(dep).rstrip(chr(10))}")
            self._full[key] = "\n".join(parts) + "\n"
        return self._full[key]

    def type_hash(self, msgtype: str) -> str:
        """The RIHS01 type description hash (rosidl's ``.json`` file, else computed)."""
        key = _canonical(msgtype)
        if key not in self._hash:
            digest = ""
            jpath = self.msg_path(key).with_suffix(".json")
            if jpath.is_file():
                try:
                    hashes = json.loads(jpath.read_text(encoding="utf-8")).get("type_hashes", [])
                    digest = next((h["hash_string"] for h in hashes if h.get("type_name") == key), "")
                except (ValueError, KeyError, TypeError):
                    digest = ""
            if not digest:
                digest = self.typestore().hash_rihs01(key)
            self._hash[key] = digest
        return self._hash[key]

    def register(self, msgtype: str) -> None:
        """Make ``msgtype`` and its dependencies known to :meth:`typestore`."""
        store = self.typestore()
        key = _canonical(msgtype)
        with self._lock:
            missing = [t for t in [key, *self.dependencies(key)] if t not in store.fielddefs]
            if missing:
                types: dict[str, Any] = {}
                for t in missing:
                    types.update(get_types_from_msg(self.text(t), t))
                store.register(types)

    def typestore(self) -> Any:
        """A ``Stores.ROS2_JAZZY`` typestore, extended by :meth:`register`."""
        if self._typestore is None:
            self._typestore = get_typestore(Stores.ROS2_JAZZY)
        return self._typestore


# --------------------------------------------------------------------------- QoS


def _qtime(ns: int) -> QosTime:
    ns = max(0, int(ns))
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def make_qos(
    *,
    history: int = 3,
    depth: int = 0,
    reliability: int = 1,
    durability: int = 2,
    deadline_ns: int = 2**63 - 1,
    lifespan_ns: int = 2**63 - 1,
    liveliness: int = 1,
    liveliness_lease_duration_ns: int = 2**63 - 1,
    avoid_ros_namespace_conventions: bool = False,
) -> Qos:
    """A rosbags :class:`Qos` from rmw enum values and durations in nanoseconds.

    The enum values are those of ``rmw`` (and ``rclpy.qos``); an infinite duration is
    ``2**63 - 1`` ns, stored as rosbag2 stores ``RMW_DURATION_INFINITE``.
    """
    return Qos(
        QosHistory(history),
        int(depth),
        QosReliability(reliability),
        QosDurability(durability),
        _qtime(deadline_ns),
        _qtime(lifespan_ns),
        QosLiveliness(liveliness),
        _qtime(liveliness_lease_duration_ns),
        bool(avoid_ros_namespace_conventions),
    )


def qos_summary(profiles: Sequence[Qos]) -> str:
    """A short text such as ``reliable/transient_local`` (joined by ``,`` per publisher)."""
    return ",".join(sorted({f"{q.reliability.name.lower()}/{q.durability.name.lower()}" for q in profiles}))


# --------------------------------------------------------------------------- metadata


@dataclass
class _TopicMeta:
    name: str
    type: str
    qos: list[Qos]
    type_hash: str
    count: int = 0


def _metadata_text(
    storage: str,
    filename: str,
    topics: Sequence[_TopicMeta],
    start_ns: int,
    end_ns: int,
    custom_data: dict[str, str] | None,
) -> str:
    count = sum(t.count for t in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    info = {
        "version": BAG_VERSION,
        "storage_identifier": storage,
        "relative_file_paths": [filename],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": dump_qos_v9(t.qos),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "files": [
            {
                "path": filename,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": custom_data or None,
        "ros_distro": "jazzy",
    }
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    out = StringIO()
    yaml.dump({"rosbag2_bagfile_information": info}, out)
    return out.getvalue()


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def _read_metadata(path: Path) -> dict[str, Any]:
    meta = path / "metadata.yaml"
    if not meta.is_file():
        raise BagError(f"{path}: not a rosbag2 directory (no metadata.yaml)")
    try:
        return YAML(typ="safe").load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    except Exception as e:
        raise BagError(f"{meta}: unreadable metadata ({e})") from e


def is_incomplete(path: str | os.PathLike[str]) -> bool:
    """True when the bag's recorder never finished it (killed, or still recording)."""
    info = _read_metadata(Path(path))
    return INCOMPLETE_KEY in (info.get("custom_data") or {})


# --------------------------------------------------------------------------- writing


class _OffsetBuffer(BytesIO):
    """An in-memory file whose positions start at ``base`` (a file's tail being built)."""

    def __init__(self, base: int) -> None:
        super().__init__()
        self._offset = base

    def tell(self) -> int:
        return self._offset + super().tell()

    def close(self) -> None:  # the summary writer closes its file when done
        pass


def _mcap_summary(st: McapWriter, base: int, metadata: str) -> bytes:
    """The summary section and footer rosbags' MCAP writer would write now, for a file whose data ends at ``base``."""
    from types import SimpleNamespace

    out = _OffsetBuffer(base)
    view = SimpleNamespace(
        chunk=SimpleNamespace(bio=BytesIO()),
        bio=out,
        schemas=st.schemas,
        channels=st.channels,
        chunks=st.chunks,
        channel_stats=st.channel_stats,
        message_start_time=st.message_start_time,
        message_end_time=st.message_end_time,
        close_chunk=lambda: None,
    )
    McapWriter.close(view, BAG_VERSION, metadata)  # type: ignore[arg-type]
    return out.getvalue()


class _CrashSafeMcapFile:
    """The file object under rosbags' MCAP writer, keeping the file complete on disk.

    Whatever the writer writes is held in memory until :meth:`commit`, which writes
    it with one ``pwrite`` over the previous summary, followed by a fresh summary
    section and footer (an index of every chunk so far).  Between commits the file
    on disk is therefore always a complete, indexed MCAP file that ends at the last
    commit: a recorder killed with SIGKILL leaves a bag that opens as it is.
    :meth:`close` writes the rest (the writer's own summary and footer) the same way.
    """

    def __init__(self, raw: Any) -> None:
        raw.flush()
        self._raw = raw
        self._fd = raw.fileno()
        self._base = raw.tell()  # bytes on disk that stay (everything before the footer)
        self._buf = bytearray()

    def write(self, data: bytes | bytearray | memoryview) -> int:
        self._buf += data
        return len(data)

    def tell(self) -> int:
        return self._base + len(self._buf)

    def flush(self) -> None:
        """Nothing: data reaches the file only in :meth:`commit` (so that it is always complete)."""

    def _pwrite(self, data: bytes, at: int) -> None:
        view = memoryview(data)
        while view:
            n = os.pwrite(self._fd, view, at)
            view, at = view[n:], at + n

    def commit(self, tail: bytes = b"") -> None:
        data = bytes(self._buf) + tail
        self._pwrite(data, self._base)
        end = self._base + len(data)
        if os.fstat(self._fd).st_size > end:
            os.ftruncate(self._fd, end)
        self._base += len(self._buf)
        self._buf.clear()

    def close(self) -> None:
        if not self._raw.closed:
            self.commit()
            self._raw.close()


@dataclass(frozen=True)
class TopicSpec:
    """What a bag needs to know about one recorded topic."""

    name: str
    msgtype: str
    offered_qos: tuple[Qos, ...] = ()
    type_hash: str = ""


class BagWriter:
    """A rosbag2 bag being written (single-threaded; see :class:`BagRecorder`).

    ``storage`` is ``"mcap"`` (default) or ``"sqlite3"``.  The directory must not
    exist unless ``overwrite`` is true (then it is removed first, if it is a bag).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        storage: str = "mcap",
        *,
        overwrite: bool = False,
        definitions: MessageDefinitions | None = None,
    ) -> None:
        if storage not in STORAGES:
            raise BagError(f"unknown storage {storage!r}: use one of {', '.join(STORAGES)}")
        self.path = Path(path)
        self.storage = storage
        self.definitions = definitions or MessageDefinitions()
        if self.path.exists():
            if not overwrite:
                raise BagError(f"{self.path} exists already; choose another output or pass --overwrite")
            _remove_bag_dir(self.path)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        try:
            self._writer.open()
        except Exception as e:
            raise BagError(f"cannot create bag {self.path}: {e}") from e
        self.filename = f"{self.path.name}{_SUFFIX[storage]}"
        st = self._writer.storage
        self._mcap_file: _CrashSafeMcapFile | None = None
        if isinstance(st, McapWriter):
            self._mcap_file = _CrashSafeMcapFile(st.bio)
            st.bio = self._mcap_file
            self._mcap_file.commit(_mcap_summary(st, self._mcap_file.tell(), ""))
        self._topics: list[_TopicMeta] = []
        self._conns: list[Any] = []
        self._start = 2**63 - 1
        self._end = 0
        self._closed = False
        self._write_provisional()

    # -- topics and messages
    def add_topic(self, spec: TopicSpec) -> int:
        """Add a topic; returns its id for :meth:`write`."""
        msgtype = _canonical(spec.msgtype)
        msgdef = self.definitions.definition(msgtype)
        digest = spec.type_hash or self.definitions.type_hash(msgtype)
        conn = self._writer.add_connection(
            spec.name,
            msgtype,
            msgdef=msgdef,
            rihs01=digest,
            serialization_format="cdr",
            offered_qos_profiles=list(spec.offered_qos),
        )
        self._conns.append(conn)
        self._topics.append(_TopicMeta(spec.name, msgtype, list(spec.offered_qos), digest))
        self._write_provisional()
        return len(self._conns) - 1

    def write(self, topic_id: int, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Store one serialized (CDR) message as received at ``timestamp_ns``."""
        self._writer.write(self._conns[topic_id], timestamp_ns, data)
        self._topics[topic_id].count += 1
        if timestamp_ns < self._start:
            self._start = timestamp_ns
        if timestamp_ns > self._end:
            self._end = timestamp_ns

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        return {t.name: t.count for t in self._topics}

    # -- durability
    def flush(self, metadata: bool = False) -> None:
        """Make everything written so far survive a crash of this process.

        MCAP: the pending chunk is closed and the file buffer handed to the OS;
        sqlite3: the transaction is committed.  With ``metadata``, the provisional
        ``metadata.yaml`` is refreshed too (counts and duration so far).
        """
        st = self._writer.storage
        if isinstance(st, McapWriter):
            if st.chunk.msgs:
                st.close_chunk()
            if self._mcap_file is not None:
                self._mcap_file.commit(_mcap_summary(st, self._mcap_file.tell(), ""))
        elif isinstance(st, Sqlite3Writer):
            st.conn.commit()
        if metadata:
            self._write_provisional()

    def _write_provisional(self) -> None:
        text = _metadata_text(
            self.storage, self.filename, self._topics, self._start, self._end, {INCOMPLETE_KEY: INCOMPLETE_VALUE}
        )
        _write_atomic(self.path / "metadata.yaml", text)

    def close(self) -> dict[str, int]:
        """Finish the bag (index, summary, final ``metadata.yaml``); returns the counts."""
        if not self._closed:
            self._closed = True
            self._writer.set_custom_data("tmkit.recorder", "tmkit_executor")
            self._writer.close()
        return self.counts

    def abort(self) -> None:
        """Stop writing without finishing (what a crash leaves, minus the last flush)."""
        if not self._closed:
            self._closed = True
            if self._mcap_file is not None:
                self._mcap_file._buf.clear()  # what was not committed is lost, as in a crash
            self._writer.abort()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: Any, *_: Any) -> None:
        self.close()


def _remove_bag_dir(path: Path) -> None:
    if path.is_dir() and ((path / "metadata.yaml").exists() or not any(path.iterdir())):
        shutil.rmtree(path)
    elif path.is_dir():
        raise BagError(f"{path} exists and is not a rosbag2 directory; not removing it")
    else:
        raise BagError(f"{path} exists and is not a directory")


@dataclass
class RecordingSummary:
    """What a :class:`BagRecorder` wrote."""

    path: Path
    storage: str
    counts: dict[str, int]
    duration_s: float
    bytes: int
    max_queue: int

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def lines(self) -> list[str]:
        """One line per topic, for logs."""
        width = max((len(t) for t in self.counts), default=5)
        out = [f"{t:<{width}}  {n:>9d} msgs" for t, n in sorted(self.counts.items())]
        out.append(f"{'total':<{width}}  {self.total:>9d} msgs in {self.duration_s:.1f} s -> {self.path}")
        return out


_ADD = object()
_STOP = object()
_FLUSH = object()


class BagRecorder:
    """A :class:`BagWriter` fed through a queue by any thread, written by one thread.

    :meth:`put` is the hot path of a subscription callback: it only appends the raw
    bytes and the receive time to a queue.  The writer thread drains the queue,
    writes, and every ``flush_period`` seconds makes the data crash-safe
    (:meth:`BagWriter.flush`).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        storage: str = "mcap",
        *,
        overwrite: bool = False,
        flush_period: float = 0.5,
        definitions: MessageDefinitions | None = None,
    ) -> None:
        if not flush_period > 0:
            raise BagError(f"flush_period must be positive, got {flush_period}")
        self.path = Path(path)
        self.storage = storage
        self.flush_period = float(flush_period)
        self._q: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._names: list[str] = []
        self._lock = threading.Lock()
        self._error: BaseException | None = None
        self._started = time.monotonic()
        self._max_queue = 0
        self._bag: BagWriter | None = None
        self._counts: dict[str, int] = {}
        self._stop_mode = "close"
        opened = threading.Event()

        def open_and_run() -> None:
            # the bag is opened by the thread that writes it (sqlite3 connections are per thread)
            try:
                self._bag = BagWriter(path, storage, overwrite=overwrite, definitions=definitions)
            except BaseException as e:
                self._error = e
                return
            finally:
                opened.set()
            self._run()

        self._thread = threading.Thread(target=open_and_run, name="tmkit-bag-writer", daemon=True)
        self._thread.start()
        opened.wait()
        if self._error is not None:
            self._thread.join()
            raise self._error
        #: the hot-path enqueue function: ``put((topic_id, timestamp_ns, data))``
        self.put_item = self._q.put

    def add_topic(self, spec: TopicSpec) -> int:
        """Register a topic (written before any of its messages); returns its id."""
        with self._lock:
            tid = len(self._names)
            self._names.append(spec.name)
            self._q.put((_ADD, tid, spec))
        return tid

    @property
    def topics(self) -> list[str]:
        return list(self._names)

    def put(self, topic_id: int, timestamp_ns: int, data: bytes) -> None:
        """Queue one message (thread-safe, never blocks)."""
        self._q.put((topic_id, timestamp_ns, data))

    def _run(self) -> None:
        q = self._q
        bag = self._bag
        assert bag is not None
        next_flush = time.monotonic() + self.flush_period
        next_meta = time.monotonic() + 5.0
        try:
            while True:
                timeout = max(0.0, next_flush - time.monotonic())
                try:
                    item = q.get(timeout=timeout)
                except queue.Empty:
                    item = None
                if item is not None:
                    tid = item[0]
                    if tid is _STOP:
                        self._stop_mode = item[1]
                        break
                    if tid is _ADD:
                        bag.add_topic(item[2])
                    elif tid is _FLUSH:
                        bag.flush(metadata=True)
                        item[1].set()
                    else:
                        bag.write(tid, item[1], item[2])
                    backlog = q.qsize()
                    if backlog > self._max_queue:
                        self._max_queue = backlog
                now = time.monotonic()
                if now >= next_flush:
                    meta = now >= next_meta
                    bag.flush(metadata=meta)
                    if meta:
                        next_meta = now + 5.0
                    next_flush = now + self.flush_period
            if self._stop_mode == "close":
                self._counts = bag.close()
            else:
                bag.flush()
                bag.abort()
        except BaseException as e:
            self._error = e
            with suppress(Exception):
                bag.abort()

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic (lags the queue)."""
        return self._bag.counts if self._bag is not None else {}

    @property
    def backlog(self) -> int:
        """Messages queued but not yet written."""
        return self._q.qsize()

    def flush(self, timeout: float = 10.0) -> bool:
        """Write what is queued so far and make it crash-safe now; False on timeout."""
        done = threading.Event()
        self._q.put((_FLUSH, done))
        return done.wait(timeout) if self._thread.is_alive() else False

    def _stop(self, mode: str) -> None:
        if self._thread.is_alive():
            self._q.put((_STOP, mode))
            self._thread.join()

    def close(self) -> RecordingSummary:
        """Write everything queued, finish the bag and return what was recorded."""
        self._stop("close")
        if self._error is not None:
            raise BagError(f"writing {self.path} failed: {self._error}") from self._error
        counts = dict(self._counts)
        for name in self._names:
            counts.setdefault(name, 0)
        size = sum(f.stat().st_size for f in self.path.iterdir() if f.is_file())
        return RecordingSummary(
            self.path, self.storage, counts, time.monotonic() - self._started, size, self._max_queue
        )

    def abort(self) -> None:
        """Stop after a last flush without finishing the bag: what a hard kill leaves."""
        self._stop("abort")


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """One stored message: topic, type (``pkg/msg/Type``), receive time (ns), CDR bytes."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes


def read_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
    """Yield the messages of a bag in timestamp order, optionally only some topics."""
    path = Path(path)
    wanted = set(topics) if topics is not None else None
    with _open_reader(path) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        for conn, ts, data in reader.messages(connections=conns):
            yield RecordedMessage(conn.topic, conn.msgtype, ts, bytes(data))


@contextmanager
def _open_reader(path: Path) -> Iterator[Reader]:
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as e:
        hint = ""
        try:
            if is_incomplete(path):
                hint = f"; the recorder did not finish it: run `tmkit bag recover {path}`"
        except BagError:
            pass
        raise BagError(f"{path}: cannot read bag ({e}){hint}") from e
    try:
        yield reader
    finally:
        reader.close()


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int
    qos: str
    type_hash: str
    has_definition: bool


@dataclass(frozen=True)
class BagInfo:
    """The summary of a bag (what ``tmkit bag info`` prints)."""

    path: Path
    storage: str
    version: int
    files: tuple[str, ...]
    size_bytes: int
    message_count: int
    start_ns: int
    end_ns: int
    topics: tuple[TopicInfo, ...]
    complete: bool

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9

    def counts(self) -> dict[str, int]:
        return {t.name: t.count for t in self.topics}

    def to_dict(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "storage": self.storage,
            "version": self.version,
            "files": list(self.files),
            "size_bytes": self.size_bytes,
            "message_count": self.message_count,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": self.duration_s,
            "complete": self.complete,
            "topics": [t.__dict__ for t in self.topics],
        }

    def format(self) -> str:
        """Human-readable text in the spirit of ``ros2 bag info``."""
        lines = [
            f"Files:             {', '.join(self.files)}",
            f"Bag size:          {_human_bytes(self.size_bytes)}",
            f"Storage id:        {self.storage} (rosbag2 version {self.version})",
            f"Duration:          {self.duration_s:.3f} s",
            f"Start:             {_fmt_time(self.start_ns) if self.message_count else '-'}",
            f"End:               {_fmt_time(self.end_ns) if self.message_count else '-'}",
            f"Messages:          {self.message_count}",
        ]
        if not self.complete:
            lines.append("State:             INCOMPLETE (recorder did not finish; `tmkit bag recover` fixes it)")
        lines.append(f"Topics:            {len(self.topics)}")
        w = max((len(t.name) for t in self.topics), default=0)
        wt = max((len(t.msgtype) for t in self.topics), default=0)
        for t in self.topics:
            lines.append(f"  {t.name:<{w}}  {t.msgtype:<{wt}}  {t.count:>8d} msgs  {t.qos}")
        return "\n".join(lines)


def _human_bytes(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024  # type: ignore[assignment]
    return f"{n} B"  # pragma: no cover


def _fmt_time(ns: int) -> str:
    return (
        time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(ns / 1e9))
        + f".{ns % 1_000_000_000 // 1_000_000:03d} ({ns / 1e9:.9f})"
    )


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Read a bag's summary (counts from the storage index, not only metadata.yaml)."""
    path = Path(path)
    meta = _read_metadata(path)
    complete = INCOMPLETE_KEY not in (meta.get("custom_data") or {})
    with _open_reader(path) as reader:
        storage = meta.get("storage_identifier", "")
        counts: dict[str, int] = {}
        for st in getattr(reader, "storages", []) or getattr(reader.storage, "storages", []):
            for c in st.connections:
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        topics = []
        for c in reader.connections:
            n = counts.get(c.topic, c.msgcount)  # the storage's own count, not metadata.yaml's
            topics.append(
                TopicInfo(
                    c.topic,
                    c.msgtype,
                    n,
                    qos_summary(c.ext.offered_qos_profiles),
                    c.digest,
                    bool(c.msgdef.data),
                )
            )
        files = tuple(meta.get("relative_file_paths", []))
        size = sum((path / f).stat().st_size for f in files if (path / f).exists())
        size += (path / "metadata.yaml").stat().st_size
        total = sum(t.count for t in topics)
        start = reader.start_time if total else 0
        end = max(start, reader.end_time - 1) if total else 0
        return BagInfo(
            path, storage, int(meta.get("version", 0)), files, size, total, start, end, tuple(topics), complete
        )


# --------------------------------------------------------------------------- recovery


@dataclass
class RecoveryReport:
    """What :func:`recover_bag` found and kept."""

    path: Path
    storage: str
    counts: dict[str, int]
    dropped_bytes: int
    was_incomplete: bool

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def format(self) -> str:
        state = "was incomplete" if self.was_incomplete else "was already complete"
        text = f"{self.path}: {self.storage} bag {state}; {self.total} messages kept"
        if self.dropped_bytes:
            text += f", {self.dropped_bytes} trailing bytes of an unfinished chunk dropped"
        return text


def recover_bag(path: str | os.PathLike[str]) -> RecoveryReport:
    """Make a bag whose recorder was killed readable again, keeping every flushed message.

    MCAP: the file is scanned record by record; every complete chunk (and any
    complete unchunked message) is kept, a partial trailing chunk is dropped, and the
    bag is rewritten with a proper index and summary.  sqlite3: the committed
    messages are counted and ``metadata.yaml`` is rebuilt from the database.  A
    complete bag is left as it is.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: not a bag directory")
    meta_path = path / "metadata.yaml"
    meta: dict[str, Any] = _read_metadata(path) if meta_path.exists() else {}
    incomplete = not meta or INCOMPLETE_KEY in (meta.get("custom_data") or {})
    mcaps = sorted(path.glob("*.mcap"))
    dbs = sorted(path.glob("*.db3"))
    storage = meta.get("storage_identifier") or ("mcap" if mcaps else "sqlite3" if dbs else "")
    if not incomplete:
        info = bag_info(path)
        return RecoveryReport(path, info.storage, info.counts(), 0, False)
    prov_hashes = {
        t["topic_metadata"]["name"]: t["topic_metadata"].get("type_description_hash", "")
        for t in meta.get("topics_with_message_count", []) or []
    }
    if storage == "mcap":
        if len(mcaps) != 1:
            raise BagError(f"{path}: expected one .mcap file, found {len(mcaps)}")
        return _recover_mcap(path, mcaps[0], prov_hashes)
    if storage == "sqlite3":
        if len(dbs) != 1:
            raise BagError(f"{path}: expected one .db3 file, found {len(dbs)}")
        return _recover_sqlite3(path, dbs[0])
    raise BagError(f"{path}: no .mcap or .db3 file to recover")


_MAGIC = b"\x89MCAP0\r\n"


def _mcap_scan(
    data: bytes,
) -> tuple[dict[int, tuple[str, str, str]], dict[int, tuple[int, str, str, bytes]], list[tuple[int, int, bytes]], int]:
    """Parse an MCAP file without relying on its summary.

    Returns schemas {id: (name, encoding, text)}, channels {id: (schema, topic,
    encoding, metadata)}, messages [(channel, log_time, data)] and the offset where
    the intact records end.
    """
    if not data.startswith(_MAGIC):
        raise BagError("not an MCAP file (bad magic)")
    schemas: dict[int, tuple[str, str, str]] = {}
    channels: dict[int, tuple[int, str, str, bytes]] = {}
    messages: list[tuple[int, int, bytes]] = []

    def rstr(buf: bytes, off: int) -> tuple[str, int]:
        (n,) = struct.unpack_from("<I", buf, off)
        return buf[off + 4 : off + 4 + n].decode(), off + 4 + n

    def records(buf: bytes, off: int, end: int, top: bool) -> int:
        while off + 9 <= end:
            op = buf[off]
            (length,) = struct.unpack_from("<Q", buf, off + 1)
            body_start = off + 9
            body_end = body_start + length
            if body_end > end:
                return off  # truncated record
            body = buf[body_start:body_end]
            if op == 0x03:
                (sid,) = struct.unpack_from("<H", body, 0)
                name, o = rstr(body, 2)
                enc, o = rstr(body, o)
                (n,) = struct.unpack_from("<I", body, o)
                schemas[sid] = (name, enc, body[o + 4 : o + 4 + n].decode())
            elif op == 0x04:
                cid, sid = struct.unpack_from("<HH", body, 0)
                topic, o = rstr(body, 4)
                enc, o = rstr(body, o)
                (n,) = struct.unpack_from("<I", body, o)
                channels[cid] = (sid, topic, enc, body[o + 4 : o + 4 + n])
            elif op == 0x05:
                cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", body, 0)
                messages.append((cid, log_time, body[22:]))
            elif op == 0x06 and top:
                _s, _e, usize, crc = struct.unpack_from("<QQQI", body, 0)
                comp, o = rstr(body, 28)
                (csize,) = struct.unpack_from("<Q", body, o)
                payload = body[o + 8 : o + 8 + csize]
                raw = _decompress(comp, payload, usize)
                if len(raw) != usize or (crc and zlib.crc32(raw) != crc):
                    return off
                records(raw, 0, len(raw), False)
            elif op == 0x0F or op == 0x02:  # data end / footer: the rest is the summary
                return off if top else body_end
            off = body_end
        return off

    end = records(data, len(_MAGIC), len(data), True)
    return schemas, channels, messages, end


def _decompress(comp: str, payload: bytes, size: int) -> bytes:
    if comp == "":
        return payload
    if comp == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            from backports import zstd  # type: ignore[no-redef]
        return zstd.decompress(payload)
    if comp == "lz4":
        from lz4.frame import decompress  # type: ignore[import-untyped]

        return decompress(payload)
    raise BagError(f"unsupported MCAP chunk compression {comp!r}")


def _recover_mcap(path: Path, mcap: Path, prov_hashes: dict[str, str]) -> RecoveryReport:
    data = mcap.read_bytes()
    schemas, channels, messages, end = _mcap_scan(data)
    dropped = len(data) - end if end < len(data) else 0
    tmp_parent = path / ".recover"
    if tmp_parent.exists():
        shutil.rmtree(tmp_parent)
    tmp_parent.mkdir()
    tmp = tmp_parent / path.name
    writer = Writer(tmp, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns: dict[int, Any] = {}
    counts: dict[str, int] = {}
    try:
        for cid, (sid, topic, enc, cmeta) in sorted(channels.items()):
            name, _senc, text = schemas.get(sid, ("", "", ""))
            if not name:
                continue
            qos = _qos_from_channel_metadata(cmeta)
            digest = prov_hashes.get(topic) or _hash_from_definition(name, text)
            conns[cid] = writer.add_connection(
                topic, name, msgdef=text, rihs01=digest, serialization_format=enc, offered_qos_profiles=qos
            )
            counts[topic] = 0
        for cid, ts, payload in messages:
            conn = conns.get(cid)
            if conn is not None:
                writer.write(conn, ts, payload)
                counts[conn.topic] += 1
        writer.set_custom_data("tmkit.recovered", f"{dropped} trailing bytes dropped")
        writer.close()
    except BaseException:
        writer.abort()
        shutil.rmtree(tmp_parent, ignore_errors=True)
        raise
    new_file = tmp / f"{tmp.name}.mcap"
    os.replace(new_file, path / f"{path.name}.mcap")
    if mcap.name != f"{path.name}.mcap":
        mcap.unlink()
    os.replace(tmp / "metadata.yaml", path / "metadata.yaml")
    shutil.rmtree(tmp_parent)
    return RecoveryReport(path, "mcap", counts, dropped, True)


def _qos_from_channel_metadata(meta: bytes) -> list[Qos]:
    off = 0
    while off + 4 <= len(meta):
        (n,) = struct.unpack_from("<I", meta, off)
        key = meta[off + 4 : off + 4 + n].decode()
        off += 4 + n
        (n,) = struct.unpack_from("<I", meta, off)
        value = meta[off + 4 : off + 4 + n].decode()
        off += 4 + n
        if key == "offered_qos_profiles":
            try:
                return parse_qos(YAML(typ="safe").load(value) or [])
            except Exception:
                return []
    return []


def _hash_from_definition(msgtype: str, text: str) -> str:
    store = get_typestore(Stores.ROS2_JAZZY)
    if msgtype not in store.fielddefs:
        try:
            store.register(get_types_from_msg(text, msgtype))
        except Exception:
            return ""
    try:
        return store.hash_rihs01(msgtype)
    except Exception:
        return ""


def _recover_sqlite3(path: Path, db: Path) -> RecoveryReport:
    # Opening the database rolls back a transaction the recorder did not commit.
    conn = sqlite3.connect(f"file:{db}", uri=True)
    try:
        rows = conn.execute(
            "SELECT id, name, type, offered_qos_profiles, type_description_hash FROM topics ORDER BY id"
        ).fetchall()
        stats = dict(
            (tid, (n, lo, hi))
            for tid, n, lo, hi in conn.execute(
                "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id"
            )
        )
    except sqlite3.DatabaseError as e:
        raise BagError(f"{db}: unreadable database ({e})") from e
    finally:
        conn.close()
    topics = []
    start, end = 2**63 - 1, 0
    for tid, name, msgtype, qos_text, digest in rows:
        n, lo, hi = stats.get(tid, (0, None, None))
        try:
            qos = parse_qos(YAML(typ="safe").load(qos_text) or [])
        except Exception:
            qos = []
        topics.append(_TopicMeta(name, msgtype, qos, digest, n))
        if n:
            start, end = min(start, lo), max(end, hi)
    text = _metadata_text(
        "sqlite3", db.name, topics, start, end, {"tmkit.recovered": "metadata rebuilt from the database"}
    )
    _write_atomic(path / "metadata.yaml", text)
    return RecoveryReport(path, "sqlite3", {t.name: t.count for t in topics}, 0, True)
