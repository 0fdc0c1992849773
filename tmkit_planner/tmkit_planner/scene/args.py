"""Scene arguments merged in order (YAML scenes, URDFs, ``.robray`` files), as TMKit's command line does.

Each argument is a bundled scene name or a YAML scene file (robot and frames), a
URDF path or ``package://`` URI (the robot), or a ``.robray`` file (frames and
allowed collisions, amino's names mapped onto the URDF).  Later frames of the same
name replace earlier ones.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from .errors import SceneError
from .model import SceneModel
from .parse import check_tree, parse_scene_file
from .paths import resolve_scene
from .robray.nodes import RobrayError
from .robray.parser import parse_file as parse_robray_file
from .robray.toscene import scene_frames
from .spec import DEFAULT_CONTACT_TOLERANCE, WORLD, FrameSpec, RobotSpec, SceneSpec
from .urdf import is_urdf, map_amino_name, robot_from_urdf, urdf_info
from .yamlio import Ctx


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


def is_robray(arg: str) -> bool:
    """True for a ``.robray`` scene file argument."""
    return os.fspath(arg).endswith(".robray")


@dataclass
class _Merged:
    """What the scene arguments gave so far, in argument order."""

    robot: RobotSpec | None = None
    robot_from: str | None = None
    urdf_arg: str | None = None
    frames: dict[str, FrameSpec] = field(default_factory=dict)
    allowed: list[tuple[str, str]] = field(default_factory=list)
    amino_pairs: list[tuple[str, str, Any]] = field(default_factory=list)
    robray_frames: set[str] = field(default_factory=set)
    tol: float = DEFAULT_CONTACT_TOLERANCE
    description_parts: list[str] = field(default_factory=list)

    def add(self, arg: str) -> None:
        if is_robray(arg):
            rs = parse_robray_file(arg)
            for f in scene_frames(rs, len(self.frames)):
                self.frames[f.name] = f
                self.robray_frames.add(f.name)
            self.amino_pairs += rs.allowed_collisions
            self.description_parts.append(Path(arg).name)
        elif is_urdf(arg):
            if self.robot_from is not None:
                raise SceneError(arg, "", f"a second robot: {self.robot_from} already gives one")
            self.urdf_arg, self.robot_from = arg, arg
        else:
            spec = parse_scene_file(resolve_scene(arg))
            if self.robot_from is not None:
                raise SceneError(spec.filename, "", f"a second robot: {self.robot_from} already gives one")
            self.robot, self.robot_from = spec.robot, spec.filename
            for f in spec.frames:
                self.frames[f.name] = f
            self.allowed += list(spec.allowed_collisions)
            self.tol = spec.contact_tolerance
            self.description_parts.append(spec.name)

    def robot_of_urdf(self, start: Mapping[str, float] | None, warn: Any) -> None:
        """The robot of the URDF argument; TMKit's grasp frame (end_effector_grasp) picks the arm that plans."""
        assert self.urdf_arg is not None
        grasp = self.frames.get("end_effector_grasp")
        grasp_link = grasp.parent if grasp is not None and grasp.parent not in self.frames else None
        self.robot = robot_from_urdf(self.urdf_arg, grasp_link=grasp_link, start=start, warn=warn)
        if grasp is not None and grasp.parent != self.robot.end_effector and grasp_link is not None:
            self.frames["end_effector_grasp"] = replace(grasp, parent=self.robot.end_effector)

    def map_amino_pairs(self, info: Any) -> None:
        """robray ``allow_collision`` pairs in amino's names, as link and frame names."""
        for a, b, loc in self.amino_pairs:
            pair = []
            for x in (a, b):
                m = map_amino_name(x, info, self.frames)
                if m is None:
                    raise RobrayError(
                        loc.filename,
                        loc.line,
                        loc.column,
                        f"allow_collision: '{x}' is no link, joint or frame of the robot or the scene "
                        f"(amino's forms: LINK-collision, a joint name, a frame name)",
                    )
                pair.append(m)
            if pair[0] != pair[1]:
                self.allowed.append((pair[0], pair[1]))

    def allow_static_pairs(self) -> None:
        """Fixed robray objects never move against each other: their contacts are not collisions."""
        frames = self.frames
        static = [
            f.name
            for f in frames.values()
            if f.name in self.robray_frames and f.geometry is not None and not _moves(f, frames)
        ]
        for i, a in enumerate(static):
            for b in static[i + 1 :]:
                self.allowed.append((a, b))


def map_amino_parents(frames: dict[str, FrameSpec], info: Any) -> None:
    """Frame parents in amino's spelling (a joint name for the frame after it) as link names, in place."""
    for n, f in list(frames.items()):
        if f.parent != WORLD and f.parent not in frames and f.parent not in info.links:
            mapped = map_amino_name(f.parent, info)
            if mapped is not None:
                frames[n] = replace(f, parent=mapped)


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
    :class:`tmkit_planner.scene.robray.RobrayError`, located ``FILE:LINE:COL``).
    """
    if isinstance(args, (str, os.PathLike)):
        args = [os.fspath(args)]
    if not args:
        raise SceneError("<scene>", "", "no scene arguments")
    m = _Merged()
    for arg in args:
        m.add(os.fspath(arg))
    if m.robot_from is None:
        raise SceneError(
            ", ".join(map(os.fspath, args)),
            "",
            "no robot: a .robray scene names none; give the robot as another scene argument "
            "(a URDF such as package://baxter_description/urdf/baxter.urdf, or a YAML scene)",
        )
    if m.urdf_arg is not None:
        m.robot_of_urdf(start, warn)
    robot = m.robot
    assert robot is not None
    info = urdf_info(robot.urdf)
    map_amino_parents(m.frames, info)
    m.map_amino_pairs(info)
    m.allow_static_pairs()
    ordered = tuple(replace(f, index=i) for i, f in enumerate(m.frames.values()))
    spec = SceneSpec(
        name=name or "+".join([*m.description_parts, Path(robot.urdf).stem]),
        filename=", ".join(os.fspath(a) for a in args),
        robot=robot,
        frames=ordered,
        allowed_collisions=tuple(dict.fromkeys(m.allowed)),
        contact_tolerance=m.tol,
        description="merged from " + ", ".join(os.fspath(a) for a in args),
    )
    check_tree(Ctx(spec.filename, Path.cwd()), ordered)
    return spec, frozenset(m.robray_frames | {f.name for f in ordered if f.name not in m.robray_frames})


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
