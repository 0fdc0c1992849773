"""Reparents judged by geometry: a grasp only where the object is in the hand, a release
only where it ends supported (ROS-free).

A plan file's ``r FRAME NEW_PARENT`` says that ``FRAME`` is from now on carried by
``NEW_PARENT``; nothing in the file says that the two are anywhere near each other.
:func:`judge_reparent` decides it from the scene, at the configuration where the
reparent happens (the frame keeps its world pose through the reparent, so the state
after it places every body where it was):

* **grasp** (the new parent hangs from the robot): the object touches, or is within
  ``contact_tolerance`` of, the grasping links (the scene's ``gripper_links``, the link
  the new parent hangs from and the new parent itself), or the end effector's point
  lies within the tool's reach of the object's geometry: :func:`tool_reach` (how far
  the hand's geometry extends past the end effector along its approach axis) plus
  ``defaults.GRASP_STANDOFF`` plus ``contact_tolerance`` (a grasp pose as the top
  grasps of :mod:`tmkit_planner.semantics.grasps` place it: inside the object for a
  gripper with fingers, with the fingers still open under ``--kinematic-grasps``; just
  above its top for a flange or suction tool);
* **release** (the new parent does not hang from the robot): the object ends resting
  within ``contact_tolerance`` of a support: the new parent's geometry, or any body of
  the environment the robot does not carry.

Frames without collision geometry are not judged (there is nothing to touch).  A
refusal is a :class:`ReparentJudgement` naming the op's frame, the new parent and the
distance measured; :func:`tmkit_planner.checker.walk.walk` raises it as a
:class:`~tmkit_planner.checker.walk.WalkError` of the op.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from .. import defaults
from ..scene.model import SceneModel
from ..scene.spec import WORLD
from ..scene.state import SceneState
from .core import Checker

__all__ = ["ReparentJudgement", "carrier_of", "judge_reparent", "tool_reach"]

#: Numerical slack (m) on ``contact_tolerance``: distances come from GJK/EPA in floating point.
SLACK = 1e-9


@dataclass(frozen=True)
class ReparentJudgement:
    """Why a reparent was refused: ``kind`` is ``grasp`` or ``release``; ``distance`` (m)
    the smallest distance measured (to the hand, or to the nearest support ``near``)."""

    kind: str
    frame: str
    new_parent: str
    distance: float
    near: str | None
    message: str


_REACH: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def tool_reach(scene: SceneModel) -> float:
    """How far (m) the robot's geometry beyond the last planning-group joint reaches past
    the end-effector frame along its approach axis (+z), at the start configuration (from
    the geometries' bounding boxes: an upper bound).  Computed once per scene."""
    known = _REACH.get(scene)
    if known is not None:
        return known
    model, data = scene.model, scene.model.createData()
    pin.framesForwardKinematics(model, data, scene.start_q)
    T_ee = data.oMf[scene.robot_frame_id(scene.end_effector)]
    last = int(model.getJointId(scene.group[-1]))
    gm = scene.geometry_model
    best = 0.0
    for i in range(scene.n_robot_geometries):
        go = gm.geometryObjects[i]
        j = int(go.parentJoint)
        while j > 0 and j != last:
            j = int(model.parents[j])
        if j != last:
            continue
        geom = go.geometry
        geom.computeLocalAABB()
        lo, hi = np.asarray(geom.aabb_local.min_), np.asarray(geom.aabb_local.max_)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        M = T_ee.inverse() * data.oMi[int(go.parentJoint)] * go.placement
        z = (M.rotation @ corners.T)[2] + M.translation[2]
        best = max(best, float(z.max()))
    _REACH[scene] = best
    return best


def carrier_of(scene, state: SceneState, frame: str) -> str:
    """The robot frame ``frame`` hangs from in ``state`` (through other environment
    frames), or ``world`` when it does not hang from the robot."""
    cur = frame
    for _ in range(len(scene.frames) + 1):
        if cur not in scene.frames:
            return cur
        cur = state.parent(cur)
    return WORLD  # pragma: no cover - SceneState refuses cycles


def _subtree(scene, state: SceneState, frame: str) -> set[str]:
    """``frame`` and every environment frame below it in ``state``."""
    out = {frame}
    grew = True
    while grew:
        grew = False
        for f in scene.frames:
            if f not in out and state.parent(f) in out:
                out.add(f)
                grew = True
    return out


def _point_distance(checker: Checker, q: np.ndarray, frame: str, point: np.ndarray) -> float:
    """Signed distance (m) from ``point`` (world) to ``frame``'s geometry at ``q`` in the
    checker's current state (negative inside)."""
    pin.updateGeometryPlacements(checker.model, checker.data, checker.geometry_model, checker.geometry_data, q)
    g = checker.scene.env_geometry[frame]
    go = checker.geometry_model.geometryObjects[g]
    placed = checker.geometry_data.oMg[g]
    probe = coal.Sphere(1e-6)
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    res = coal.DistanceResult()
    tf_obj = coal.Transform3s(placed.rotation, placed.translation)
    tf_pt = coal.Transform3s(np.eye(3), np.asarray(point, dtype=np.float64))
    d = coal.distance(go.geometry, tf_obj, probe, tf_pt, req, res)
    return float(d) + 1e-6


def judge_reparent(
    checker: Checker, q: np.ndarray, before: SceneState, after: SceneState, frame: str, new_parent: str
) -> ReparentJudgement | None:
    """None when the reparent of ``frame`` to ``new_parent`` at ``q`` (``before`` the op,
    ``after`` it) is geometrically sound, else the refusal (see the module docstring)."""
    scene = checker.scene
    if frame not in scene.env_geometry:
        return None
    tol = float(scene.contact_tolerance)
    link = carrier_of(scene, after, frame)
    if link != WORLD:  # a grasp
        hand = frozenset(scene.gripper_links) | {link} | ({new_parent} if new_parent in scene.frames else set())
        d = checker.distance_between(q, frozenset({frame}), hand, after)
        if d <= tol + SLACK:
            return None
        ee = checker.frame_pose(scene.end_effector, q, after).translation
        inside = _point_distance(checker, q, frame, ee)
        reach = tool_reach(scene) + defaults.GRASP_STANDOFF
        if inside <= reach + tol + SLACK:
            return None
        owners = {n for pair in scene.pair_names for n in pair}
        shown = ", ".join(sorted(h for h in hand if h in owners)) or "the hand"
        dist = "no collision pair joins them" if not math.isfinite(d) else f"{d:.4f} m from {shown}"
        return ReparentJudgement(
            "grasp",
            frame,
            new_parent,
            d,
            None,
            f"grasp of {frame} by {new_parent} from afar: {frame} is {dist}, and the end effector "
            f"{scene.end_effector} is {inside:.4f} m outside it; a grasp needs the object touching the "
            f"hand within contact_tolerance {tol:g} m, or the end effector within the tool's reach "
            f"({reach:.4f} m) of it",
        )
    # a release: resting on a support the robot does not carry
    mine = _subtree(scene, after, frame)
    supports = [
        f for f in scene.frames if f not in mine and f in scene.env_geometry and carrier_of(scene, after, f) == WORLD
    ]
    best, near = math.inf, None
    order = ([new_parent] if new_parent in supports else []) + [f for f in supports if f != new_parent]
    for f in order:
        d = checker.distance_between(q, frozenset({frame}), frozenset({f}), after)
        if d < best:
            best, near = d, f
        if best <= tol + SLACK:
            return None
    onto = "" if new_parent == WORLD else f" onto {new_parent}"
    where = "no support in the scene" if near is None else f"{best:.4f} m from the nearest support, {near}"
    return ReparentJudgement(
        "release",
        frame,
        new_parent,
        best,
        near,
        f"release of {frame}{onto} in mid-air: it ends {where}; a release needs the object resting within "
        f"contact_tolerance {tol:g} m of a support",
    )
