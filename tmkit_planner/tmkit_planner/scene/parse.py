"""Validation of scene files into a :class:`~.spec.SceneSpec` (keys, types, shapes, the frame tree)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import REFUSED_MESSAGE, short_repr
from .paths import ERD_PREFIX, EXAMPLE_ROBOT_DATA_ROBOTS, example_robot_data_share
from .spec import (
    DEFAULT_CONTACT_TOLERANCE,
    DEFAULT_GRIPPER_ACTION,
    FRAME_TYPES,
    IDENTITY_XYZQUAT,
    WORLD,
    FrameSpec,
    GeometrySpec,
    GripperControllerSpec,
    RobotSpec,
    SceneSpec,
    ToolFrameSpec,
    pose_to_xyzquat,
)
from .yamlio import (
    Ctx,
    check_file_size,
    is_finite,
    load_yaml,
    read_scene_file,
    type_name,
)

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


def parse_scene_text(
    text: str, filename: str = "<scene>", base_dir: str | os.PathLike[str] | None = None, allow=None
) -> SceneSpec:
    """Parse scene YAML text exactly as a scene file is parsed (see :func:`parse_scene_dict`)."""
    return parse_scene_dict(load_yaml(text, filename), filename=filename, base_dir=base_dir, allow=allow)


def parse_scene_file(path: str | os.PathLike[str]) -> SceneSpec:
    """Read and validate a scene file (see :func:`parse_scene_dict`)."""
    p = Path(os.fspath(path))
    fname = os.fspath(path)
    data = load_yaml(read_scene_file(p, fname), fname)
    return parse_scene_dict(data, filename=fname, base_dir=p.resolve().parent, default_name=p.stem)


_TOP_KEYS = ("name", "description", "robot", "frames", "allowed_collisions", "contact_tolerance")
_ROBOT_KEYS = (
    "urdf",
    "srdf",
    "group",
    "end_effector",
    "gripper_links",
    "configurations",
    "start",
    "limits",
    "tool_frames",
    "gripper_controller",
)
_GRIPPER_CONTROLLER_KEYS = ("action", "max_effort")
_TOOL_KEYS = ("name", "parent", "pose")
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
    ctx = Ctx(filename, Path(base_dir) if base_dir is not None else Path.cwd(), allow)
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
        raise ctx.err("frames", f"expected a list of frames, got {type_name(frames_raw)}")
    frames = tuple(_parse_frame(ctx, f, i) for i, f in enumerate(frames_raw))
    seen: dict[str, int] = {}
    for f in frames:
        if f.name == WORLD:
            raise ctx.err(f"frames[{f.index}].name", f"{WORLD!r} is the root frame and cannot be redefined")
        if f.name in seen:
            raise ctx.err(f"frames[{f.index}].name", f"duplicate frame name {f.name!r} (also frames[{seen[f.name]}])")
        seen[f.name] = f.index
    check_tree(ctx, frames)
    allowed: list[tuple[str, str]] = []
    ac = top.get("allowed_collisions", [])
    if ac is None:
        ac = []
    if not isinstance(ac, list):
        raise ctx.err("allowed_collisions", "expected a list of [NAME, NAME] pairs")
    for i, pair in enumerate(ac):
        key = f"allowed_collisions[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise ctx.err(key, f"expected a pair [NAME, NAME], got {short_repr(pair)}")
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


def _parse_robot(ctx: Ctx, raw: Any) -> RobotSpec:
    r = ctx.mapping(raw, "robot", _ROBOT_KEYS, required=("urdf", "group", "end_effector", "configurations", "start"))
    urdf_text = r["urdf"]
    if not isinstance(urdf_text, str) or not urdf_text:
        raise ctx.err("robot.urdf", "expected a path, package:// URI or example-robot-data:NAME")
    urdf, srdf = _robot_urdf(ctx, urdf_text)
    if "srdf" in r:
        srdf = _robot_srdf(ctx, r["srdf"])
    if srdf is not None:
        if ctx.allow is not None and not ctx.allow(Path(srdf)):
            raise ctx.err("robot.srdf", REFUSED_MESSAGE)
        check_file_size(ctx, Path(srdf), "robot.srdf", "SRDF")
    group = ctx.string_list(r["group"], "robot.group")
    if not group:
        raise ctx.err("robot.group", "the planning group needs at least one joint")
    if len(set(group)) != len(group):
        dup = next(g for g in group if group.count(g) > 1)
        raise ctx.err("robot.group", f"joint {dup!r} listed twice")
    ee = ctx.string(r["end_effector"], "robot.end_effector")
    gripper = ctx.string_list(r.get("gripper_links", []) or [], "robot.gripper_links")
    confs = _parse_configurations(ctx, r["configurations"])
    start = ctx.string(r["start"], "robot.start")
    if start not in confs:
        raise ctx.err("robot.start", f"no configuration named {start!r}; defined: {', '.join(confs)}")
    limits = _parse_limits(ctx, r["limits"]) if "limits" in r else {}
    tools = _parse_tool_frames(ctx, r.get("tool_frames"))
    gripper_controller = _parse_gripper_controller(ctx, r["gripper_controller"]) if "gripper_controller" in r else None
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
        tool_frames=tools,
        gripper_controller=gripper_controller,
    )


def _parse_gripper_controller(ctx: Ctx, raw: Any) -> GripperControllerSpec:
    key = "robot.gripper_controller"
    m = ctx.mapping({} if raw is None else raw, key, _GRIPPER_CONTROLLER_KEYS)
    action = ctx.string(m["action"], f"{key}.action") if "action" in m else DEFAULT_GRIPPER_ACTION
    if action.startswith("/"):
        raise ctx.err(
            f"{key}.action", f"expected a relative action name such as {DEFAULT_GRIPPER_ACTION}, got {action!r}"
        )
    effort = None
    if "max_effort" in m:
        effort = ctx.number(m["max_effort"], f"{key}.max_effort")
        if not (math.isfinite(effort) and effort > 0):
            raise ctx.err(f"{key}.max_effort", f"must be a positive, finite number (N or N m), got {effort}")
    return GripperControllerSpec(action=action, max_effort=effort)


def _parse_tool_frames(ctx: Ctx, raw: Any) -> tuple[ToolFrameSpec, ...]:
    """``robot.tool_frames``: a list of ``{name, parent, pose}`` (the robot model checks the names)."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise ctx.err("robot.tool_frames", f"expected a list of {{name, parent, pose}}, got {type_name(raw)}")
    out: list[ToolFrameSpec] = []
    for i, t in enumerate(raw):
        key = f"robot.tool_frames[{i}]"
        m = ctx.mapping(t, key, _TOOL_KEYS, required=("name", "parent"))
        name = ctx.string(m["name"], f"{key}.name")
        if any(o.name == name for o in out):
            raise ctx.err(f"{key}.name", f"duplicate tool frame name {name!r}")
        parent = ctx.string(m["parent"], f"{key}.parent")
        out.append(ToolFrameSpec(name, parent, _parse_pose(ctx, m.get("pose"), f"{key}.pose"), i))
    return tuple(out)


