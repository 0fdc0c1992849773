"""Reading a bag: raw messages in time order, and the same decoded without ROS.

:func:`read_messages` yields the stored CDR bytes.  :func:`read_decoded` also
decodes them with a :mod:`rosbags` typestore built from the definitions the bag
carries for each topic (or, for a topic stored without one, from the installed
``.msg`` files, :class:`~.definitions.MessageDefinitions`): the objects have the
field names of the ROS messages, so no ROS client library is needed.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from .definitions import MessageDefinitions, canonical, parse_definition
from .errors import BagError
from .metadata import is_incomplete

__all__ = ["RecordedMessage", "decode_cdr", "open_reader", "read_decoded", "read_messages"]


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
    with open_reader(path) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        for conn, ts, data in reader.messages(connections=conns):
            yield RecordedMessage(conn.topic, conn.msgtype, ts, bytes(data))


@contextmanager
def open_reader(path: Path) -> Iterator[Reader]:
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


def _typestore(connections: Iterable[Any], definitions: MessageDefinitions | None) -> Any:
    """A fresh typestore (ROS 2 Jazzy's types) that also knows every type of ``connections``."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for conn in connections:
        msgtype = canonical(conn.msgtype)
        if msgtype in store.fielddefs:
            continue
        text = conn.msgdef.data if conn.msgdef is not None else ""
        if not text:  # stored without a definition: the installed .msg files
            text = (definitions or MessageDefinitions()).definition(msgtype)
        try:
            types = parse_definition(msgtype, text)
            store.register({k: v for k, v in types.items() if k not in store.fielddefs})
        except BagError:
            raise
        except Exception as e:
            raise BagError(f"topic {conn.topic}: cannot build type {msgtype} from its definition ({e})") from e
    return store


def decode_cdr(store: Any, data: bytes | memoryview, msgtype: str) -> Any:
    """Decode CDR bytes of ``msgtype`` with a rosbags typestore.

    Unlike ``store.deserialize_cdr`` this accepts trailing padding bytes after the
    message, which Fast CDR (the rmw under ``rclpy``) leaves in its buffers.
    """
    if len(data) < 4 or bytes(data[:2]) not in {b"\x00\x00", b"\x00\x01"}:
        raise BagError(f"{msgtype}: not a CDR message (bad encapsulation header)")
    msgdef = store.get_msgdef(canonical(msgtype))
    func = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
    try:
        message, pos = func(memoryview(data)[4:], 0, msgdef.cls, store)
    except Exception as e:
        raise BagError(f"{msgtype}: cannot decode message ({e})") from e
    if pos + 4 > len(data):  # pragma: no cover - the decoder raises first
        raise BagError(f"{msgtype}: message shorter than its type")
    return message


def read_decoded(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    definitions: MessageDefinitions | None = None,
) -> Iterator[tuple[RecordedMessage, Any]]:
    """Like :func:`read_messages`, each message with its decoded object (ROS field names)."""
    path = Path(path)
    wanted = set(topics) if topics is not None else None
    with open_reader(path) as reader:
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not conns:
            return
        store = _typestore(conns, definitions)
        for conn, ts, data in reader.messages(connections=conns):
            raw = bytes(data)
            yield RecordedMessage(conn.topic, conn.msgtype, ts, raw), decode_cdr(store, raw, conn.msgtype)
