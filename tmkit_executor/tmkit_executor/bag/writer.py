"""Writing a bag: :class:`BagWriter` (MCAP or sqlite3, crash-safe on every flush).

Messages are stored exactly as they came off the wire (CDR bytes), never
re-serialized.  Crash safety (see ``tmkit_executor/docs/recording.md``): a
provisional ``metadata.yaml`` is written as soon as the bag is opened and whenever a
topic is added, and :meth:`BagWriter.flush` closes the current MCAP chunk and writes
it, followed by a footer without summary, over the previous footer in one
``pwrite`` (so the file on disk is always a complete MCAP file), or commits the
sqlite3 transaction.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from .definitions import MessageDefinitions, canonical
from .errors import BagError
from .metadata import (
    BAG_VERSION,
    INCOMPLETE_KEY,
    INCOMPLETE_VALUE,
    STORAGES,
    SUFFIX,
    TopicMeta,
    metadata_text,
    write_atomic,
)

__all__ = ["BagWriter", "TopicSpec"]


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
        self.filename = f"{self.path.name}{SUFFIX[storage]}"
        st = self._writer.storage
        self._mcap_file: _CrashSafeMcapFile | None = None
        if isinstance(st, McapWriter):
            self._mcap_file = _CrashSafeMcapFile(st.bio)
            st.bio = self._mcap_file
            self._mcap_file.commit(_mcap_summary(st, self._mcap_file.tell(), ""))
        self._topics: list[TopicMeta] = []
        self._conns: list[Any] = []
        self._start = 2**63 - 1
        self._end = 0
        self._closed = False
        self._custom: dict[str, str] = {}
        self._write_provisional()

    # -- topics and messages
    def add_topic(self, spec: TopicSpec) -> int:
        """Add a topic; returns its id for :meth:`write`."""
        msgtype = canonical(spec.msgtype)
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
        self._topics.append(TopicMeta(spec.name, msgtype, list(spec.offered_qos), digest))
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

    def set_custom(self, key: str, value: str) -> None:
        """A ``custom_data`` entry of the bag (in the provisional metadata from the next flush on)."""
        self._custom[str(key)] = str(value)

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
        text = metadata_text(
            self.storage,
            self.filename,
            self._topics,
            self._start,
            self._end,
            {**self._custom, INCOMPLETE_KEY: INCOMPLETE_VALUE},
        )
        write_atomic(self.path / "metadata.yaml", text)

    def close(self) -> dict[str, int]:
        """Finish the bag (index, summary, final ``metadata.yaml``); returns the counts."""
        if not self._closed:
            self._closed = True
            self._writer.set_custom_data("tmkit.recorder", "tmkit_executor")
            for k, v in self._custom.items():
                self._writer.set_custom_data(k, v)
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