def _robot_urdf(ctx: Ctx, urdf_text: str) -> tuple[str, str | None]:
    """The URDF file of ``robot.urdf`` and, for an example-robot-data short form, its SRDF."""
    srdf: str | None = None
    if urdf_text.startswith(ERD_PREFIX):
        short = urdf_text[len(ERD_PREFIX) :]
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
            raise ctx.err("robot.urdf", f"URDF file not found: {short_repr(urdf_text)}")
        urdf = str(found)
    if ctx.allow is not None and not ctx.allow(Path(urdf)):
        raise ctx.err("robot.urdf", REFUSED_MESSAGE)
    check_file_size(ctx, Path(urdf), "robot.urdf", "URDF")
    return urdf, srdf


def _robot_srdf(ctx: Ctx, raw: Any) -> str | None:
    """The SRDF file of an explicit ``robot.srdf`` (null: none, even for a short form)."""
    if raw is None:
        return None
    if not isinstance(raw, str) or not raw:
        raise ctx.err("robot.srdf", "expected a path or package:// URI (or null for none)")
    if raw.startswith(ERD_PREFIX):
        p: Path | None = example_robot_data_share() / "example-robot-data" / "robots" / raw[len(ERD_PREFIX) :]
        if not p.is_file():  # type: ignore[union-attr]
            p = None
    else:
        p = ctx.resolve(raw, "robot.srdf")
    if p is None:
        raise ctx.err("robot.srdf", f"SRDF file not found: {short_repr(raw)}")
    return str(p)


