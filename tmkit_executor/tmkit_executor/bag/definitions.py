"""Message definitions of ROS 2 types, read from installed ``.msg`` files (no ROS import).

A bag stores, for every topic, the complete definition in rosbag2's ``ros2msg``
encoding: the ``.msg`` text of the type, then every type it depends on, each behind
a line of 80 ``=`` and a ``MSG: pkg/msg/Type`` line.  The type description hash
(``RIHS01_...``) comes from the ``.json`` type description rosidl installs next to each
``.msg`` (computed by :mod:`rosbags` otherwise).  :func:`parse_definition` reads such a
text back, so a bag can be decoded from what it carries.
"""

from __future__ import annotations

import json
import os
import re
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from .errors import BagError

__all__ = ["MessageDefinitions", "canonical", "parse_definition"]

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


def split_type(msgtype: str) -> tuple[str, str]:
    parts = msgtype.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f"not a message type name: {msgtype!r} (expected pkg/msg/Type)")


def canonical(msgtype: str) -> str:
    pkg, name = split_type(msgtype)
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
        dep = canonical(base) if "/" in base else f"{pkg}/msg/{base}"
        if dep not in deps:
            deps.append(dep)
    return deps


class MessageDefinitions:
    """Message definitions, type hashes and a :mod:`rosbags` typestore for ROS 2 types.

    ``.msg`` files are looked up as ``<prefix>/share/<pkg>/msg/<Type>.msg`` for every
    prefix of ``AMENT_PREFIX_PATH`` (where the ament index finds packages) and then as
    ``<dir>/<pkg>/msg/<Type>.msg`` in ``extra_share_dirs``.  Results are cached.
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
        pkg, name = split_type(msgtype)
        candidates: list[Path] = []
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
        key = canonical(msgtype)
        if key not in self._text:
            self._text[key] = self.msg_path(key).read_text(encoding="utf-8")
        return self._text[key]

    def dependencies(self, msgtype: str) -> list[str]:
        """All message types ``msgtype`` depends on, depth first, each once."""
        seen: list[str] = []

        def visit(t: str) -> None:
            pkg, _ = split_type(t)
            for dep in _dependencies(pkg, self.text(t)):
                if dep not in seen:
                    seen.append(dep)
                    visit(dep)

        visit(canonical(msgtype))
        return seen

    def definition(self, msgtype: str) -> str:
        """The complete definition in rosbag2's ``ros2msg`` encoding."""
        key = canonical(msgtype)
        if key not in self._full:
            parts = [self.text(key).rstrip("\n")]
            for dep in self.dependencies(key):
                parts.append(f"{_DELIM}\nMSG: {dep}\n{self.text(dep).rstrip(chr(10))}")
            self._full[key] = "\n".join(parts) + "\n"
        return self._full[key]

    def type_hash(self, msgtype: str) -> str:
        """The RIHS01 type description hash (rosidl's ``.json`` file, else computed)."""
        key = canonical(msgtype)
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
        key = canonical(msgtype)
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


def parse_definition(msgtype: str, text: str) -> dict[str, Any]:
    """The rosbags type dictionary of a ``ros2msg`` definition (the type and every
    ``MSG:`` block after it), ready for ``typestore.register``."""
    blocks = text.split(_DELIM + "\n")
    types: dict[str, Any] = dict(get_types_from_msg(blocks[0], canonical(msgtype)))
    for block in blocks[1:]:
        head, _, body = block.partition("\n")
        if not head.startswith("MSG: "):
            raise BagError(f"definition of {msgtype}: expected a 'MSG: pkg/msg/Type' line, got {head!r}")
        types.update(get_types_from_msg(body, canonical(head[5:].strip())))
    return types
