"""rosbag2's ``metadata.yaml`` (format version 9, ROS 2 Jazzy): writing, reading, the incomplete mark."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from io import StringIO
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from .errors import BagError

__all__ = [
    "BAG_VERSION",
    "INCOMPLETE_KEY",
    "INCOMPLETE_VALUE",
    "PUBLISHERS_KEY",
    "STORAGES",
    "SUFFIX",
    "TopicMeta",
    "is_incomplete",
    "metadata_text",
    "read_metadata",
    "write_atomic",
]

BAG_VERSION = 9
#: storage identifier -> rosbags plugin
STORAGES: dict[str, StoragePlugin] = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
SUFFIX = {"mcap": ".mcap", "sqlite3": ".db3"}

#: custom_data key present in the provisional metadata.yaml of a bag still being written
INCOMPLETE_KEY = "tmkit.recording"
INCOMPLETE_VALUE = "incomplete: the recorder has not finished this bag (run `tmkit bag recover`)"
#: custom_data key of the publishers of each topic, as the recorder identified every message's
#: sender: JSON ``{topic: [{"node": "/ns/name" or "", "gid": "..", "messages": N, "ignored": M, "lost": L}]}``
#: (``messages`` recorded; ``ignored`` not recorded: not the source the recorder was told to keep;
#: ``lost`` sent but never delivered to the recorder: gaps in the publisher's sequence numbers)
PUBLISHERS_KEY = "tmkit.publishers"


@dataclass
class TopicMeta:
    name: str
    type: str
    qos: list[Qos]
    type_hash: str
    count: int = 0


def metadata_text(
    storage: str,
    filename: str,
    topics: Sequence[TopicMeta],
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


def write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def read_metadata(path: Path) -> dict[str, Any]:
    meta = path / "metadata.yaml"
    if not meta.is_file():
        raise BagError(f"{path}: not a rosbag2 directory (no metadata.yaml)")
    try:
        return YAML(typ="safe").load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    except Exception as e:
        raise BagError(f"{meta}: unreadable metadata ({e})") from e


def is_incomplete(path: str | os.PathLike[str]) -> bool:
    """True when the bag's recorder never finished it (killed, or still recording)."""
    info = read_metadata(Path(path))
    return INCOMPLETE_KEY in (info.get("custom_data") or {})