def _parse_configurations(ctx: Ctx, raw: Any) -> dict[str, dict[str, float]]:
    if not isinstance(raw, dict) or not raw:
        raise ctx.err("robot.configurations", "expected a mapping of NAME: {JOINT: VALUE, ...}")
    confs: dict[str, dict[str, float]] = {}
    for cname, values in raw.items():
        key = f"robot.configurations.{cname}"
        ctx.string(cname, key)
        if not isinstance(values, dict) or not values:
            raise ctx.err(key, "expected a mapping JOINT: VALUE")
        confs[cname] = {ctx.string(j, key): ctx.number(v, f"{key}.{j}") for j, v in values.items()}
    return confs


def _limit_value(ctx: Ctx, raw: Any, key: str, what: str) -> float:
    if not is_finite(raw) or raw <= 0:
        raise ctx.err(
            key, f"{what} limit must be a positive, finite number ({_LIMIT_KEYS[what]}), got {short_repr(raw)}"
        )
    return float(raw)


def _parse_limits(ctx: Ctx, raw: Any) -> dict[str, float | dict[str, float]]:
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


def _parse_pose(ctx: Ctx, raw: Any, key: str) -> tuple[float, ...]:
    if raw is None:
        return IDENTITY_XYZQUAT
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


def _parse_color(ctx: Ctx, raw: Any, key: str) -> tuple[float, float, float, float]:
    if isinstance(raw, str):
        if raw not in _NAMED_COLORS:
            raise ctx.err(
                key,
                f"unknown color name {short_repr(raw)}; use [r, g, b(, a)] in 0..1 or one of "
                f"{', '.join(_NAMED_COLORS)}",
            )
        return _NAMED_COLORS[raw]
    if isinstance(raw, (list, tuple)) and len(raw) in (3, 4):
        vals = ctx.numbers(raw, key, len(raw), "color")
        if all(0.0 <= v <= 1.0 for v in vals):
            return (*vals, 1.0) if len(vals) == 3 else vals  # type: ignore[return-value]
    raise ctx.err(key, f"color needs [r, g, b] or [r, g, b, a] in 0..1 or a color name, got {short_repr(raw)}")


def _positive(ctx: Ctx, raw: Any, key: str, what: str) -> float:
    if not is_finite(raw) or raw <= 0:
        raise ctx.err(key, f"{what} needs a positive number, got {short_repr(raw)}")
    return float(raw)


def _parse_geometry(ctx: Ctx, raw: Any, key: str) -> GeometrySpec:
    if not isinstance(raw, dict):
        raise ctx.err(key, f"expected a mapping with 'type', got {type_name(raw)}")
    kind = raw.get("type")
    if kind not in _GEOM_KEYS:
        raise ctx.err(
            f"{key}.type", f"unknown geometry type {short_repr(kind)}; expected one of: {', '.join(_GEOM_KEYS)}"
        )
    ctx.mapping(raw, key, _GEOM_KEYS[kind])
    color = _parse_color(ctx, raw["color"], f"{key}.color") if "color" in raw else (0.7, 0.7, 0.7, 1.0)
    if kind == "box":
        size = raw.get("size")
        if not isinstance(size, (list, tuple)) or len(size) != 3 or any(not is_finite(v) or v <= 0 for v in size):
            raise ctx.err(f"{key}.size", f"box size needs 3 positive numbers, got {short_repr(size)}")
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
        raise ctx.err(f"{key}.file", f"mesh file not found: {short_repr(f)}")
    check_file_size(ctx, path, f"{key}.file", "mesh file")
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    if "scale" in raw:
        s = raw["scale"]
        if is_finite(s):
            s = [s, s, s]
        if not isinstance(s, (list, tuple)) or len(s) != 3 or any(not is_finite(v) or v <= 0 for v in s):
            raise ctx.err(f"{key}.scale", f"mesh scale needs 1 or 3 positive numbers, got {short_repr(raw['scale'])}")
        scale = tuple(float(v) for v in s)  # type: ignore[assignment]
    return GeometrySpec("mesh", mesh=str(path), scale=scale, color=color)


def _parse_frame(ctx: Ctx, raw: Any, i: int) -> FrameSpec:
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
                f"{key}.types[{j}]",
                f"unknown frame type {short_repr(t)}; expected one of: {', '.join(sorted(FRAME_TYPES))}",
            )
    return FrameSpec(name=name, parent=parent, pose=pose, geometry=geometry, types=frozenset(types), index=i)


def check_tree(ctx: Ctx, frames: Sequence[FrameSpec]) -> None:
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
