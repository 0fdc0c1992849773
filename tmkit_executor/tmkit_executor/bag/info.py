"""A bag's summary: :func:`bag_info` (what ``tmkit bag info`` prints)."""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import BagError
from .metadata import INCOMPLETE_KEY, PUBLISHERS_KEY, read_metadata
from .qos import qos_summary
from .reader import open_reader

__all__ = ["BagInfo", "PublisherInfo", "TopicInfo", "bag_info", "publishers"]


@dataclass(frozen=True)
class PublisherInfo:
    """One publisher of a recorded topic, as the recorder identified it."""

    node: str  # "/ns/name"; "" when the graph never named it
    gid: str
    messages: int  # recorded
    ignored: int = 0  # not recorded: not the source the recorder kept
    lost: int = 0  # sent but never delivered to the recorder (gaps in the publisher's sequence numbers)

    def __str__(self) -> str:
        who = self.node or f"an unknown publisher (GID {self.gid})"
        extra = f", {self.ignored} ignored" if self.ignored else ""
        extra += f", {self.lost} lost before the recorder got them" if self.lost else ""
        return f"{who} ({self.messages} msgs{extra})"


def publishers(
    path: str | os.PathLike[str], meta: dict[str, Any] | None = None
) -> dict[str, tuple[PublisherInfo, ...]] | None:
    """The publishers of each topic the recorder wrote down (``tmkit.publishers``), or None for
    a bag that does not say (another recorder's, or one older than this record)."""
    meta = meta if meta is not None else read_metadata(Path(path))
    text = (meta.get("custom_data") or {}).get(PUBLISHERS_KEY)
    if text is None:
        return None
    try:
        raw = json.loads(text)
        return {
            topic: tuple(
                PublisherInfo(
                    str(p["node"]),
                    str(p["gid"]),
                    int(p["messages"]),
                    int(p.get("ignored", 0)),
                    int(p.get("lost", 0)),
                )
                for p in entries
            )
            for topic, entries in raw.items()
        }
    except (ValueError, TypeError, KeyError, AttributeError) as e:
        raise BagError(f"{path}: unreadable {PUBLISHERS_KEY} in metadata.yaml ({e})") from e


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int
    qos: str
    type_hash: str
    has_definition: bool
    #: who published it (None: the bag does not say)
    publishers: tuple[PublisherInfo, ...] | None = None

    def senders(self) -> list[PublisherInfo]:
        """The publishers whose messages are in the bag."""
        return [p for p in self.publishers or () if p.messages]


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
            "topics": [
                {
                    **{k: v for k, v in t.__dict__.items() if k != "publishers"},
                    "publishers": None if t.publishers is None else [p.__dict__ for p in t.publishers],
                }
                for t in self.topics
            ],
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
            if t.publishers is not None:
                several = "  SEVERAL PUBLISHERS" if len(t.senders()) > 1 else ""
                pubs = ", ".join(
                    str(p) if p.messages or p.ignored or p.lost else f"{p} (none recorded)" for p in t.publishers
                )
                lines.append(f"  {'':<{w}}  from {pubs or 'nobody'}{several}")
        if all(t.publishers is None for t in self.topics) and self.topics:
            lines.append("Publishers:        not recorded in this bag")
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
    meta = read_metadata(path)
    complete = INCOMPLETE_KEY not in (meta.get("custom_data") or {})
    pubs = publishers(path, meta)
    with open_reader(path) as reader:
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
                    None if pubs is None else pubs.get(c.topic, ()),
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
