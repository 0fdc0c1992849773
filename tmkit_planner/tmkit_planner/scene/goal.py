"""Goal scenes: the frames of goal files over a start scene (TMKit's partial goal ``.robray``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import pinocchio as pin

from .args import is_robray, load_scene, map_amino_parents, parse_scene_args
from .errors import SceneError
from .model import SceneModel
from .parse import check_tree
from .robray.parser import parse_file as parse_robray_file
from .robray.toscene import scene_frames
from .spec import WORLD, pose_to_xyzquat, xyzquat_to_pose
from .urdf import is_urdf, urdf_info
from .yamlio import Ctx


def load_goal_scene(
    start_args: Sequence[str], goal_args: Sequence[str], *, start: Mapping[str, float] | None = None
) -> SceneModel:
    """A goal scene over a start scene: the goal files' frames replace the start's.

    A partial goal scene (TMKit's ``sussman-1.robray`` places only the blocks
    that move) keeps every other frame of the start scene; the model's
    ``goal_frames`` are the frames the goal files name, and only those
    constrain the goal.  A goal given as one complete YAML scene is used as is.
    """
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
        rs = parse_robray_file(g)
        for f in scene_frames(rs, len(frames)):
            if f.name in frames:
                f = replace(f, index=frames[f.name].index)
            frames[f.name] = f
            named.add(f.name)
    map_amino_parents(frames, urdf_info(spec.robot.urdf))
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
    check_tree(Ctx(gspec.filename, Path.cwd()), ordered)
    model = SceneModel.from_spec(gspec)
    model.goal_frames = frozenset(named)  # type: ignore[attr-defined]
    return model
