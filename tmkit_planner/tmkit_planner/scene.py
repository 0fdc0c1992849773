"""Scene files and the immutable scene model (ROS-free).

A scene is a robot (URDF, optional SRDF) plus a tree of environment frames
(table, blocks, ...) described by a YAML file; see ``tmkit_planner/docs/scenes.md``
for the format.  This module parses and validates scene files
(:func:`parse_scene_file`), finds bundled scenes by name (:func:`resolve_scene`)
and builds a :class:`SceneModel`: the Pinocchio kinematic model, the coal
collision model of robot links and environment objects, joint limits, named
configurations and the initial :class:`SceneState`.

The split follows Pinocchio's ``Model``/``Data``: a :class:`SceneModel` is built
once and never changes; every query needs per-caller scratch data, a
:class:`tmkit_planner.checker.Checker`.  The scene graph state (which frame has
which parent, and the relative transforms) is a separate small, immutable and
hashable value, :class:`SceneState`, so that a planner can branch it freely.

Every problem in a scene file raises :class:`SceneError` naming the file and
the offending key, e.g.
``scenes/x.yaml: frames[2].geometry.size: box size needs 3 positive numbers``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import reprlib
import site
import stat
import sys
import sysconfig
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
import yaml

__all__ = [
    "DEFAULT_CONTACT_TOLERANCE",
    "EXAMPLE_ROBOT_DATA_ROBOTS",
    "FRAME_TYPES",
    "WORLD",
    "ConfigurationError",
    "FrameSpec",
    "GeometrySpec",
    "ReparentError",
    "RobotSpec",
    "SceneError",
    "SceneModel",
    "SceneSpec",
    "SceneState",
    "bundled_scenes",
    "example_robot_data_share",
    "is_robray",
    "is_urdf",
    "load_goal_scene",
    "load_scene",
    "load_scene_args",
    "map_amino_name",
    "package_dirs",
    "parse_scene_args",
    "parse_scene_dict",
    "parse_scene_file",
    "pose_to_xyzquat",
    "resolve_scene",
    "resolve_urdf",
    "robot_from_urdf",
    "split_scene_arg",
    "xyzquat_to_pose",
]

#: Name of the root frame (Pinocchio's ``universe``).
WORLD = "world"

#: Frame types a scene file may use.
FRAME_TYPES = frozenset({"surface", "moveable", "stackable"})

#: Default for ``contact_tolerance`` (m): penetration up to this depth between
#: a supported object and its support is touching, not a collision.
DEFAULT_CONTACT_TOLERANCE = 1e-3

#: Short forms ``example-robot-data:NAME`` -> (URDF, SRDF) relative to
#: ``<share>/example-robot-data/robots``.
EXAMPLE_ROBOT_DATA_ROBOTS: dict[str, tuple[str, str | None]] = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf"),
    "ur5_limited": (
        "ur_description/urdf/ur5_joint_limited_robot.urdf",
        "ur_description/srdf/ur5.srdf",
    ),
}

_ERD_PREFIX = "example-robot-data:"
_SCENES_DIR = Path(__file__).resolve().parent / "scenes"

_NAMED_COLORS: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.1, 0.1, 1.0),
    "green": (0.1, 0.7, 0.1, 1.0),
    "blue": (0.1, 0.2, 0.85, 1.0),
    "yellow": (0.9, 0.85, 0.1, 1.0),
    "white": (1.0, 1.0, 1.0, 1.0),
    "black": (0.05, 0.05, 0.05, 1.0),
    "gray": (0.5, 0.5, 0.5, 1.0),
    "grey": (0.5, 0.5, 0.5, 1.0),
    "brown": (0.55, 0.35, 0.2, 1.0),
    "wood": (0.72, 0.55, 0.35, 1.0),
}


# --------------------------------------------------------------------------- errors


#: Largest scene file read (bytes); larger files are a SceneError.
MAX_SCENE_BYTES = 4 * 1024 * 1024
#: Largest URDF or SRDF file a scene may name (bytes).
MAX_URDF_BYTES = 16 * 1024 * 1024
#: Largest mesh file a scene may name (bytes).
MAX_MESH_BYTES = 64 * 1024 * 1024
#: Deepest nesting of YAML collections accepted in a scene.
MAX_YAML_DEPTH = 32

_short_repr = reprlib.Repr()
_short_repr.maxstring = 60
_short_repr.maxother = 60
_short_repr.maxlong = 40


def _r(v: Any) -> str:
    """A bounded repr for error messages (huge or deeply nested values stay short)."""
    try:
        return _short_repr.repr(v)
    except (RecursionError, ValueError):
        return f"<{type(v).__name__}>"


class FileRefused(Exception):
    """A scene names a file outside the places this reader may read (see ``allow``)."""


class SceneError(ValueError):
    """A scene file (or scene specification) is invalid.

    ``filename`` is the scene file, ``key`` the dotted path of the offending
    entry (``frames[2].geometry.size``; ``""`` for the file as a whole) and
    ``message`` says what is wrong and what is expected.
    """

    def __init__(self, filename: str, key: str, message: str):
        self.filename = filename
        self.key = key
        self.message = message
        where = f"{filename}: {key}" if key else filename
        super().__init__(f"{where}: {message}")


class ConfigurationError(ValueError):
    """A configuration names unknown variables or has the wrong shape."""


class ReparentError(ValueError):
    """A reparent names an unknown frame or parent, a fixed frame, or makes a cycle."""


# --------------------------------------------------------------------------- poses


def pose_to_xyzquat(pose: pin.SE3) -> tuple[float, ...]:
    """``(x, y, z, qx, qy, qz, qw)`` of an SE3, as plain floats (hashable)."""
    return tuple(float(v) for v in pin.SE3ToXYZQUAT(pose))


def xyzquat_to_pose(v: Sequence[float]) -> pin.SE3:
    """The SE3 of ``(x, y, z, qx, qy, qz, qw)``."""
    return pin.XYZQUATToSE3(np.asarray(v, dtype=np.float64))


_IDENTITY_XYZQUAT = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


# --------------------------------------------------------------------------- specs


@dataclass(frozen=True)
class GeometrySpec:
    """Collision geometry of an environment frame, centred on the frame origin.

    ``kind`` is ``box`` (``size`` = full edge lengths x, y, z), ``cylinder``
    (``radius``, ``length`` along the frame's z axis), ``sphere`` (``radius``)
    or ``mesh`` (``mesh`` = absolute file path, ``scale`` per axis).
    ``color`` is RGBA in [0, 1].
    """

    kind: str
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None
    mesh: str | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)

    def make_shape(self) -> coal.CollisionGeometry:
        """A new coal collision geometry for this spec."""
        if self.kind == "box":
            assert self.size is not None
            return coal.Box(*self.size)
        if self.kind == "cylinder":
            assert self.radius is not None and self.length is not None
            return coal.Cylinder(self.radius, self.length)
        if self.kind == "sphere":
            assert self.radius is not None
            return coal.Sphere(self.radius)
        if self.kind == "mesh":
            assert self.mesh is not None
            loader = coal.MeshLoader()
            return loader.load(self.mesh, np.asarray(self.scale, dtype=np.float64))
        raise ValueError(f"unknown geometry kind {self.kind!r}")  # pragma: no cover


@dataclass(frozen=True)
class FrameSpec:
    """One environment frame of a scene file.

    ``pose`` is the pose in ``parent`` as ``(x, y, z, qx, qy, qz, qw)``;
    ``parent`` is ``world``, a robot frame (link) name or another frame's name.
    """

    name: str
    parent: str
    pose: tuple[float, ...] = _IDENTITY_XYZQUAT
    geometry: GeometrySpec | None = None
    types: frozenset[str] = frozenset()
    index: int = 0  # position in the scene file's ``frames`` list

    @property
    def moveable(self) -> bool:
        return "moveable" in self.types


@dataclass(frozen=True)
class RobotSpec:
    """The robot of a scene file, with paths already resolved to files."""

    urdf: str
    srdf: str | None
    group: tuple[str, ...]
    end_effector: str
    gripper_links: tuple[str, ...]
    configurations: Mapping[str, Mapping[str, float]]
    start: str
    source: str = ""  # the ``robot.urdf`` text as written
    #: ``robot.limits`` as written: ``{"acceleration": v | {JOINT: v}, "jerk": ...}``
    #: (keys absent when not given; the defaults live in :mod:`tmkit_planner.limits`).
    limits: Mapping[str, float | Mapping[str, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class SceneSpec:
    """A parsed (not yet built) scene file."""

    name: str
    filename: str
    robot: RobotSpec
    frames: tuple[FrameSpec, ...]
    allowed_collisions: tuple[tuple[str, str], ...] = ()
    contact_tolerance: float = DEFAULT_CONTACT_TOLERANCE
    description: str = ""


# --------------------------------------------------------------------------- paths


def example_robot_data_share() -> Path:
    """The ``share`` directory holding ``example-robot-data`` (the cmeel prefix).

    Searched in the interpreter's site-packages directories; raises
    ``FileNotFoundError`` when example-robot-data is not installed.
    """
    candidates: list[str] = []
    for key in ("purelib", "platlib"):
        p = sysconfig.get_paths().get(key)
        if p:
            candidates.append(p)
    try:
        candidates.extend(site.getsitepackages())
    except AttributeError:  # pragma: no cover - virtualenv without site.getsitepackages
        pass
    spec = importlib.util.find_spec("pinocchio")
    if spec is not None and spec.origin:
        candidates.append(str(Path(spec.origin).resolve().parents[1]))
    candidates.extend(p for p in sys.path if p)
    for c in candidates:
        share = Path(c) / "cmeel.prefix" / "share"
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    raise FileNotFoundError(
        "example-robot-data is not installed (no cmeel.prefix/share/example-robot-data "
        "in site-packages); install the 'example-robot-data' package"
    )


def package_dirs() -> list[str]:
    """Directories searched for ``package://NAME/...`` URIs.

    The example-robot-data share directory (when installed), then the ``share``
    directory of every prefix on ``AMENT_PREFIX_PATH`` and every entry of
    ``ROS_PACKAGE_PATH``.
    """
    dirs: list[str] = []
    with contextlib.suppress(FileNotFoundError):
        dirs.append(str(example_robot_data_share()))
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(os.path.join(prefix, "share"))
    for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if p:
            dirs.append(p)
    return dirs


def _resolve_uri(uri: str, base_dir: Path, allow=None) -> Path | None:
    """File path of a plain path (relative to ``base_dir``) or ``package://`` URI.

    ``allow(path) -> bool``, when given, is asked before anything about a path is
    looked at: a plain path it refuses raises :class:`FileRefused`; package
    directories it refuses are skipped, so "not found" says nothing about them.
    """
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for d in package_dirs():
            p = Path(d) / rest
            if allow is not None and not allow(p):
                continue
            if p.exists():
                return p
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    p = Path(os.path.expanduser(uri)) if allow is None else Path(uri)
    if not p.is_absolute():
        p = base_dir / p
    if allow is not None and not allow(p):
        raise FileRefused(uri)
    return p if p.exists() else None


def _check_file_size(ctx: _Ctx, path: Path, key: str, limit: int, what: str) -> None:
    try:
        st = path.stat()
    except OSError as e:
        raise ctx.err(key, f"cannot read the {what}: {e.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ctx.err(key, f"the {what} is not a regular file")
    if st.st_size > limit:
        raise ctx.err(key, f"the {what} has {st.st_size} bytes, more than the maximum of {limit}")


def bundled_scenes() -> list[str]:
    """Names of the scenes shipped in ``tmkit_planner/scenes``."""
    return sorted(p.stem for p in _SCENES_DIR.glob("*.yaml"))


def resolve_scene(name_or_path: str | os.PathLike[str]) -> Path:
    """The scene file for a bundled scene name (``panda_blocks``) or a path.

    A string naming an existing file is that file; otherwise a bundled scene of
    that name (with or without ``.yaml``).  Raises :class:`SceneError`.
    """
    s = os.fspath(name_or_path)
    p = Path(s)
    if p.is_file():
        return p
    stem = s[:-5] if s.endswith(".yaml") else s
    if os.sep not in stem and "/" not in stem:
        bundled = _SCENES_DIR / f"{stem}.yaml"
        if bundled.is_file():
            return bundled
    raise SceneError(
        s,
        "",
        f"no such scene file, and no bundled scene of that name (bundled: {', '.join(bundled_scenes())})",
    )


# --------------------------------------------------------------------------- YAML


#: The one answer to a file a request may not read (whether or not it exists).
REFUSED_MESSAGE = "this file is outside the directories the planner may read (parameter 'allowed_roots')"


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
            None, None, f"integer too large: {_r(node.value)}", node.start_mark
        ) from None


_UniqueKeyLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in out:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


class _Ctx:
    """Error helper bound to one scene file."""

    def __init__(self, filename: str, base_dir: Path, allow=None):
        self.filename = filename
        self.base_dir = base_dir
        self.allow = allow

    def resolve(self, uri: str, key: str) -> Path | None:
        try:
            return _resolve_uri(uri, self.base_dir, self.allow)
        except FileRefused:
            raise self.err(key, REFUSED_MESSAGE) from None

    def err(self, key: str, message: str) -> SceneError:
        return SceneError(self.filename, key, message)

    def mapping(self, value: Any, key: str, allowed: Iterable[str], required: Iterable[str] = ()) -> dict:
        if not isinstance(value, dict):
            raise self.err(key, f"expected a mapping, got {_type_name(value)}")
        allowed = list(allowed)
        for k in value:
            if not isinstance(k, str):
                raise self.err(key, f"keys must be strings, got {_r(k)}")
            if k not in allowed:
                raise self.err(_join(key, k), f"unknown key; expected one of: {', '.join(allowed)}")
        for r in required:
            if r not in value:
                raise self.err(_join(key, r), "missing required key")
        return value

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.err(key, f"expected a non-empty string, got {_r(value)}")
        if any(c.isspace() for c in value) or "#" in value:
            raise self.err(key, f"name {_r(value)} must not contain blanks or '#'")
        return value

    def number(self, value: Any, key: str) -> float:
        if not _is_finite(value):
            raise self.err(key, f"expected a finite number, got {_r(value)}")
        return float(value)

    def numbers(self, value: Any, key: str, n: int, what: str) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != n or any(not _is_finite(v) for v in value):
            raise self.err(key, f"{what} needs {n} numbers, got {_r(value)}")
        return tuple(float(v) for v in value)

    def string_list(self, value: Any, key: str) -> list[str]:
        if not isinstance(value, (list, tuple)):
            raise self.err(key, f"expected a list of names, got {_type_name(value)}")
        return [self.string(v, f"{key}[{i}]") for i, v in enumerate(value)]


def _is_finite(v: Any) -> bool:
    """A finite number, ints too large for a float included as not finite."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def _type_name(v: Any) -> str:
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


def parse_scene_text(
    text: str, filename: str = "<scene>", base_dir: str | os.PathLike[str] | None = None, allow=None
) -> SceneSpec:
    """Parse scene YAML text exactly as a scene file is parsed (see :func:`parse_scene_dict`)."""
    return parse_scene_dict(load_yaml(text, filename), filename=filename, base_dir=base_dir, allow=allow)


def parse_scene_file(path: str | os.PathLike[str]) -> SceneSpec:
    """Read and validate a scene file (see :func:`parse_scene_dict`)."""
    p = Path(os.fspath(path))
    fname = os.fspath(path)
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
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise SceneError(fname, "", f"not UTF-8 text (line {line})") from None
    data_ = load_yaml(text, fname)
    return parse_scene_dict(data_, filename=fname, base_dir=p.resolve().parent, default_name=p.stem)


_TOP_KEYS = ("name", "description", "robot", "frames", "allowed_collisions", "contact_tolerance")
_ROBOT_KEYS = ("urdf", "srdf", "group", "end_effector", "gripper_links", "configurations", "start", "limits")
#: Keys of ``robot.limits`` and the unit of each.
_LIMIT_KEYS = {"acceleration": "rad/s^2 or m/s^2", "jerk": "rad/s^3 or m/s^3"}
_FRAME_KEYS = ("name", "parent", "pose", "geometry", "types")
_POSE_KEYS = ("translation", "rpy", "quaternion")
_GEOM_KEYS = {
    "box": ("type", "size", "color"),
    "cylinder": ("type", "radius", "length", "color"),
    "sphere": ("type", "radius", "color"),
    "mesh": ("type", "file", "scale", "color"),
}


def parse_scene_dict(
    data: Any,
    filename: str = "<scene>",
    base_dir: str | os.PathLike[str] | None = None,
    default_name: str = "scene",
    allow=None,
) -> SceneSpec:
    """Validate the loaded YAML of a scene file and resolve its file references.

    Checks keys, types, shapes, frame names and the frame tree (missing
    parents, cycles).  Checks that need the robot model (joint and link names)
    happen in :meth:`SceneModel.from_spec`.  Raises :class:`SceneError`.

    ``allow(path) -> bool``, when given, decides which files (URDF, SRDF, meshes)
    the scene may name; any other is refused with :data:`REFUSED_MESSAGE`, before
    its existence is looked at.
    """
    ctx = _Ctx(filename, Path(base_dir) if base_dir is not None else Path.cwd(), allow)
    top = ctx.mapping(data, "", _TOP_KEYS, required=("robot",))
    name = ctx.string(top["name"], "name") if "name" in top else default_name
    description = top.get("description", "")
    if not isinstance(description, str):
        raise ctx.err("description", "expected a string")
    robot = _parse_robot(ctx, top["robot"])
    tol = DEFAULT_CONTACT_TOLERANCE
    if "contact_tolerance" in top:
        tol = ctx.number(top["contact_tolerance"], "contact_tolerance")
        if tol < 0:
            raise ctx.err("contact_tolerance", f"must be >= 0 (metres), got {tol}")
    frames_raw = top.get("frames", [])
    if frames_raw is None:
        frames_raw = []
    if not isinstance(frames_raw, list):
        raise ctx.err("frames", f"expected a list of frames, got {_type_name(frames_raw)}")
    frames = tuple(_parse_frame(ctx, f, i) for i, f in enumerate(frames_raw))
    seen: dict[str, int] = {}
    for f in frames:
        if f.name == WORLD:
            raise ctx.err(f"frames[{f.index}].name", f"{WORLD!r} is the root frame and cannot be redefined")
        if f.name in seen:
            raise ctx.err(f"frames[{f.index}].name", f"duplicate frame name {f.name!r} (also frames[{seen[f.name]}])")
        seen[f.name] = f.index
    _check_tree(ctx, frames)
    allowed: list[tuple[str, str]] = []
    ac = top.get("allowed_collisions", [])
    if ac is None:
        ac = []
    if not isinstance(ac, list):
        raise ctx.err("allowed_collisions", "expected a list of [NAME, NAME] pairs")
    for i, pair in enumerate(ac):
        key = f"allowed_collisions[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise ctx.err(key, f"expected a pair [NAME, NAME], got {_r(pair)}")
        a = ctx.string(pair[0], f"{key}[0]")
        b = ctx.string(pair[1], f"{key}[1]")
        if a == b:
            raise ctx.err(key, f"a pair needs two different names, got {a!r} twice")
        allowed.append((a, b))
    return SceneSpec(
        name=name,
        filename=filename,
        robot=robot,
        frames=frames,
        allowed_collisions=tuple(allowed),
        contact_tolerance=tol,
        description=description,
    )


def _parse_robot(ctx: _Ctx, raw: Any) -> RobotSpec:
    r = ctx.mapping(raw, "robot", _ROBOT_KEYS, required=("urdf", "group", "end_effector", "configurations", "start"))
    urdf_text = r["urdf"]
    if not isinstance(urdf_text, str) or not urdf_text:
        raise ctx.err("robot.urdf", "expected a path, package:// URI or example-robot-data:NAME")
    srdf: str | None = None
    if urdf_text.startswith(_ERD_PREFIX):
        short = urdf_text[len(_ERD_PREFIX) :]
        try:
            robots = example_robot_data_share() / "example-robot-data" / "robots"
        except FileNotFoundError as e:
            raise ctx.err("robot.urdf", str(e)) from None
        if short in EXAMPLE_ROBOT_DATA_ROBOTS:
            u, s = EXAMPLE_ROBOT_DATA_ROBOTS[short]
            urdf_path = robots / u
            srdf = str(robots / s) if s else None
        elif "/" in short:
            urdf_path = robots / short
        else:
            raise ctx.err(
                "robot.urdf",
                f"unknown example-robot-data robot {short!r}; known: "
                f"{', '.join(sorted(EXAMPLE_ROBOT_DATA_ROBOTS))} (or give a path under robots/, "
                "e.g. example-robot-data:ur_description/urdf/ur5_robot.urdf)",
            )
        if not urdf_path.is_file():
            raise ctx.err("robot.urdf", f"no such file in example-robot-data: {urdf_path}")
        urdf = str(urdf_path)
    else:
        found = ctx.resolve(urdf_text, "robot.urdf")
        if found is None:
            raise ctx.err("robot.urdf", f"URDF file not found: {_r(urdf_text)}")
        urdf = str(found)
    if ctx.allow is not None and not ctx.allow(Path(urdf)):
        raise ctx.err("robot.urdf", REFUSED_MESSAGE)
    _check_file_size(ctx, Path(urdf), "robot.urdf", MAX_URDF_BYTES, "URDF")
    if "srdf" in r:
        if r["srdf"] is None:
            srdf = None  # explicitly no SRDF, even for a short form
        else:
            if not isinstance(r["srdf"], str) or not r["srdf"]:
                raise ctx.err("robot.srdf", "expected a path or package:// URI (or null for none)")
            if r["srdf"].startswith(_ERD_PREFIX):
                p: Path | None = (
                    example_robot_data_share() / "example-robot-data" / "robots" / r["srdf"][len(_ERD_PREFIX) :]
                )
                if not p.is_file():  # type: ignore[union-attr]
                    p = None
            else:
                p = ctx.resolve(r["srdf"], "robot.srdf")
            if p is None:
                raise ctx.err("robot.srdf", f"SRDF file not found: {_r(r['srdf'])}")
            srdf = str(p)
    if srdf is not None:
        if ctx.allow is not None and not ctx.allow(Path(srdf)):
            raise ctx.err("robot.srdf", REFUSED_MESSAGE)
        _check_file_size(ctx, Path(srdf), "robot.srdf", MAX_URDF_BYTES, "SRDF")
    group = ctx.string_list(r["group"], "robot.group")
    if not group:
        raise ctx.err("robot.group", "the planning group needs at least one joint")
    if len(set(group)) != len(group):
        dup = next(g for g in group if group.count(g) > 1)
        raise ctx.err("robot.group", f"joint {dup!r} listed twice")
    ee = ctx.string(r["end_effector"], "robot.end_effector")
    gripper = ctx.string_list(r.get("gripper_links", []) or [], "robot.gripper_links")
    confs_raw = r["configurations"]
    if not isinstance(confs_raw, dict) or not confs_raw:
        raise ctx.err("robot.configurations", "expected a mapping of NAME: {JOINT: VALUE, ...}")
    confs: dict[str, dict[str, float]] = {}
    for cname, values in confs_raw.items():
        key = f"robot.configurations.{cname}"
        ctx.string(cname, key)
        if not isinstance(values, dict) or not values:
            raise ctx.err(key, "expected a mapping JOINT: VALUE")
        confs[cname] = {ctx.string(j, key): ctx.number(v, f"{key}.{j}") for j, v in values.items()}
    start = ctx.string(r["start"], "robot.start")
    if start not in confs:
        raise ctx.err("robot.start", f"no configuration named {start!r}; defined: {', '.join(confs)}")
    limits = _parse_limits(ctx, r["limits"]) if "limits" in r else {}
    return RobotSpec(
        urdf=urdf,
        srdf=srdf,
        group=tuple(group),
        end_effector=ee,
        gripper_links=tuple(gripper),
        configurations=confs,
        start=start,
        source=urdf_text,
        limits=limits,
    )


def _limit_value(ctx: _Ctx, raw: Any, key: str, what: str) -> float:
    if not _is_finite(raw) or raw <= 0:
        raise ctx.err(key, f"{what} limit must be a positive, finite number ({_LIMIT_KEYS[what]}), got {_r(raw)}")
    return float(raw)


def _parse_limits(ctx: _Ctx, raw: Any) -> dict[str, float | dict[str, float]]:
    """``robot.limits``: acceleration and jerk, each one number or ``{JOINT: number}``.

    Joint names are checked against the robot in :meth:`SceneModel.from_spec`.
    """
    m = ctx.mapping(raw, "robot.limits", _LIMIT_KEYS)
    out: dict[str, float | dict[str, float]] = {}
    for what, value in m.items():
        key = f"robot.limits.{what}"
        if isinstance(value, dict):
            if not value:
                raise ctx.err(key, f"expected a number or a mapping JOINT: {what.upper()}, got an empty mapping")
            out[what] = {ctx.string(j, key): _limit_value(ctx, v, f"{key}.{j}", what) for j, v in value.items()}
        else:
            out[what] = _limit_value(ctx, value, key, what)
    return out


def _parse_pose(ctx: _Ctx, raw: Any, key: str) -> tuple[float, ...]:
    if raw is None:
        return _IDENTITY_XYZQUAT
    p = ctx.mapping(raw, key, _POSE_KEYS)
    t = ctx.numbers(p["translation"], f"{key}.translation", 3, "translation") if "translation" in p else (0.0, 0.0, 0.0)
    if "rpy" in p and "quaternion" in p:
        raise ctx.err(key, "give either rpy or quaternion, not both")
    if "rpy" in p:
        rpy = ctx.numbers(p["rpy"], f"{key}.rpy", 3, "rpy (roll, pitch, yaw in radians)")
        rot = pin.rpy.rpyToMatrix(*rpy)
    elif "quaternion" in p:
        qx, qy, qz, qw = ctx.numbers(p["quaternion"], f"{key}.quaternion", 4, "quaternion (x, y, z, w)")
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if abs(norm - 1.0) > 1e-3:
            raise ctx.err(f"{key}.quaternion", f"quaternion (x, y, z, w) must have unit norm, got norm {norm:.6g}")
        rot = pin.Quaternion(qw / norm, qx / norm, qy / norm, qz / norm).toRotationMatrix()
    else:
        rot = np.eye(3)
    return pose_to_xyzquat(pin.SE3(rot, np.asarray(t)))


def _parse_color(ctx: _Ctx, raw: Any, key: str) -> tuple[float, float, float, float]:
    if isinstance(raw, str):
        if raw not in _NAMED_COLORS:
            raise ctx.err(
                key, f"unknown color name {_r(raw)}; use [r, g, b(, a)] in 0..1 or one of {', '.join(_NAMED_COLORS)}"
            )
        return _NAMED_COLORS[raw]
    if isinstance(raw, (list, tuple)) and len(raw) in (3, 4):
        vals = ctx.numbers(raw, key, len(raw), "color")
        if all(0.0 <= v <= 1.0 for v in vals):
            return (*vals, 1.0) if len(vals) == 3 else vals  # type: ignore[return-value]
    raise ctx.err(key, f"color needs [r, g, b] or [r, g, b, a] in 0..1 or a color name, got {_r(raw)}")


def _positive(ctx: _Ctx, raw: Any, key: str, what: str) -> float:
    if not _is_finite(raw) or raw <= 0:
        raise ctx.err(key, f"{what} needs a positive number, got {_r(raw)}")
    return float(raw)


def _parse_geometry(ctx: _Ctx, raw: Any, key: str) -> GeometrySpec:
    if not isinstance(raw, dict):
        raise ctx.err(key, f"expected a mapping with 'type', got {_type_name(raw)}")
    kind = raw.get("type")
    if kind not in _GEOM_KEYS:
        raise ctx.err(f"{key}.type", f"unknown geometry type {_r(kind)}; expected one of: {', '.join(_GEOM_KEYS)}")
    ctx.mapping(raw, key, _GEOM_KEYS[kind])
    color = _parse_color(ctx, raw["color"], f"{key}.color") if "color" in raw else (0.7, 0.7, 0.7, 1.0)
    if kind == "box":
        size = raw.get("size")
        if not isinstance(size, (list, tuple)) or len(size) != 3 or any(not _is_finite(v) or v <= 0 for v in size):
            raise ctx.err(f"{key}.size", f"box size needs 3 positive numbers, got {_r(size)}")
        return GeometrySpec("box", size=tuple(float(v) for v in size), color=color)  # type: ignore[arg-type]
    if kind == "cylinder":
        return GeometrySpec(
            "cylinder",
            radius=_positive(ctx, raw.get("radius"), f"{key}.radius", "cylinder radius"),
            length=_positive(ctx, raw.get("length"), f"{key}.length", "cylinder length"),
            color=color,
        )
    if kind == "sphere":
        return GeometrySpec(
            "sphere", radius=_positive(ctx, raw.get("radius"), f"{key}.radius", "sphere radius"), color=color
        )
    # mesh
    f = raw.get("file")
    if not isinstance(f, str) or not f:
        raise ctx.err(f"{key}.file", "mesh needs a file path or package:// URI")
    path = ctx.resolve(f, f"{key}.file")
    if path is None:
        raise ctx.err(f"{key}.file", f"mesh file not found: {_r(f)}")
    _check_file_size(ctx, path, f"{key}.file", MAX_MESH_BYTES, "mesh file")
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    if "scale" in raw:
        s = raw["scale"]
        if _is_finite(s):
            s = [s, s, s]
        if not isinstance(s, (list, tuple)) or len(s) != 3 or any(not _is_finite(v) or v <= 0 for v in s):
            raise ctx.err(f"{key}.scale", f"mesh scale needs 1 or 3 positive numbers, got {_r(raw['scale'])}")
        scale = tuple(float(v) for v in s)  # type: ignore[assignment]
    return GeometrySpec("mesh", mesh=str(path), scale=scale, color=color)


def _parse_frame(ctx: _Ctx, raw: Any, i: int) -> FrameSpec:
    key = f"frames[{i}]"
    f = ctx.mapping(raw, key, _FRAME_KEYS, required=("name", "parent"))
    name = ctx.string(f["name"], f"{key}.name")
    parent = ctx.string(f["parent"], f"{key}.parent")
    pose = _parse_pose(ctx, f.get("pose"), f"{key}.pose")
    geometry = _parse_geometry(ctx, f["geometry"], f"{key}.geometry") if f.get("geometry") is not None else None
    types = ctx.string_list(f.get("types", []) or [], f"{key}.types")
    for j, t in enumerate(types):
        if t not in FRAME_TYPES:
            raise ctx.err(
                f"{key}.types[{j}]", f"unknown frame type {_r(t)}; expected one of: {', '.join(sorted(FRAME_TYPES))}"
            )
    return FrameSpec(name=name, parent=parent, pose=pose, geometry=geometry, types=frozenset(types), index=i)


def _check_tree(ctx: _Ctx, frames: Sequence[FrameSpec]) -> None:
    """Cycles among environment frames (parents outside the list are robot frames, checked later)."""
    by_name = {f.name: f for f in frames}
    for f in frames:
        seen = [f.name]
        cur = f.parent
        while cur in by_name:
            if cur in seen:
                cycle = " -> ".join([*seen[seen.index(cur) :], cur])
                raise ctx.err(f"frames[{f.index}].parent", f"frame tree has a cycle: {cycle}")
            seen.append(cur)
            cur = by_name[cur].parent


# --------------------------------------------------------------------------- state


@dataclass(frozen=True)
class SceneState:
    """The scene-graph state: each environment frame's parent and pose in it.

    A small immutable, hashable value; a planner branches it by keeping old
    states around.  ``names``/``parents``/``poses`` are aligned (scene-file
    frame order); poses are ``(x, y, z, qx, qy, qz, qw)`` in the parent frame.
    ``grasped_from`` maps each object currently held by the robot to the frame
    it was taken from (its support at the moment of the grasp), which it may
    keep touching until it is placed.
    """

    names: tuple[str, ...]
    parents: tuple[str, ...]
    poses: tuple[tuple[float, ...], ...]
    grasped_from: tuple[tuple[str, str], ...] = ()

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no environment frame {name!r}") from None

    def parent(self, name: str) -> str:
        """Current parent of environment frame ``name``."""
        return self.parents[self.index(name)]

    def pose(self, name: str) -> pin.SE3:
        """Pose of environment frame ``name`` in its current parent."""
        return xyzquat_to_pose(self.poses[self.index(name)])

    def held_from(self, name: str) -> str | None:
        """The frame ``name`` was grasped from, or None when it is not held."""
        for obj, src in self.grasped_from:
            if obj == name:
                return src
        return None

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """``{frame: {"parent": ..., "pose": [x, y, z, qx, qy, qz, qw]}}``."""
        return {n: {"parent": p, "pose": list(x)} for n, p, x in zip(self.names, self.parents, self.poses, strict=True)}

    def with_parent(
        self,
        name: str,
        parent: str,
        pose_in_parent: pin.SE3 | Sequence[float],
        grasped_from: str | None = None,
    ) -> SceneState:
        """A copy with ``name`` under ``parent`` at ``pose_in_parent``.

        ``grasped_from`` records the support of a newly held object (None: the
        object is not held any more, e.g. placed).  No validation here; use
        :meth:`SceneModel.check_reparent` / :meth:`Checker.reparent`.
        """
        i = self.index(name)
        xq = (
            pose_to_xyzquat(pose_in_parent)
            if isinstance(pose_in_parent, pin.SE3)
            else tuple(float(v) for v in pose_in_parent)
        )
        parents = list(self.parents)
        poses = list(self.poses)
        parents[i] = parent
        poses[i] = xq
        grasps = tuple((o, s) for o, s in self.grasped_from if o != name)
        if grasped_from is not None:
            grasps = (*grasps, (name, grasped_from))
        return replace(self, parents=tuple(parents), poses=tuple(poses), grasped_from=grasps)


# --------------------------------------------------------------------------- model


def _parse_mimics(urdf_path: str) -> dict[str, tuple[str, float, float]]:
    """``{joint: (master, multiplier, offset)}`` from a URDF's ``<mimic>`` tags."""
    out: dict[str, tuple[str, float, float]] = {}
    root = ET.parse(urdf_path).getroot()
    for j in root.iter("joint"):
        m = j.find("mimic")
        if m is not None and j.get("name") and m.get("joint"):
            out[j.get("name")] = (m.get("joint"), float(m.get("multiplier", 1.0)), float(m.get("offset", 0.0)))  # type: ignore[index]
    return out


@dataclass(frozen=True)
class _Mimic:
    index: int
    master: int
    multiplier: float
    offset: float


class SceneModel:
    """The immutable model of a scene: robot, environment, collision pairs.

    Build it once (:func:`load_scene` or :meth:`from_spec`) and share it; all
    queries go through a per-caller :class:`tmkit_planner.checker.Checker`.

    Configurations are numpy vectors of length :attr:`nq` in model order
    (:attr:`joint_names`); only one-dof joints (revolute, prismatic) are
    supported.  Mimic joints (URDF ``<mimic>``) are part of the vector and are
    filled from their master by :meth:`q_from_dict` / :meth:`motion_states`
    whenever a caller does not give them.

    Attributes (read-only by convention): ``spec``, ``name``, ``filename``,
    ``model`` (pinocchio.Model), ``geometry_model`` (the template
    pinocchio.GeometryModel, copied by each Checker), ``joint_names``,
    ``lower``/``upper`` (position limits), ``group``, ``end_effector``,
    ``gripper_links``, ``configurations``, ``start_q``, ``frames`` (env
    :class:`FrameSpec` by name), ``initial_state``, ``contact_tolerance``.
    """

    def __init__(self, spec: SceneSpec):
        self.spec = spec
        self.name = spec.name
        self.filename = spec.filename
        self.contact_tolerance = spec.contact_tolerance
        fname = spec.filename
        rs = spec.robot
        try:
            model, gmodel = pin.buildModelsFromUrdf(
                rs.urdf, package_dirs=package_dirs(), geometry_types=pin.GeometryType.COLLISION
            )
        except (ValueError, RuntimeError, OSError) as e:
            raise SceneError(fname, "robot.urdf", f"cannot load URDF {rs.urdf}: {e}") from None
        self.model: pin.Model = model
        for j in range(1, model.njoints):
            if model.nqs[j] != 1 or model.nvs[j] != 1:
                raise SceneError(
                    fname,
                    "robot.urdf",
                    f"joint {model.names[j]!r} has {model.nqs[j]} position variables; only one-dof "
                    "joints (revolute, prismatic) are supported",
                )
        self.nq: int = model.nq
        self.joint_names: tuple[str, ...] = tuple(model.names[j] for j in range(1, model.njoints))
        self._jidx: dict[str, int] = {n: model.idx_qs[j] for j, n in enumerate(model.names) if j > 0}
        lower = np.array(model.lowerPositionLimit, dtype=np.float64)
        upper = np.array(model.upperPositionLimit, dtype=np.float64)
        lower.flags.writeable = False
        upper.flags.writeable = False
        self.lower = lower
        self.upper = upper

        mimics: list[_Mimic] = []
        for j, (master, mult, off) in _parse_mimics(rs.urdf).items():
            if j in self._jidx and master in self._jidx:
                mimics.append(_Mimic(self._jidx[j], self._jidx[master], mult, off))
        self.mimics: tuple[_Mimic, ...] = tuple(mimics)
        self._mimic_names = frozenset(self.joint_names[m.index] for m in mimics)

        # robot frames and the planning group
        self._robot_frames: dict[str, int] = {}
        for i, f in enumerate(model.frames):
            self._robot_frames.setdefault(f.name, i)
        self._robot_frames[WORLD] = 0
        for i, g in enumerate(rs.group):
            if g not in self._jidx:
                raise SceneError(
                    fname, f"robot.group[{i}]", f"unknown joint {g!r}; robot joints: {', '.join(self.joint_names)}"
                )
        self.group: tuple[str, ...] = rs.group
        gi = np.array([self._jidx[g] for g in rs.group], dtype=np.intp)
        gi.flags.writeable = False
        self.group_indices = gi
        if rs.end_effector not in self._robot_frames or rs.end_effector == WORLD:
            raise SceneError(fname, "robot.end_effector", f"unknown robot frame {rs.end_effector!r}")
        self.end_effector: str = rs.end_effector
        link_names = {model.frames[g.parentFrame].name for g in gmodel.geometryObjects}
        body_names = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
        for i, ln in enumerate(rs.gripper_links):
            if ln not in body_names:
                raise SceneError(fname, f"robot.gripper_links[{i}]", f"unknown robot link {ln!r}")
        self.gripper_links: frozenset[str] = frozenset(rs.gripper_links)
        for what, value in rs.limits.items():
            if isinstance(value, Mapping):
                for j in value:
                    if j not in self._jidx:
                        raise SceneError(
                            fname,
                            f"robot.limits.{what}.{j}",
                            f"unknown joint {j!r}; robot joints: {', '.join(self.joint_names)}",
                        )

        # named configurations
        confs: dict[str, np.ndarray] = {}
        for cname, values in rs.configurations.items():
            key = f"robot.configurations.{cname}"
            unknown = [j for j in values if j not in self._jidx]
            if unknown:
                raise SceneError(
                    fname,
                    f"{key}.{unknown[0]}",
                    f"unknown joint {unknown[0]!r}; robot joints: {', '.join(self.joint_names)}",
                )
            missing = [j for j in self.joint_names if j not in values and j not in self._mimic_names]
            if missing:
                raise SceneError(fname, key, f"missing joints: {', '.join(missing)} (every joint needs a value)")
            q = self.q_from_dict(values, base=np.zeros(self.nq))
            for j, v in values.items():
                k = self._jidx[j]
                if not (self.lower[k] - 1e-9 <= v <= self.upper[k] + 1e-9):
                    raise SceneError(
                        fname,
                        f"{key}.{j}",
                        f"value {v:g} outside the joint limits [{self.lower[k]:g}, {self.upper[k]:g}]",
                    )
            q.flags.writeable = False
            confs[cname] = q
        self.configurations: Mapping[str, np.ndarray] = confs
        self.start_q: np.ndarray = confs[rs.start]

        # environment frames
        self.frames: dict[str, FrameSpec] = {f.name: f for f in spec.frames}
        for f in spec.frames:
            if f.name in self._robot_frames:
                raise SceneError(fname, f"frames[{f.index}].name", f"{f.name!r} is already a robot frame")
            if f.parent not in self.frames and f.parent not in self._robot_frames:
                raise SceneError(
                    fname,
                    f"frames[{f.index}].parent",
                    f"unknown parent {f.parent!r}: not 'world', a robot link or another frame",
                )
        self.initial_state = SceneState(
            names=tuple(f.name for f in spec.frames),
            parents=tuple(f.parent for f in spec.frames),
            poses=tuple(f.pose for f in spec.frames),
        )

        # collision model: robot geometries (SRDF-filtered pairs) + environment objects
        n_robot = len(gmodel.geometryObjects)
        gmodel.addAllCollisionPairs()
        if rs.srdf is not None:
            try:
                pin.removeCollisionPairs(model, gmodel, rs.srdf)
            except (ValueError, RuntimeError, OSError) as e:
                raise SceneError(fname, "robot.srdf", f"cannot apply SRDF {rs.srdf}: {e}") from None
        self.n_robot_geometries = n_robot
        owners: list[str] = [model.frames[g.parentFrame].name for g in gmodel.geometryObjects]
        env_geom: dict[str, int] = {}
        for f in spec.frames:
            if f.geometry is None:
                continue
            try:
                shape = f.geometry.make_shape()
            except Exception as e:  # coal raises plain exceptions on unreadable meshes
                raise SceneError(fname, f"frames[{f.index}].geometry", f"cannot build geometry: {e}") from None
            go = pin.GeometryObject(f"env/{f.name}", 0, 0, pin.SE3.Identity(), shape)
            go.meshColor = np.asarray(f.geometry.color, dtype=np.float64)
            if f.geometry.mesh:
                go.meshPath = f.geometry.mesh
                go.meshScale = np.asarray(f.geometry.scale, dtype=np.float64)
            env_geom[f.name] = gmodel.addGeometryObject(go)
            owners.append(f.name)
        self.env_geometry: Mapping[str, int] = env_geom
        self.geometry_owner: tuple[str, ...] = tuple(owners)
        env_ids = list(env_geom.values())
        for a in env_ids:
            for b in range(gmodel.ngeoms):
                if b != a and not (b in env_ids and b > a):
                    gmodel.addCollisionPair(pin.CollisionPair(min(a, b), max(a, b)))

        # explicit allowed pairs are removed from the model altogether
        names_known = set(link_names) | body_names | set(self.frames)
        allowed: set[frozenset[str]] = set()
        for i, (a, b) in enumerate(spec.allowed_collisions):
            for j, n in enumerate((a, b)):
                if n not in names_known:
                    raise SceneError(fname, f"allowed_collisions[{i}][{j}]", f"unknown link or frame {n!r}")
            allowed.add(frozenset((a, b)))
        self.allowed_collisions: frozenset[frozenset[str]] = frozenset(allowed)
        if allowed:
            keep = [
                cp for cp in gmodel.collisionPairs if frozenset((owners[cp.first], owners[cp.second])) not in allowed
            ]
            gmodel.removeAllCollisionPairs()
            for cp in keep:
                gmodel.addCollisionPair(cp)
        self.geometry_model: pin.GeometryModel = gmodel
        self.pairs: tuple[tuple[int, int], ...] = tuple((cp.first, cp.second) for cp in gmodel.collisionPairs)
        self.pair_names: tuple[tuple[str, str], ...] = tuple((owners[a], owners[b]) for a, b in self.pairs)
        self.geometry_parent_joint: tuple[int, ...] = tuple(g.parentJoint for g in gmodel.geometryObjects)

    # -- construction

    @classmethod
    def from_spec(cls, spec: SceneSpec) -> SceneModel:
        """Build the model of a parsed scene.  Raises :class:`SceneError`."""
        return cls(spec)

    def __repr__(self) -> str:
        return (
            f"SceneModel({self.name!r}, nq={self.nq}, frames={len(self.frames)}, "
            f"geometries={self.geometry_model.ngeoms}, pairs={len(self.pairs)})"
        )

    # -- frames

    def is_robot_frame(self, name: str) -> bool:
        """True for ``world`` and every robot (Pinocchio) frame name."""
        return name in self._robot_frames

    def robot_frame_id(self, name: str) -> int:
        """Pinocchio frame index of a robot frame (``world`` is 0)."""
        try:
            return self._robot_frames[name]
        except KeyError:
            raise KeyError(f"no robot frame {name!r}") from None

    def has_frame(self, name: str) -> bool:
        """True for ``world``, robot frames and environment frames."""
        return name in self._robot_frames or name in self.frames

    def frames_of_type(self, type_: str) -> list[str]:
        """Environment frames with a type (``surface``, ``moveable``, ``stackable``)."""
        return [n for n, f in self.frames.items() if type_ in f.types]

    def check_reparent(self, state: SceneState, frame: str, new_parent: str) -> None:
        """Raise :class:`ReparentError` unless ``frame`` may move under ``new_parent``.

        ``frame`` must be a ``moveable`` environment frame; ``new_parent`` must
        be ``world``, a robot frame or an environment frame that is not
        ``frame`` itself nor (transitively) attached to it.
        """
        if frame not in self.frames:
            if self.is_robot_frame(frame):
                raise ReparentError(f"reparent: {frame!r} is a robot frame and cannot be reparented")
            raise ReparentError(f"reparent: unknown frame {frame!r}")
        if not self.frames[frame].moveable:
            raise ReparentError(f"reparent: frame {frame!r} is not moveable")
        if not self.has_frame(new_parent):
            raise ReparentError(f"reparent: unknown parent frame {new_parent!r}")
        cur = new_parent
        while cur in self.frames:
            if cur == frame:
                raise ReparentError(f"reparent: {frame!r} under {new_parent!r} would make a cycle")
            cur = state.parent(cur)

    # -- configurations

    def joint_index(self, name: str) -> int:
        """Index of joint ``name`` in the configuration vector."""
        try:
            return self._jidx[name]
        except KeyError:
            raise ConfigurationError(f"unknown joint {name!r}; robot joints: {', '.join(self.joint_names)}") from None

    def variable_indices(self, variables: Sequence[str]) -> np.ndarray:
        """Configuration-vector indices of joint names; unknown names are an error naming them all."""
        unknown = [v for v in variables if v not in self._jidx]
        if unknown:
            raise ConfigurationError(
                f"variables not in robot {self.spec.robot.source or self.name}: {', '.join(unknown)}"
            )
        return np.array([self._jidx[v] for v in variables], dtype=np.intp)

    def apply_mimics(self, q: np.ndarray, given: Iterable[int] = ()) -> np.ndarray:
        """Set mimic joints of ``q`` (in place, also returned) from their masters.

        Mimic joints whose index is in ``given`` keep their value.  ``q`` may be
        a single configuration or an array of them (last axis = joints).
        """
        given_set = set(int(i) for i in given)
        for m in self.mimics:
            if m.index not in given_set:
                q[..., m.index] = m.multiplier * q[..., m.master] + m.offset
        return q

    def q_from_dict(self, values: Mapping[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """The full configuration from ``{joint: value}``; unnamed joints keep ``base``.

        ``base`` defaults to :attr:`start_q`.  Mimic joints follow their master
        unless given.  Unknown names raise :class:`ConfigurationError`.
        """
        q = np.array(self.start_q if base is None else base, dtype=np.float64)
        if q.shape != (self.nq,):
            raise ConfigurationError(f"configuration needs {self.nq} values, got shape {q.shape}")
        idx = self.variable_indices(list(values))
        q[idx] = np.fromiter((float(v) for v in values.values()), dtype=np.float64, count=len(idx))
        return self.apply_mimics(q, idx)

    def q_to_dict(self, q: np.ndarray) -> dict[str, float]:
        """``{joint: value}`` of a full configuration."""
        q = self.check_q(q)
        return {n: float(q[self._jidx[n]]) for n in self.joint_names}

    def q_from_group(self, values: Sequence[float], base: np.ndarray | None = None) -> np.ndarray:
        """The full configuration from planning-group values (order of :attr:`group`)."""
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (len(self.group),):
            raise ConfigurationError(f"group {self.group} needs {len(self.group)} values, got shape {v.shape}")
        q = np.array(self.start_q if base is None else base, dtype=np.float64)
        q[self.group_indices] = v
        return self.apply_mimics(q, self.group_indices)

    def group_values(self, q: np.ndarray) -> np.ndarray:
        """The planning-group values of a full configuration."""
        return self.check_q(q)[self.group_indices].copy()

    def check_q(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        """``q`` as a float64 vector of the right length (ConfigurationError otherwise)."""
        a = np.asarray(q, dtype=np.float64)
        if a.shape != (self.nq,):
            raise ConfigurationError(
                f"configuration needs {self.nq} values ({', '.join(self.joint_names)}), got shape {a.shape}"
            )
        return a

    def motion_states(self, variables: Sequence[str], waypoints: np.ndarray, base: np.ndarray) -> np.ndarray:
        """Full configurations ``(n, nq)`` of a motion's waypoints.

        Joints the motion does not name keep their value in ``base``; mimic
        joints not named follow their master.
        """
        idx = self.variable_indices(variables)
        w = np.asarray(waypoints, dtype=np.float64)
        out = np.repeat(self.check_q(base)[None, :], w.shape[0], axis=0)
        out[:, idx] = w
        return self.apply_mimics(out, idx)

    def random_q(self, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
        """Uniform random configuration(s) within the joint limits (mimics applied)."""
        shape = (self.nq,) if n is None else (n, self.nq)
        q = rng.uniform(self.lower, self.upper, size=shape)
        return self.apply_mimics(q)

    def limit_violations(self, q: np.ndarray, tolerance: float = 0.0) -> list[str]:
        """Messages for joints of ``q`` outside their limits (empty when within)."""
        out: list[str] = []
        for k in np.flatnonzero((q < self.lower - tolerance) | (q > self.upper + tolerance)):
            n = self.joint_names[k]
            if q[k] < self.lower[k]:
                out.append(f"{n} below lower limit {self.lower[k]:g} (value {q[k]:.6g})")
            else:
                out.append(f"{n} above upper limit {self.upper[k]:g} (value {q[k]:.6g})")
        return out


def load_scene(name_or_path: str | os.PathLike[str]) -> SceneModel:
    """Load a bundled scene by name (``panda_blocks``) or a scene file by path.

    ``.robray`` files, URDFs and comma-separated lists of scene arguments
    (``baxter.urdf,sussman-0.robray``) go through :func:`load_scene_args`.
    """
    s = os.fspath(name_or_path)
    parts = split_scene_arg(s)
    if len(parts) > 1 or is_robray(s) or is_urdf(s):
        return load_scene_args(parts)
    path = resolve_scene(name_or_path)
    return SceneModel.from_spec(parse_scene_file(path))


# --------------------------------------------------------------------------- several scene files, robray, URDF
#
# TMKit's command line takes a URDF, robray scene files and an allowed-collision
# file, merged in order.  The functions below do the same for this project's
# scene model: each argument is a bundled scene name or a YAML scene file
# (robot and frames), a URDF path or ``package://`` URI (the robot), or a
# ``.robray`` file (frames and allowed collisions, amino's names mapped onto the
# URDF).  Later frames of the same name replace earlier ones.


def is_robray(arg: str) -> bool:
    """True for a ``.robray`` scene file argument."""
    return os.fspath(arg).endswith(".robray")


def is_urdf(arg: str) -> bool:
    """True for a URDF path or ``package://`` URI argument (``.urdf``, ``.urdf.xml``)."""
    a = os.fspath(arg)
    return a.endswith(".urdf") or a.endswith(".urdf.xml")


def resolve_urdf(uri: str, base_dir: Path | None = None) -> Path:
    """File of a URDF path or ``package://PKG/...`` URI.

    ``package://`` is searched in :func:`package_dirs` (example-robot-data's
    share, the ament index, ``ROS_PACKAGE_PATH``) and in example-robot-data's
    ``robots`` directory (``package://baxter_description/urdf/baxter.urdf``).
    Raises :class:`SceneError` naming the places searched.
    """
    base = base_dir if base_dir is not None else Path.cwd()
    found = _resolve_uri(uri, base)
    if found is None and uri.startswith("package://"):
        try:
            robots = example_robot_data_share() / "example-robot-data" / "robots"
            p = robots / uri[len("package://") :]
            found = p if p.exists() else None
        except FileNotFoundError:
            pass
    if found is None or not found.is_file():
        where = ", ".join(package_dirs()) or "(no package directories)"
        raise SceneError(
            uri, "", f"URDF file not found (package:// searched in: {where} and example-robot-data's robots/)"
        )
    return found


@dataclass(frozen=True)
class _UrdfInfo:
    links: tuple[str, ...]
    joints: Mapping[str, tuple[str, str, str, float, float, bool]]  # name -> (type, parent, child, lower, upper, mimic)


def _urdf_info(path: str) -> _UrdfInfo:
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise SceneError(path, "", f"cannot read URDF: {e}") from None
    links = tuple(l.get("name", "") for l in root.findall("link"))
    joints: dict[str, tuple[str, str, str, float, float, bool]] = {}
    for j in root.findall("joint"):
        p, c, lim = j.find("parent"), j.find("child"), j.find("limit")
        if p is None or c is None:
            continue
        lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
        hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
        joints[j.get("name", "")] = (
            j.get("type", "fixed"),
            p.get("link", ""),
            c.get("link", ""),
            lo,
            hi,
            j.find("mimic") is not None,
        )
    return _UrdfInfo(links, joints)


def map_amino_name(name: str, info: _UrdfInfo, frames: Iterable[str] = ()) -> str | None:
    """The link or frame an amino name means, or None.

    Amino names a URDF link's collision geometry ``LINK-collision`` and the
    frame after a joint by the joint's name: ``right_hand-collision`` -> the link
    ``right_hand``, ``left_s0`` -> the joint's child link.  example-robot-data's
    Baxter spells some links with a ``_link`` suffix (``right_hand_link``); that
    spelling is tried last.
    """
    frames = set(frames)
    links = set(info.links)
    if name in frames or name in links:
        return name
    base = name[: -len("-collision")] if name.endswith("-collision") else name
    if base in links:
        return base
    if base in info.joints:
        return info.joints[base][2]
    if base + "_link" in links:
        return base + "_link"
    return None


def _chain(info: _UrdfInfo, link: str) -> list[str]:
    """Joints from the root to ``link`` (root first)."""
    by_child = {c: (n, p) for n, (_, p, c, *_rest) in info.joints.items()}
    out: list[str] = []
    cur = link
    while cur in by_child:
        n, p = by_child[cur]
        out.append(n)
        cur = p
    return out[::-1]


def robot_from_urdf(
    urdf: str,
    *,
    grasp_link: str | None = None,
    start: Mapping[str, float] | None = None,
    warn: Any = None,
    filename: str | None = None,
) -> RobotSpec:
    """A robot spec for a bare URDF (TMKit's way: no planning group given).

    The planning group is the moving joints of the chain from the root to
    ``grasp_link`` (the link TMKit's grasp frame hangs on; default the deepest
    link of the URDF), the end effector is that link, the gripper links are the
    links rigidly attached to the chain's last moving joint.  The start
    configuration is ``start`` (joints it does not name: 0, clamped into the
    limits).  Start values outside the URDF limits are clamped, with
    ``warn(message)`` naming them, for joints outside the group, and a
    :class:`SceneError` for joints in the group.  An SRDF next to the URDF
    (``../srdf/NAME*.srdf``) is used for self-collision pairs.
    """
    fname = filename or urdf
    path = resolve_urdf(urdf)
    info = _urdf_info(str(path))
    if grasp_link is None:
        depth = {l: len(_chain(info, l)) for l in info.links}
        grasp_link = max(info.links, key=lambda l: depth[l]) if info.links else None
    link = grasp_link
    if link is not None and link not in info.links:
        mapped = map_amino_name(link, info)
        if mapped is None:
            raise SceneError(
                fname, "", f"the grasp frame hangs on '{link}', which is neither a link nor a joint of {path.name}"
            )
        link = mapped
    if link is None:
        raise SceneError(fname, "", f"{path.name} has no links")
    chain = _chain(info, link)
    group = [j for j in chain if info.joints[j][0] in ("revolute", "prismatic", "continuous") and not info.joints[j][5]]
    if not group:
        raise SceneError(fname, "", f"no moving joint between the root of {path.name} and '{link}'")
    # links rigidly attached to the last moving joint of the chain
    last_child = info.joints[group[-1]][2]
    gripper = [last_child]
    frontier = [last_child]
    while frontier:
        cur = frontier.pop()
        for _n, (typ, p, c, *_r) in info.joints.items():
            if p == cur and typ == "fixed":
                gripper.append(c)
                frontier.append(c)
    values: dict[str, float] = {}
    given = dict(start or {})
    unknown = [j for j in given if j not in info.joints]
    if unknown:
        raise SceneError(fname, "", f"start configuration names joints not in {path.name}: {', '.join(unknown)}")
    clamped: list[str] = []
    for n, (typ, _p, _c, lo, hi, mimic) in info.joints.items():
        if typ == "fixed" or typ == "floating" or typ == "planar" or mimic:
            continue
        v = float(given.get(n, 0.0))
        if typ == "continuous":
            values[n] = v
            continue
        if not (lo - 1e-9 <= v <= hi + 1e-9):
            if n in group and n in given:
                raise SceneError(
                    fname,
                    "",
                    f"start value {v:g} of joint {n!r} is outside its URDF limits [{lo:g}, {hi:g}], "
                    "and the joint is in the planning group",
                )
            c = min(max(v, lo), hi)
            if n in given:
                clamped.append(f"{n} {v:g} -> {c:g} (limits [{lo:g}, {hi:g}])")
            v = c
        values[n] = v
    if clamped and warn is not None:
        warn("start joints outside the URDF limits and not in the planning group, clamped: " + "; ".join(clamped))
    srdf = None
    srdf_dir = path.parent.parent / "srdf"
    if srdf_dir.is_dir():
        cands = sorted(srdf_dir.glob(f"{path.stem}*.srdf"))
        srdf = str(cands[0]) if cands else None
    return RobotSpec(
        urdf=str(path),
        srdf=srdf,
        group=tuple(group),
        end_effector=link,
        gripper_links=tuple(dict.fromkeys(gripper)),
        configurations={"start": values},
        start="start",
        source=urdf,
    )


def _robray_frames(rs: Any, start_index: int) -> list[FrameSpec]:
    """This project's frames for the frames of a parsed robray scene."""
    from .robray import RobrayError

    out: list[FrameSpec] = []
    i = start_index
    for f in rs.frames.values():
        pose = tuple(float(v) for v in f.translation) + tuple(float(v) for v in f.quaternion)
        geoms = [g for g in f.geometry if g.collision]
        if len(geoms) > 1:
            raise RobrayError(
                f.loc.filename,
                f.loc.line,
                f.loc.column,
                f"frame '{f.name}' has {len(geoms)} geometries; one per frame is supported",
            )
        spec = None
        aux: FrameSpec | None = None
        if geoms:
            g = geoms[0]
            rgb = g.color if g.color is not None else (0.7, 0.7, 0.7)
            color = (float(rgb[0]), float(rgb[1]), float(rgb[2]), float(g.alpha))
            if g.shape == "box":
                spec = GeometrySpec("box", size=tuple(float(v) for v in g.dimension), color=color)  # type: ignore[arg-type]
            elif g.shape == "sphere":
                spec = GeometrySpec("sphere", radius=float(g.radius), color=color)  # type: ignore[arg-type]
            elif g.shape == "cylinder":
                # amino's cylinder stands on the frame origin; ours is centred: a child frame holds it
                aux = FrameSpec(
                    name=f"{f.name}-cylinder",
                    parent=f.name,
                    pose=(0.0, 0.0, float(g.height) / 2, 0.0, 0.0, 0.0, 1.0),  # type: ignore[arg-type]
                    geometry=GeometrySpec("cylinder", radius=float(g.radius), length=float(g.height), color=color),  # type: ignore[arg-type]
                    types=frozenset(),
                    index=0,
                )
            else:
                mesh = g.mesh
                p = _resolve_uri(mesh, Path.cwd()) if mesh.startswith("package://") else Path(mesh)
                if p is None or not p.is_file():
                    raise RobrayError(g.loc.filename, g.loc.line, g.loc.column, f"mesh file not found: {mesh}")
                spec = GeometrySpec("mesh", mesh=str(p), scale=(g.scale,) * 3, color=color)  # type: ignore[arg-type]
        types = frozenset(t for t in f.types if t in FRAME_TYPES)
        out.append(FrameSpec(name=f.name, parent=f.parent or WORLD, pose=pose, geometry=spec, types=types, index=i))
        i += 1
        if aux is not None:
            out.append(replace(aux, index=i))
            i += 1
    return out


def parse_scene_args(
    args: Sequence[str],
    *,
    start: Mapping[str, float] | None = None,
    warn: Any = None,
    name: str | None = None,
) -> tuple[SceneSpec, frozenset[str]]:
    """Merge scene arguments in order into one :class:`SceneSpec`.

    Returns the spec and the names of the frames the ``.robray``/YAML
    arguments defined.  ``start`` and ``warn`` go to :func:`robot_from_urdf`
    when the robot comes from a bare URDF.  Raises :class:`SceneError` (and
    :class:`tmkit_planner.robray.RobrayError`, located ``FILE:LINE:COL``).
    """
    from . import robray

    if isinstance(args, (str, os.PathLike)):
        args = [os.fspath(args)]
    if not args:
        raise SceneError("<scene>", "", "no scene arguments")
    robot: RobotSpec | None = None
    robot_from: str | None = None
    urdf_arg: str | None = None
    frames: dict[str, FrameSpec] = {}
    allowed: list[tuple[str, str]] = []
    amino_pairs: list[tuple[str, str, Any]] = []
    robray_frames: set[str] = set()
    tol = DEFAULT_CONTACT_TOLERANCE
    description_parts: list[str] = []
    for arg in args:
        arg = os.fspath(arg)
        if is_robray(arg):
            rs = robray.parse_file(arg)
            for f in _robray_frames(rs, len(frames)):
                frames[f.name] = f
                robray_frames.add(f.name)
            amino_pairs += rs.allowed_collisions
            description_parts.append(Path(arg).name)
        elif is_urdf(arg):
            if robot_from is not None:
                raise SceneError(arg, "", f"a second robot: {robot_from} already gives one")
            urdf_arg, robot_from = arg, arg
        else:
            spec = parse_scene_file(resolve_scene(arg))
            if robot_from is not None:
                raise SceneError(spec.filename, "", f"a second robot: {robot_from} already gives one")
            robot, robot_from = spec.robot, spec.filename
            for f in spec.frames:
                frames[f.name] = f
            allowed += list(spec.allowed_collisions)
            tol = spec.contact_tolerance
            description_parts.append(spec.name)
    if robot_from is None:
        raise SceneError(
            ", ".join(map(os.fspath, args)),
            "",
            "no robot: a .robray scene names none; give the robot as another scene argument "
            "(a URDF such as package://baxter_description/urdf/baxter.urdf, or a YAML scene)",
        )
    if urdf_arg is not None:
        # TMKit's grasp frame (end_effector_grasp) picks the arm that plans
        grasp = frames.get("end_effector_grasp")
        grasp_link = grasp.parent if grasp is not None and grasp.parent not in frames else None
        robot = robot_from_urdf(urdf_arg, grasp_link=grasp_link, start=start, warn=warn)
        if grasp is not None and grasp.parent != robot.end_effector and grasp_link is not None:
            frames["end_effector_grasp"] = replace(grasp, parent=robot.end_effector)
    assert robot is not None
    info = _urdf_info(robot.urdf)
    # frame parents in amino's spelling (a joint name for the frame after it)
    for n, f in list(frames.items()):
        if f.parent != WORLD and f.parent not in frames and f.parent not in info.links:
            mapped = map_amino_name(f.parent, info)
            if mapped is not None:
                frames[n] = replace(f, parent=mapped)
    for a, b, loc in amino_pairs:
        pair = []
        for x in (a, b):
            m = map_amino_name(x, info, frames)
            if m is None:
                raise robray.RobrayError(
                    loc.filename,
                    loc.line,
                    loc.column,
                    f"allow_collision: '{x}' is no link, joint or frame of the robot or the scene "
                    f"(amino's forms: LINK-collision, a joint name, a frame name)",
                )
            pair.append(m)
        if pair[0] != pair[1]:
            allowed.append((pair[0], pair[1]))
    # fixed robray objects never move against each other: their contacts are not collisions
    static = [
        f.name for f in frames.values() if f.name in robray_frames and f.geometry is not None and not _moves(f, frames)
    ]
    for i, a in enumerate(static):
        for b in static[i + 1 :]:
            allowed.append((a, b))
    ordered = tuple(replace(f, index=i) for i, f in enumerate(frames.values()))
    spec = SceneSpec(
        name=name or "+".join([*description_parts, Path(robot.urdf).stem]),
        filename=", ".join(os.fspath(a) for a in args),
        robot=robot,
        frames=ordered,
        allowed_collisions=tuple(dict.fromkeys(allowed)),
        contact_tolerance=tol,
        description="merged from " + ", ".join(os.fspath(a) for a in args),
    )
    ctx = _Ctx(spec.filename, Path.cwd())
    _check_tree(ctx, ordered)
    return spec, frozenset(robray_frames | {f.name for f in ordered if f.name not in robray_frames})


def _moves(f: FrameSpec, frames: Mapping[str, FrameSpec]) -> bool:
    """True when ``f`` or a frame it hangs on is moveable, or it hangs on the robot."""
    cur: FrameSpec | None = f
    seen: set[str] = set()
    while cur is not None and cur.name not in seen:
        seen.add(cur.name)
        if cur.moveable:
            return True
        if cur.parent == WORLD:
            return False
        nxt = frames.get(cur.parent)
        if nxt is None:
            return True  # hangs on a robot link
        cur = nxt
    return False


def load_scene_args(
    args: Sequence[str] | str,
    *,
    start: Mapping[str, float] | None = None,
    warn: Any = None,
) -> SceneModel:
    """Build the model of merged scene arguments (see :func:`parse_scene_args`).

    A single string may hold several arguments separated by commas
    (``baxter.urdf,sussman-0.robray``), for commands that take one ``--scene``.
    """
    if isinstance(args, (str, os.PathLike)):
        args = split_scene_arg(os.fspath(args))
    spec, _ = parse_scene_args(args, start=start, warn=warn)
    model = SceneModel.from_spec(spec)
    if not any(not is_robray(a) and not is_urdf(a) for a in args):
        model = _allow_unplanned_pairs(model, warn)
    return model


def _allow_unplanned_pairs(model: SceneModel, warn: Any) -> SceneModel:
    """For a bare URDF robot: collision pairs between parts the planning group never
    moves (the rest of the robot, objects fixed in the world) are not checked.

    A URDF carries no allowed-collision matrix, and TMKit plans only the grasp
    frame's chain: the other arm, the head and the pedestal are scenery whose
    mutual contacts no plan changes (example-robot-data's Baxter touches its own
    head with the left elbow near TMKit's q0).  Pairs with a group link, a held
    or moveable object are all checked.
    """
    moved_joints = set(int(model.model.getJointId(j)) for j in model.group)
    robot_owner = set(model.geometry_owner[: model.n_robot_geometries])

    def moved_by_group(name: str) -> bool:
        if name in model.frames:
            cur = name
            while cur in model.frames:
                if model.frames[cur].moveable:
                    return True
                cur = model.initial_state.parent(cur)
            if cur == WORLD:
                return False
            name = cur
        if name not in robot_owner and not model.is_robot_frame(name):
            return False
        j = int(model.model.frames[model.robot_frame_id(name)].parentJoint)
        while j > 0:
            if j in moved_joints:
                return True
            j = int(model.model.parents[j])
        return False

    moved = {n: moved_by_group(n) for n in set(model.geometry_owner)}
    extra = [(a, b) for a, b in dict.fromkeys(model.pair_names) if not moved[a] and not moved[b]]
    if not extra:
        return model
    if warn is not None:
        warn(
            f"{len(extra)} collision pairs between parts the planning group ({model.group[0]} ... "
            f"{model.group[-1]}) never moves are not checked (the rest of the robot, fixed objects)"
        )
    spec = replace(model.spec, allowed_collisions=tuple(dict.fromkeys(model.spec.allowed_collisions + tuple(extra))))
    return SceneModel.from_spec(spec)


def split_scene_arg(arg: str) -> list[str]:
    """``a.urdf,b.robray`` -> ``[a.urdf, b.robray]`` (an existing file is never split)."""
    if "," in arg and not Path(arg).exists():
        return [a for a in arg.split(",") if a]
    return [arg]


def load_goal_scene(
    start_args: Sequence[str], goal_args: Sequence[str], *, start: Mapping[str, float] | None = None
) -> SceneModel:
    """A goal scene over a start scene: the goal files' frames replace the start's.

    A partial goal scene (TMKit's ``sussman-1.robray`` places only the blocks
    that move) keeps every other frame of the start scene; the model's
    ``goal_frames`` are the frames the goal files name, and only those
    constrain the goal.  A goal given as one complete YAML scene is used as is.
    """
    from . import robray

    if len(goal_args) == 1 and not is_robray(goal_args[0]) and not is_urdf(goal_args[0]):
        model = load_scene(goal_args[0])
        model.goal_frames = frozenset(model.frames)  # type: ignore[attr-defined]
        return model
    spec, _ = parse_scene_args(list(start_args), start=start)
    frames = {f.name: f for f in spec.frames}
    named: set[str] = set()
    for g in goal_args:
        if not is_robray(g):
            raise SceneError(
                g, "", "a goal scene over a start scene must be a .robray file (or give one complete YAML scene)"
            )
        rs = robray.parse_file(g)
        for f in _robray_frames(rs, len(frames)):
            if f.name in frames:
                f = replace(f, index=frames[f.name].index)
            frames[f.name] = f
            named.add(f.name)
    info = _urdf_info(spec.robot.urdf)
    for n, f in list(frames.items()):
        if f.parent != WORLD and f.parent not in frames and f.parent not in info.links:
            mapped = map_amino_name(f.parent, info)
            if mapped is not None:
                frames[n] = replace(f, parent=mapped)
    # frames the goal does not name stay where they start, also when what they stood on moves
    start_frames = {f.name: f for f in spec.frames}

    def world_pose(name: str) -> pin.SE3 | None:
        T = pin.SE3.Identity()
        cur = name
        while cur != WORLD:
            f = start_frames.get(cur)
            if f is None:
                return None  # hangs on the robot
            T = xyzquat_to_pose(f.pose) * T
            cur = f.parent
        return T

    def hangs_on_named(name: str) -> bool:
        cur = start_frames[name].parent
        while cur in start_frames:
            if cur in named:
                return True
            cur = start_frames[cur].parent
        return False

    for n in list(frames):
        if n not in named and n in start_frames and hangs_on_named(n):
            T = world_pose(n)
            if T is not None:
                frames[n] = replace(frames[n], parent=WORLD, pose=pose_to_xyzquat(T))
    if "end_effector_grasp" in frames and frames["end_effector_grasp"].parent not in frames:
        frames["end_effector_grasp"] = replace(frames["end_effector_grasp"], parent=spec.robot.end_effector)
    ordered = tuple(replace(f, index=i) for i, f in enumerate(frames.values()))
    gspec = replace(spec, frames=ordered, filename=", ".join(goal_args), name="goal")
    _check_tree(_Ctx(gspec.filename, Path.cwd()), ordered)
    model = SceneModel.from_spec(gspec)
    model.goal_frames = frozenset(named)  # type: ignore[attr-defined]
    return model
