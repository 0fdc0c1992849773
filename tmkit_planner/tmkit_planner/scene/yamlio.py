"""Reading scene YAML safely, and the per-file checking helpers of :mod:`.parse`."""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from .errors import REFUSED_MESSAGE, FileRefused, SceneError, short_repr
from .paths import resolve_uri

#: Largest scene file read (bytes); larger files are a SceneError.
MAX_SCENE_BYTES = 4 * 1024 * 1024
#: Largest URDF or SRDF file a scene may name (bytes).
MAX_URDF_BYTES = 16 * 1024 * 1024
#: Largest mesh file a scene may name (bytes).
MAX_MESH_BYTES = 64 * 1024 * 1024
#: Deepest nesting of YAML collections accepted in a scene.
MAX_YAML_DEPTH = 32


class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe YAML loader that rejects duplicate mapping keys, huge integers and deep nesting."""

    def compose_node(self, parent, index):  # type: ignore[override]
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f"nesting deeper than {MAX_YAML_DEPTH} levels", self.peek_event().start_mark
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _construct_int(loader: _UniqueKeyLoader, node: yaml.ScalarNode) -> int:
    try:
        return yaml.constructor.SafeConstructor.construct_yaml_int(loader, node)
    except ValueError:
        raise yaml.constructor.ConstructorError(
            None, None, f"integer too large: {short_repr(node.value)}", node.start_mark
        ) from None


_UniqueKeyLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        if not isinstance(key_node, yaml.ScalarNode):  # a list or mapping as a key: unhashable, and never a name
            kind = "list" if isinstance(key_node, yaml.SequenceNode) else "mapping"
            raise yaml.constructor.ConstructorError(
                None, None, f"a {kind} cannot be a mapping key (keys are names)", key_node.start_mark
            )
        key = loader.construct_object(key_node, deep=deep)
        if key in out:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


class Ctx:
    """Error helper bound to one scene file."""

    def __init__(self, filename: str, base_dir: Path, allow=None):
        self.filename = filename
        self.base_dir = base_dir
        self.allow = allow

    def resolve(self, uri: str, key: str) -> Path | None:
        try:
            return resolve_uri(uri, self.base_dir, self.allow)
        except FileRefused:
            raise self.err(key, REFUSED_MESSAGE) from None

    def err(self, key: str, message: str) -> SceneError:
        return SceneError(self.filename, key, message)

    def mapping(self, value: Any, key: str, allowed: Iterable[str], required: Iterable[str] = ()) -> dict:
        if not isinstance(value, dict):
            raise self.err(key, f"expected a mapping, got {type_name(value)}")
        allowed = list(allowed)
        for k in value:
            if not isinstance(k, str):
                raise self.err(key, f"keys must be strings, got {short_repr(k)}")
            if k not in allowed:
                raise self.err(_join(key, k), f"unknown key; expected one of: {', '.join(allowed)}")
        for r in required:
            if r not in value:
                raise self.err(_join(key, r), "missing required key")
        return value

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.err(key, f"expected a non-empty string, got {short_repr(value)}")
        if any(c.isspace() for c in value) or "#" in value:
            raise self.err(key, f"name {short_repr(value)} must not contain blanks or '#'")
        return value

    def number(self, value: Any, key: str) -> float:
        if not is_finite(value):
            raise self.err(key, f"expected a finite number, got {short_repr(value)}")
        return float(value)

    def numbers(self, value: Any, key: str, n: int, what: str) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != n or any(not is_finite(v) for v in value):
            raise self.err(key, f"{what} needs {n} numbers, got {short_repr(value)}")
        return tuple(float(v) for v in value)

    def string_list(self, value: Any, key: str) -> list[str]:
        if not isinstance(value, (list, tuple)):
            raise self.err(key, f"expected a list of names, got {type_name(value)}")
        return [self.string(v, f"{key}[{i}]") for i, v in enumerate(value)]


def is_finite(v: Any) -> bool:
    """A finite number, ints too large for a float included as not finite."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def type_name(v: Any) -> str:
    if v is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(type(v), f"a {type(v).__name__}")


def load_yaml(text: str, filename: str) -> Any:
    """Scene YAML text as data: safe, duplicate keys, huge integers and deep nesting refused.

    The one loader of scene files and of scene text sent in requests.
    Raises :class:`SceneError` with the line and column of the problem.
    """
    if len(text) > MAX_SCENE_BYTES:
        raise SceneError(filename, "", f"scene text is longer than the maximum of {MAX_SCENE_BYTES} characters")
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        raise SceneError(filename, "", f"invalid YAML: {where}{problem}") from None
    except RecursionError:
        raise SceneError(filename, "", f"invalid YAML: nesting deeper than {MAX_YAML_DEPTH} levels") from None


def check_file_size(ctx: Ctx, path: Path, key: str, what: str) -> None:
    """A file a scene names must be a regular file within the size limit of its kind (``what``)."""
    limit = MAX_MESH_BYTES if what == "mesh file" else MAX_URDF_BYTES
    try:
        st = path.stat()
    except OSError as e:
        raise ctx.err(key, f"cannot read the {what}: {e.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ctx.err(key, f"the {what} is not a regular file")
    if st.st_size > limit:
        raise ctx.err(key, f"the {what} has {st.st_size} bytes, more than the maximum of {limit}")


def read_scene_file(p: Path, fname: str) -> str:
    """The UTF-8 text of a scene file; not a regular file or larger than :data:`MAX_SCENE_BYTES` is an error."""
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise SceneError(fname, "", "no such file") from None
    except OSError as e:
        raise SceneError(fname, "", f"cannot read: {e.strerror}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise SceneError(fname, "", "not a regular file")
        if st.st_size > MAX_SCENE_BYTES:
            raise SceneError(fname, "", f"file has {st.st_size} bytes, more than the maximum of {MAX_SCENE_BYTES}")
        with os.fdopen(os.dup(fd), "rb") as f:
            data = f.read(MAX_SCENE_BYTES + 1)
    finally:
        os.close(fd)
    if len(data) > MAX_SCENE_BYTES:
        raise SceneError(fname, "", f"file is larger than the maximum of {MAX_SCENE_BYTES} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise SceneError(fname, "", f"not UTF-8 text (line {line})") from None
