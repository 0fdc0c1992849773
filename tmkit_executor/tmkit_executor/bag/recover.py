"""Recovering a bag whose recorder was killed: :func:`recover_bag`."""

from __future__ import annotations

import os
import shutil
import sqlite3
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

from .errors import BagError
from .info import bag_info
from .mcapscan import mcap_scan
from .metadata import BAG_VERSION, INCOMPLETE_KEY, PUBLISHERS_KEY, TopicMeta, metadata_text, read_metadata, write_atomic

__all__ = ["RecoveryReport", "recover_bag"]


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
    meta: dict[str, Any] = read_metadata(path) if meta_path.exists() else {}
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
        return _recover_mcap(path, mcaps[0], prov_hashes, _kept_custom(meta))
    if storage == "sqlite3":
        if len(dbs) != 1:
            raise BagError(f"{path}: expected one .db3 file, found {len(dbs)}")
        return _recover_sqlite3(path, dbs[0], _kept_custom(meta))
    raise BagError(f"{path}: no .mcap or .db3 file to recover")


def _kept_custom(meta: dict[str, Any]) -> dict[str, str]:
    """What a recovered bag keeps of the provisional ``custom_data`` (the publishers of each topic)."""
    custom = meta.get("custom_data") or {}
    return {k: str(v) for k, v in custom.items() if k == PUBLISHERS_KEY}


def _recover_mcap(path: Path, mcap: Path, prov_hashes: dict[str, str], custom: dict[str, str]) -> RecoveryReport:
    data = mcap.read_bytes()
    schemas, channels, messages, end = mcap_scan(data)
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
        for k, v in custom.items():
            writer.set_custom_data(k, v)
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


def _recover_sqlite3(path: Path, db: Path, custom: dict[str, str]) -> RecoveryReport:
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
        topics.append(TopicMeta(name, msgtype, qos, digest, n))
        if n:
            start, end = min(start, lo), max(end, hi)
    text = metadata_text(
        "sqlite3", db.name, topics, start, end, {**custom, "tmkit.recovered": "metadata rebuilt from the database"}
    )
    write_atomic(path / "metadata.yaml", text)
    return RecoveryReport(path, "sqlite3", {t.name: t.count for t in topics}, 0, True)
