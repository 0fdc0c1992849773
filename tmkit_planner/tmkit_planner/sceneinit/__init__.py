"""A scene to start from, written from a robot's URDF (``tmkit scene init``; ROS-free).

:func:`init_scene` reads a URDF and proposes what a scene file needs:

* **the planning group**: the moving joints (revolute, continuous, prismatic; not
  mimic) from the root to the *tip*.  The tip is ``tip`` when given, else found by
  walking down from the root: at a link where the tree splits into branches of two
  moving joints or fewer or 20 cm or shorter (a gripper's fingers), or at a leaf, the
  walk stops, and the tip is the child link of the last moving joint on the way; where
  branches are longer (two arms on a torso) the walk takes the one with most moving
  joints (the first in the file on a tie; pass ``tip`` for another).  A last moving joint
  named like a gripper's (``gripper``, ``finger``, ``jaw``, ``claw``) with nothing moving
  below it is a one-jaw gripper's jaw, not part of the arm.
* **the end effector**: a link rigidly attached to the tip named like a tool point
  (``tcp``, ``grasp``, ``tool``, ``end_effector``, ``eef``, ``ee``, in that order of
  preference), else the tip.
* **the gripper links**: the tip and every link below it.
* **the grasp frame** ``end_effector_grasp`` (a ``robot.tool_frames`` entry on the end
  effector, and the scene's ``end_effector``): its +z is the approach axis (from the
  tip toward the gripper's geometry, snapped to an axis of the end-effector frame within
  30 degrees; the end effector's +z without geometry below the tip), its +y the axis the
  fingers close along (between the first two finger branches), and its origin the
  fingertip midpoint: the gripper's geometry centre across the approach, its farthest
  point along it.  ``grasp_offset`` (metres, in the end-effector frame) overrides the
  origin.
* **a table and a block within reach**: the reach is the length of the chain from the
  first moving joint to the grasp point (the sum of its links' lengths); a table in
  front (+x) at half the reach (and 5 cm clear of the links that never move, such as a
  mobile base), its top at a fifth of the reach above the robot's root,
  a 5 cm block on it, and a floor.
* **the start configuration** ``ready``: the grasp frame 0.2 reach above the block,
  pointing down, by collision-checked IK from the URDF's zero configuration (joints
  outside the group: 0 within their limits, prismatic finger joints open, a hand's revolute
  joint at an end of its range when at 0 its links collide with the robot).  When none of
  six placements in front works, the table and block go under poses the grasp frame
  reaches pointing down, drawn from random configurations of the group (an arm that
  reaches down beside a body, one that faces another way), clear of the links that never move.
* **allowed collisions**: the floor against the links the group never moves, and link pairs that touch by
  construction: a joint's parent and child, links rigidly fixed to each other, and pairs
  that collide in every one of 100 random configurations.
  An SRDF beside the URDF (``../srdf/NAME*.srdf``, else the whole robot's whose name
  begins NAME: ``talos.srdf`` for ``talos_left_arm.urdf``) is named for its pairs too.

A step that finds nothing (no moving joint, a URDF Pinocchio cannot load, joints without
range, no ready pose) leaves a draft: what the other steps found, a ``# FILL IN:`` comment
at each gap and :attr:`InitResult.gaps`.  Errors are :class:`~tmkit_planner.scene.SceneError`
only where there is nothing to draft: an unreadable URDF with its ``file:line:col``, an
unknown ``tip`` with the links it could be.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..scene.errors import SceneError
from ..scene.joints import angle_model
from ..scene.paths import package_dirs, resolve_urdf
from .draft import Draft, InitResult
from .grasp import frame_id, geometry_points, grasp_frame
from .ready import always_colliding, find_ready, open_hand, said
from .urdftree import UrdfJoint, UrdfTree, tool_link, touching_pairs, unmoved_links, zero_config

__all__ = ["InitResult", "init_scene"]


def init_scene(
    urdf: str,
    *,
    tip: str | None = None,
    grasp_offset: tuple[float, float, float] | None = None,
    name: str | None = None,
    seed: int = 0,
    out_dir: str | Path | None = None,
) -> InitResult:
    """The YAML text of a scene for ``urdf`` (a path or ``package://`` URI); see the module doc.

    The scene names the URDF (and SRDF) as ``example-robot-data:...`` when it is one of
    example-robot-data's, else by a path relative to ``out_dir`` (where the scene will be
    written; absolute without it).  A step that fails leaves a draft: the text still holds
    what the other steps found, a ``# FILL IN:`` comment at each gap, and
    :attr:`InitResult.gaps` says what to fill in.  Raises SceneError only when there is
    no robot to draft (a URDF that cannot be read, an unknown ``tip``)."""
    path = resolve_urdf(urdf)
    tree = UrdfTree(path, urdf)
    draft = Draft(tree, path, urdf, name)
    fingers: list[UrdfJoint] = []
    if tip is None:
        try:
            tip, fingers = tree.find_tip()
        except SceneError as e:
            draft.gap(("robot", "group"), f"{e.message}: list the joints to plan for, root to tip, or pass --tip LINK")
            return draft.result(tip=tree.root, ee=tree.root, group=[], gripper=[], reach=0.0, out_dir=out_dir)
    elif tip not in tree.links:
        near = [ln for ln in tree.links if tip.lower() in ln.lower() or ln.lower() in tip.lower()]
        hint = f"; did you mean {', '.join(near[:5])}?" if near else f"; its links: {', '.join(tree.links[:30])}"
        raise SceneError(urdf, "--tip", f"no link {tip!r} in the URDF{hint}")
    else:
        kids = tree.children.get(tip, [])
        fingers = kids if len(kids) > 1 else []
    group = [j.name for j in tree.chain(tip) if j.moving]
    ee = tool_link(tree, tip)
    gripper = tree.below(tip)
    zero = zero_config(tree, gripper)
    draft.robot.update(group=group, gripper_links=gripper, configurations={"ready": dict(zero)})
    draft.set_tool_frame(ee, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    if not group:
        draft.gap(("robot", "group"), f"no moving joint between the root '{tree.root}' and '{tip}': pass --tip LINK")
        return draft.result(tip=tip, ee=ee, group=group, gripper=gripper, reach=0.0, out_dir=out_dir)
    frozen = [tree.joints[g].name for g in group if not tree.joints[g].upper > tree.joints[g].lower]
    try:
        model, gmodel = pin.buildModelsFromUrdf(
            str(path), package_dirs=package_dirs(), geometry_types=pin.GeometryType.COLLISION
        )
    except (ValueError, RuntimeError, OSError) as e:
        draft.gap(("robot", "urdf"), f"Pinocchio cannot load the URDF: {' '.join(str(e).split())}")
        draft.gap(("robot", "tool_frames"), "the grasp frame was not computed: set its pose on the end effector")
        draft.gap(("robot", "configurations"), "no ready pose was searched: write one")
        return draft.result(tip=tip, ee=ee, group=group, gripper=gripper, reach=0.0, out_dir=out_dir)
    amodel, _ = angle_model(model)
    q = np.zeros(amodel.nq)
    for jn, v in zero.items():
        if amodel.existJointName(jn):
            q[amodel.joints[amodel.getJointId(jn)].idx_q] = v
    data = amodel.createData()
    pin.framesForwardKinematics(amodel, data, q)
    T_ee = data.oMf[frame_id(amodel, ee)]
    R_grasp, origin = grasp_frame(tree, amodel, data, gmodel, tip, ee, fingers)
    if grasp_offset is not None:
        origin = np.asarray(grasp_offset, dtype=np.float64)
    rpy = [float(round(v, 12)) + 0.0 for v in pin.rpy.matrixToRpy(R_grasp)]
    draft.set_tool_frame(ee, [round(float(v), 6) + 0.0 for v in origin], rpy)
    # the reach: the chain's link lengths from the first moving joint to the grasp point
    first = tree.joints[group[0]]
    p_first = data.oMf[frame_id(amodel, first.child)].translation
    chain_ids = [amodel.getJointId(g) for g in group]
    reach = sum(float(np.linalg.norm(amodel.jointPlacements[j].translation)) for j in chain_ids[1:])
    grasp_world = T_ee.act(origin)
    last = data.oMi[chain_ids[-1]].translation
    reach += float(np.linalg.norm(grasp_world - last))
    root_z = float(data.oMf[frame_id(amodel, tree.root)].translation[2]) if amodel.existFrame(tree.root) else 0.0
    srdf_dir = path.parent.parent / "srdf"
    srdfs = sorted(srdf_dir.glob(f"{path.stem}*.srdf")) if srdf_dir.is_dir() else []
    if not srdfs and srdf_dir.is_dir():  # the whole robot's (talos.srdf for talos_reduced.urdf)
        srdfs = sorted(p for p in srdf_dir.glob("*.srdf") if path.stem.startswith(p.stem))
    if srdfs:
        draft.robot["srdf"] = str(srdfs[0])
    # the floor against what the planning group never moves (a base, its wheels, a pedestal)
    unmoved = unmoved_links(tree, set(group))
    allowed = [["floor", ln] for ln in unmoved] + [list(p) for p in touching_pairs(tree)]
    draft.doc["allowed_collisions"] = allowed
    if not reach > 0.05:
        draft.frames(0.5, 0.0, root_z + 0.1, root_z, 0.5)
        draft.gap(("frames",), f"the chain to '{tip}' is too short ({reach:.3g} m) for a table scene: place the table")
        draft.gap(("robot", "configurations"), "no ready pose was searched: write one")
        return draft.result(tip=tip, ee=ee, group=group, gripper=gripper, reach=reach, out_dir=out_dir)
    try:
        allowed += [list(p) for p in always_colliding(draft.robot, allowed, urdf, seed)]
    except (SceneError, ValueError, RuntimeError) as e:
        draft.gap(("allowed_collisions",), f"the pairs that always collide were not found: {said(e)}")
    draft.doc["allowed_collisions"] = allowed
    if frozen:
        draft.frames(float(p_first[0]) + 0.5 * reach, 0.0, root_z + 0.2 * reach, root_z, reach)
        draft.gap(
            ("robot", "configurations"),
            f"the URDF gives {', '.join(frozen)} no range (lower = upper): the group cannot move; "
            "fix the limits in the URDF, or pick another chain with --tip LINK",
        )
        return draft.result(tip=tip, ee=ee, group=group, gripper=gripper, reach=reach, out_dir=out_dir)
    try:
        draft.frames(float(p_first[0]) + 0.5 * reach, 0.0, root_z + 0.2 * reach, root_z, reach)
        zero = open_hand(draft, urdf, tree, zero, set(group), gripper)
    except (SceneError, ValueError, RuntimeError) as e:
        draft.gap(("robot", "configurations"), f"the hand's joints were not checked: {said(e)}")
    fixed_pts = geometry_points(amodel, data, gmodel, set(tree.rigid(tree.root)))
    front = float(np.vstack(fixed_pts)[:, 0].max()) if fixed_pts else -math.inf
    boxes = [(P.min(axis=0), P.max(axis=0)) for P in geometry_points(amodel, data, gmodel, set(unmoved))]
    found, last_error = find_ready(draft, urdf, zero, reach, root_z, float(p_first[0]), front, boxes, seed)
    if not found:
        draft.gap(
            ("robot", "configurations"),
            f"no collision-free ready pose above a block within reach: {last_error}; write "
            "configurations.ready by hand (any collision-free configuration within the limits, the "
            "grasp frame above block_a), or move the table under frames"
            + (
                f"; --tip LINK picks another chain than the one to {tip}"
                if len(tree.links) > len(tree.chain(tip)) + len(gripper) + 1
                else ""
            ),
        )
    return draft.result(tip=tip, ee=ee, group=group, gripper=gripper, reach=reach, out_dir=out_dir)
