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
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from .files import FileRefused, read_urdf
from .scene.errors import SceneError
from .scene.joints import angle_model
from .scene.paths import package_dirs, resolve_urdf

__all__ = ["InitResult", "init_scene"]

_MOVING = ("revolute", "continuous", "prismatic")
_TOOL_NAMES = ("tcp", "grasp", "tool", "end_effector", "eef", "ee")
#: A branch with at most this many moving joints, or at most this long (m), is a finger, not an arm.
_FINGER_JOINTS = 2
_FINGER_LENGTH = 0.2
#: Words in the name of a gripper's one moving jaw (a joint, or the link it moves).
_JAW_NAMES = ("gripper", "finger", "jaw", "claw")
#: Size (m) of the block the scene puts on the table.
BLOCK = 0.05


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    lower: float
    upper: float
    mimic: bool
    length: float = 0.0  # |origin xyz|: the distance from the parent link's frame

    @property
    def moving(self) -> bool:
        return self.type in _MOVING and not self.mimic


@dataclass(frozen=True)
class InitResult:
    """What :func:`init_scene` wrote: the scene's YAML text and the choices made."""

    text: str
    group: tuple[str, ...]
    tip: str
    end_effector: str
    gripper_links: tuple[str, ...]
    reach: float
    #: What is left to fill in (``key: what``), each marked ``# FILL IN:`` in ``text``;
    #: empty when the scene is complete.
    gaps: tuple[str, ...] = ()


class _Tree:
    def __init__(self, path: Path, shown: str):
        self.shown = shown
        try:
            _, root = read_urdf(path, shown)
        except FileRefused as e:
            raise SceneError(f"{shown}:{e.line}:{e.column}" if e.line else shown, "", e.reason) from None
        self.name = root.get("name") or path.stem
        self.links = [el.get("name", "") for el in root.findall("link")]
        self.joints: dict[str, _Joint] = {}
        for j in root.findall("joint"):
            p, c = j.find("parent"), j.find("child")
            if p is None or c is None:
                raise SceneError(shown, "", f"joint {j.get('name')!r} has no <parent> or <child>")
            lim = j.find("limit")
            lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
            hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
            jt = _Joint(
                j.get("name", ""),
                j.get("type", "fixed"),
                p.get("link", ""),
                c.get("link", ""),
                lo,
                hi,
                j.find("mimic") is not None,
                _origin_length(j),
            )
            self.joints[jt.name] = jt
        self.by_child = {j.child: j for j in self.joints.values()}
        self.children: dict[str, list[_Joint]] = {ln: [] for ln in self.links}
        for j in self.joints.values():
            self.children.setdefault(j.parent, []).append(j)
        roots = [ln for ln in self.links if ln not in self.by_child]
        if len(roots) != 1:
            raise SceneError(shown, "", f"a URDF needs one root link, this one has {len(roots)}: {', '.join(roots)}")
        self.root = roots[0]

    def chain(self, link: str) -> list[_Joint]:
        out: list[_Joint] = []
        while link in self.by_child:
            j = self.by_child[link]
            out.append(j)
            link = j.parent
        return out[::-1]

    def depth(self, j: _Joint) -> int:
        """Most moving joints on a path down from (and including) joint ``j``."""
        below = [self.depth(c) for c in self.children.get(j.child, [])]
        return int(j.moving) + (max(below) if below else 0)

    def length(self, j: _Joint) -> float:
        """Longest path (m, joint origin to joint origin) down from (and including) joint ``j``."""
        below = [self.length(c) for c in self.children.get(j.child, [])]
        return j.length + (max(below) if below else 0.0)

    def is_arm(self, j: _Joint) -> bool:
        """A branch with more than two moving joints and longer than a hand is an arm, not a finger."""
        return self.depth(j) > _FINGER_JOINTS and self.length(j) > _FINGER_LENGTH

    def is_jaw(self, j: _Joint) -> bool:
        """A last moving joint named like a gripper's (``gripper``, ``finger``, ``jaw``, ``claw``)
        with nothing moving below it and no longer than a hand: one jaw of a gripper."""
        named = any(w in f"{j.name} {j.child}".lower() for w in _JAW_NAMES)
        return j.moving and named and self.depth(j) == 1 and self.length(j) <= _FINGER_LENGTH

    def below(self, link: str) -> list[str]:
        out = [link]
        for j in self.children.get(link, []):
            out += self.below(j.child)
        return out

    def rigid(self, link: str) -> list[str]:
        """Links fixed to ``link`` (through fixed joints, either way), ``link`` first."""
        seen = [link]
        todo = [link]
        while todo:
            cur = todo.pop()
            nxt = [j.child for j in self.children.get(cur, []) if j.type == "fixed"]
            up = self.by_child.get(cur)
            if up is not None and up.type == "fixed":
                nxt.append(up.parent)
            for n in nxt:
                if n not in seen:
                    seen.append(n)
                    todo.append(n)
        return seen

    def find_tip(self) -> tuple[str, list[_Joint]]:
        """(tip link, the finger branches at the split below it)."""
        link = self.root
        last_moving_child = None
        while True:
            kids = self.children.get(link, [])
            if len(kids) == 1 and last_moving_child is not None and self.is_jaw(kids[0]):
                return last_moving_child, kids  # a one-jaw gripper: the jaw is not part of the arm
            arms = [j for j in kids if self.is_arm(j)]
            if len(kids) == 1 or arms:
                j = max(arms, key=self.depth) if arms and len(kids) > 1 else kids[0]
                if j.moving:
                    last_moving_child = j.child
                link = j.child
                continue
            fingers = kids if len(kids) > 1 else []
            if last_moving_child is None:
                raise SceneError(self.shown, "", f"no moving joint between the root '{self.root}' and '{link}'")
            return last_moving_child, fingers


def _origin_length(j: ET.Element) -> float:
    o = j.find("origin")
    if o is None:
        return 0.0
    try:
        xyz = [float(v) for v in (o.get("xyz") or "0 0 0").split()]
    except ValueError:
        return 0.0
    return float(np.linalg.norm(xyz)) if len(xyz) == 3 else 0.0


def _tool_link(tree: _Tree, tip: str) -> str:
    rigid = [ln for ln in tree.rigid(tip) if ln in tree.below(tip)]
    for key in _TOOL_NAMES:
        for ln in rigid:
            low = ln.lower()
            if key == "ee" and not (low.endswith("_ee") or low.startswith("ee_") or "_ee_" in low):
                continue
            if key in low:
                return ln
    return tip


def _snap(v: np.ndarray, degrees: float = 30.0) -> np.ndarray:
    """``v`` (unit) as the nearest coordinate axis when within ``degrees``, else itself."""
    k = int(np.argmax(np.abs(v)))
    if abs(v[k]) >= math.cos(math.radians(degrees)):
        out = np.zeros(3)
        out[k] = math.copysign(1.0, v[k])
        return out
    return v


def _geometry_points(model, data, gmodel, links: set[str]) -> list[np.ndarray]:
    """World AABB corners of the collision geometry of ``links`` (after FK)."""
    pts = []
    for go in gmodel.geometryObjects:
        if model.frames[go.parentFrame].name not in links:
            continue
        g = go.geometry
        g.computeLocalAABB()
        lo, hi = np.asarray(g.aabb_local.min_), np.asarray(g.aabb_local.max_)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        M = data.oMi[int(go.parentJoint)] * go.placement
        pts.append((M.rotation @ corners.T).T + M.translation)
    return pts


def _grasp_frame(tree: _Tree, model, data, gmodel, tip: str, ee: str, fingers: list[_Joint]):
    """(rotation, origin) of the grasp frame in the end-effector frame ``ee`` (after FK):
    +z the approach, +y the closing axis, the origin at the fingertip midpoint."""
    T_ee = data.oMf[_frame_id(model, ee)]
    R_ee = T_ee.rotation
    pts = _geometry_points(model, data, gmodel, set(tree.below(tip)) - {tip})
    approach = np.array([0.0, 0.0, 1.0])
    origin = np.zeros(3)
    if pts:
        P = np.vstack(pts)
        d = P.mean(axis=0) - data.oMf[_frame_id(model, tip)].translation
        if np.linalg.norm(d) >= 1e-6:
            approach = _snap(R_ee.T @ (d / np.linalg.norm(d)))
        local = (R_ee.T @ (P - T_ee.translation).T).T
        centre = local.mean(axis=0)
        origin = centre - (centre @ approach) * approach + float((local @ approach).max()) * approach
    # closing axis: between the first two finger branches, across the approach
    candidates = []
    if len(fingers) >= 2:
        c = []
        for f in fingers[:2]:
            fp = _geometry_points(model, data, gmodel, set(tree.below(f.child)))
            c.append(np.vstack(fp).mean(axis=0) if fp else data.oMf[_frame_id(model, f.child)].translation)
        v = R_ee.T @ (c[1] - c[0])
        v = v - (v @ approach) * approach
        if np.linalg.norm(v) > 1e-6:
            candidates.append(_snap(v / np.linalg.norm(v)))
    candidates += [np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])]
    for axis in candidates:
        v = axis - (axis @ approach) * approach
        if np.linalg.norm(v) > 1e-3:
            closing = v / np.linalg.norm(v)
            break
    return np.column_stack([np.cross(closing, approach), closing, approach]), origin


def _zero_config(tree: _Tree, gripper: list[str]) -> dict[str, float]:
    """Every non-mimic moving joint: 0 within its limits; a prismatic joint of the gripper
    (a finger) open, at its upper limit."""
    out: dict[str, float] = {}
    for j in tree.joints.values():
        if not j.moving:
            continue
        if j.type == "prismatic" and j.child in gripper and math.isfinite(j.upper):
            out[j.name] = j.upper
        else:
            out[j.name] = 0.0 if j.type == "continuous" else min(max(0.0, j.lower), j.upper)
    return out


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
    tree = _Tree(path, urdf)
    draft = _Draft(tree, path, urdf, name)
    fingers: list[_Joint] = []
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
    ee = _tool_link(tree, tip)
    gripper = tree.below(tip)
    zero = _zero_config(tree, gripper)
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
    T_ee = data.oMf[_frame_id(amodel, ee)]
    R_grasp, origin = _grasp_frame(tree, amodel, data, gmodel, tip, ee, fingers)
    if grasp_offset is not None:
        origin = np.asarray(grasp_offset, dtype=np.float64)
    rpy = [float(round(v, 12)) + 0.0 for v in pin.rpy.matrixToRpy(R_grasp)]
    draft.set_tool_frame(ee, [round(float(v), 6) + 0.0 for v in origin], rpy)
    # the reach: the chain's link lengths from the first moving joint to the grasp point
    first = tree.joints[group[0]]
    p_first = data.oMf[_frame_id(amodel, first.child)].translation
    chain_ids = [amodel.getJointId(g) for g in group]
    reach = sum(float(np.linalg.norm(amodel.jointPlacements[j].translation)) for j in chain_ids[1:])
    grasp_world = T_ee.act(origin)
    last = data.oMi[chain_ids[-1]].translation
    reach += float(np.linalg.norm(grasp_world - last))
    root_z = float(data.oMf[_frame_id(amodel, tree.root)].translation[2]) if amodel.existFrame(tree.root) else 0.0
    srdf_dir = path.parent.parent / "srdf"
    srdfs = sorted(srdf_dir.glob(f"{path.stem}*.srdf")) if srdf_dir.is_dir() else []
    if not srdfs and srdf_dir.is_dir():  # the whole robot's (talos.srdf for talos_reduced.urdf)
        srdfs = sorted(p for p in srdf_dir.glob("*.srdf") if path.stem.startswith(p.stem))
    if srdfs:
        draft.robot["srdf"] = str(srdfs[0])
    # the floor against what the planning group never moves (a base, its wheels, a pedestal)
    unmoved = _unmoved_links(tree, set(group))
    allowed = [["floor", ln] for ln in unmoved] + [list(p) for p in _touching_pairs(tree)]
    draft.doc["allowed_collisions"] = allowed
    if not reach > 0.05:
        draft.frames(0.5, 0.0, root_z + 0.1, root_z, 0.5)
        draft.gap(("frames",), f"the chain to '{tip}' is too short ({reach:.3g} m) for a table scene: place the table")
        draft.gap(("robot", "configurations"), "no ready pose was searched: write one")
        return draft.result(tip=tip, ee=ee, group=group, gripper=gripper, reach=reach, out_dir=out_dir)
    try:
        allowed += [list(p) for p in _always_colliding(draft.robot, allowed, urdf, seed)]
    except (SceneError, ValueError, RuntimeError) as e:
        draft.gap(("allowed_collisions",), f"the pairs that always collide were not found: {_said(e)}")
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
        zero = _open_hand(draft, urdf, tree, zero, set(group), gripper)
    except (SceneError, ValueError, RuntimeError) as e:
        draft.gap(("robot", "configurations"), f"the hand's joints were not checked: {_said(e)}")
    fixed_pts = _geometry_points(amodel, data, gmodel, set(tree.rigid(tree.root)))
    front = float(np.vstack(fixed_pts)[:, 0].max()) if fixed_pts else -math.inf
    boxes = [(P.min(axis=0), P.max(axis=0)) for P in _geometry_points(amodel, data, gmodel, set(unmoved))]
    found, last_error = _find_ready(draft, urdf, zero, reach, root_z, float(p_first[0]), front, boxes, seed)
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


def _said(e: BaseException) -> str:
    if isinstance(e, SceneError):
        return str(e)
    return getattr(e, "message", None) or " ".join(str(e).split())


def _frame_id(model, name: str) -> int:
    """The frame of link ``name`` (a link and a fixed joint may share a name: the link's)."""
    if model.existFrame(name, pin.FrameType.BODY):
        return model.getFrameId(name, pin.FrameType.BODY)
    return model.getFrameId(name)


def _open_hand(draft: _Draft, urdf: str, tree: _Tree, zero: dict[str, float], group: set[str], gripper: list[str]):
    """``zero`` with each hand joint (revolute, outside the group, a short branch: a gripper's,
    of either hand) at one end of its range when at 0 the links it moves collide with the
    robot (a gripper whose 0 is shut on itself)."""
    from .checker.core import Checker

    hand = [
        j
        for j in tree.joints.values()
        if j.moving and j.type == "revolute" and j.name not in group and not tree.is_arm(j)
        if math.isfinite(j.lower) and math.isfinite(j.upper)
    ]
    if not hand:
        return zero
    draft.robot["configurations"] = {"ready": dict(zero)}
    scene = draft.scene(urdf)
    checker = Checker(scene)
    robot = set(tree.links)

    def contact(values: dict[str, float], moved: set[str]) -> bool:
        pairs = checker.collisions(scene.q_from_dict(values))
        return any({a, b} <= robot and (a in moved or b in moved) for a, b in pairs)

    out = dict(zero)
    for j in hand:
        moved = set(tree.below(j.child))
        if not contact(out, moved):
            continue
        for end in (j.lower, j.upper):
            if not contact(out | {j.name: end}, moved):
                out[j.name] = end
                break
    return out


def _unmoved_links(tree: _Tree, group: set[str]) -> list[str]:
    """Links that no joint of ``group`` moves (the root first, in the URDF's order)."""
    out = [ln for ln in tree.links if not any(j.name in group for j in tree.chain(ln))]
    return sorted(out, key=lambda ln: ln != tree.root)


def _find_ready(
    draft: _Draft,
    urdf: str,
    zero: dict[str, float],
    reach: float,
    root_z: float,
    x_first: float,
    front: float,
    fixed_boxes: list,
    seed: int,
) -> tuple[bool, str]:
    """Place the table and block and find the ready pose above them (into ``draft``);
    (found, the last failure).  The fixed placements in front (+x) first, then poses of
    the grasp frame pointing down drawn from random configurations of the group."""
    from .checker.core import Checker
    from .motion.ik import IKSolver, MotionPlanningError

    last_error = ""
    down = np.diag([1.0, -1.0, -1.0])
    tries: list[tuple[float, float, float, float, pin.SE3, dict | None]] = []
    for frac, above in _PLACEMENTS:
        # the table at half the reach, nearer when the ready pose above the block is out of reach;
        # the table clears what never moves (a mobile base, a pedestal) by 5 cm
        dist = max(x_first + frac * reach, front + 0.05 + 0.2 * reach)
        top = root_z + 0.2 * reach
        tries.append((dist, 0.0, top, root_z, pin.SE3(down, np.array([dist, 0.0, top + BLOCK + above * reach])), None))
    sampled = False
    i = 0
    while i < len(tries):
        x, y, top, floor_z, target, seed_q = tries[i]
        i += 1
        draft.frames(x, y, top, floor_z, reach)
        draft.robot["configurations"] = {"ready": dict(zero)}
        try:
            scene = draft.scene(urdf)
            q0 = scene.start_q if seed_q is None else scene.q_from_dict(seed_q)
            sol = IKSolver(scene, Checker(scene)).solve(target, q0, seed=seed)
        except MotionPlanningError as e:
            last_error = e.message
        except (SceneError, ValueError, RuntimeError) as e:
            last_error = _said(e)
        else:
            lo, hi = scene.q_to_dict(scene.lower), scene.q_to_dict(scene.upper)
            values = {k: min(max(round(float(v), 4), lo[k]), hi[k]) + 0.0 for k, v in scene.q_to_dict(sol.q).items()}
            draft.robot["configurations"] = {"ready": {k: v for k, v in values.items() if k in zero}}
            final = draft.scene(urdf)
            if Checker(final).check(final.start_q).ok:
                return True, ""
            last_error = "the ready pose found collides once rounded"
        if i == len(tries) and not sampled:
            sampled = True
            try:
                tries += _sampled_placements(draft.scene(urdf), reach, root_z, fixed_boxes, seed)
            except (SceneError, ValueError, RuntimeError) as e:
                last_error = _said(e)
    draft.robot["configurations"] = {"ready": dict(zero)}
    return False, last_error


#: Random configurations of the group searched for poses of the grasp frame pointing down.
SAMPLED_CONFIGURATIONS = 2000
#: Largest angle (degrees) from straight down of a sampled grasp frame's approach.
_SAMPLED_TILT = 10.0
#: At most this many of them are tried as ready poses (a table and block under each).
SAMPLED_PLACEMENTS = 6


def _sampled_placements(scene, reach: float, root_z: float, fixed_boxes: list, seed: int) -> list:
    """Placements under poses the grasp frame reaches pointing down (within :data:`_SAMPLED_TILT` degrees),
    drawn from random configurations of the group: for robots whose arm does not reach
    down in front (+x) at the table's height (a humanoid's arm, an arm facing -y)."""
    rng = np.random.default_rng(seed)
    base = scene.start_q
    gi = np.asarray(scene.group_indices)
    qs = np.repeat(base[None, :], SAMPLED_CONFIGURATIONS, axis=0)
    qs[:, gi] = scene.random_q(rng, SAMPLED_CONFIGURATIONS)[:, gi]
    qs = scene.apply_mimics(qs)
    fid = scene.robot_frame_id("end_effector_grasp")
    d = scene.model.createData()
    found = []
    for q in qs:
        pin.framesForwardKinematics(scene.model, d, q)
        g = d.oMf[fid]
        if g.rotation[2, 2] > -math.cos(math.radians(_SAMPLED_TILT)):
            continue
        p = g.translation
        horizontal = float(np.hypot(p[0], p[1]))
        if horizontal < 0.15 * reach:  # over the robot's own base
            continue
        top = float(p[2]) - 0.1 * reach - BLOCK
        floor_z = min(root_z, top - 0.2 * reach)
        # the table (as _frames draws it) must stand clear of what never moves (legs, a base)
        lo = np.array([p[0] - 0.2 * reach, p[1] - 0.4 * reach, floor_z]) - 0.02
        hi = np.array([p[0] + 0.2 * reach, p[1] + 0.4 * reach, top]) + 0.02
        if any(bool(np.all(lo < b_hi) and np.all(b_lo < hi)) for b_lo, b_hi in fixed_boxes):
            continue
        ahead = 1.0 - float(p[0]) / horizontal  # 0 straight in front (+x), 2 behind
        score = abs(horizontal - 0.5 * reach) + 0.5 * abs(float(p[2]) - root_z) + 0.1 * reach * ahead
        found.append((score, q, pin.SE3(g), top, floor_z))
    found.sort(key=lambda t: t[0])
    out = []
    for _, q, g, top, floor_z in found[:SAMPLED_PLACEMENTS]:
        p = g.translation
        # the yaw a grasp of the block takes: a quarter turn's multiple (the block is a box)
        yaw = round(math.atan2(g.rotation[1, 0], g.rotation[0, 0]) / (0.5 * math.pi)) * 0.5 * math.pi
        R = pin.rpy.rpyToMatrix(0.0, 0.0, yaw) @ np.diag([1.0, -1.0, -1.0])
        out.append((float(p[0]), float(p[1]), top, floor_z, pin.SE3(R, p.copy()), scene.q_to_dict(q)))
    return out


class _Draft:
    """The scene document as the steps fill it in, and its gaps."""

    def __init__(self, tree: _Tree, path: Path, urdf: str, name: str | None):
        self.tree, self.path, self.urdf = tree, path, urdf
        self.robot: dict = {"urdf": str(path), "group": []}
        self.doc: dict = {
            "name": name or path.stem,
            "description": f"{tree.name}: a table and a block within reach (written by tmkit scene init)",
            "robot": self.robot,
            "contact_tolerance": 0.001,
            "frames": [],
            "allowed_collisions": [],
        }
        self.gaps: list[tuple[tuple[str, ...], str]] = []

    def gap(self, key: tuple[str, ...], what: str) -> None:
        self.gaps.append((key, what))

    def set_tool_frame(self, ee: str, translation: list[float], rpy: list[float]) -> None:
        frame = {"name": "end_effector_grasp", "parent": ee, "pose": {"translation": translation, "rpy": rpy}}
        order = ["urdf", "group", "tool_frames", "end_effector", "gripper_links", "configurations", "start", "srdf"]
        self.robot.update(tool_frames=[frame], end_effector="end_effector_grasp", start="ready")
        self.robot.setdefault("gripper_links", [])
        self.robot.setdefault("configurations", {"ready": {}})
        items = dict(self.robot)
        self.robot.clear()
        self.robot.update({k: items[k] for k in order if k in items})
        self.robot.update({k: v for k, v in items.items() if k not in order})

    def frames(self, x: float, y: float, top: float, floor_z: float, reach: float) -> None:
        self.doc["frames"] = _frames(x, y, top, floor_z, reach)

    def scene(self, urdf: str):
        from .scene.model import SceneModel
        from .scene.parse import parse_scene_text

        text = _dump(self.doc)
        return SceneModel.from_spec(parse_scene_text(text, filename=f"<scene of {urdf}>", base_dir=Path.cwd()))

    def result(self, *, tip: str, ee: str, group: list[str], gripper: list[str], reach: float, out_dir) -> InitResult:
        robot = self.robot
        robot["urdf"] = _file_ref(self.path, out_dir)
        if "srdf" in robot:
            robot["srdf"] = _file_ref(Path(robot["srdf"]), out_dir)
        header = (
            f"# A scene for {self.tree.name} written by `tmkit scene init {Path(self.urdf).name}`: check the choices "
            f"below\n# (planning group up to {tip}, end effector {ee}, the grasp frame, the table) and edit freely.\n"
            f"# Reach along the chain: {reach:.3f} m.  See docs/your-robot.md.\n"
        )
        if self.gaps:
            header += (
                f"# A DRAFT: {len(self.gaps)} thing{'s' if len(self.gaps) != 1 else ''} to fill in, "
                "each marked FILL IN below.\n"
            )
        text = header + _annotate(_dump(self.doc), self.gaps)
        gaps = tuple(f"{'.'.join(k)}: {w}" for k, w in self.gaps)
        return InitResult(text, tuple(group), tip, ee, tuple(gripper), reach, gaps)


def _annotate(text: str, gaps: list[tuple[tuple[str, ...], str]]) -> str:
    """``text`` (YAML as :func:`_dump` writes it) with a ``# FILL IN:`` comment above the
    line of each gap's key (``("robot", "configurations")``: that key of ``robot``)."""
    import textwrap

    lines = text.splitlines()
    notes: dict[int, list[str]] = {}
    for key, what in gaps:
        at, start = 0, 0
        for depth, k in enumerate(key):
            want = " " * (2 * depth) + f"{k}:"
            for n in range(start, len(lines)):
                if lines[n].startswith(want):
                    at, start = n, n + 1
                    break
        indent = " " * (2 * (len(key) - 1))
        wrapped = textwrap.wrap(what, width=96 - len(indent))
        notes.setdefault(at, []).extend(
            [f"{indent}# FILL IN: {wrapped[0]}", *(f"{indent}#   {w}" for w in wrapped[1:])]
        )
    out = []
    for n, line in enumerate(lines):
        out += notes.get(n, [])
        out.append(line)
    return "\n".join(out) + "\n"


#: (table distance, height of the ready pose above the block), as fractions of the reach, in the order tried.
_PLACEMENTS = ((0.5, 0.2), (0.45, 0.15), (0.4, 0.1), (0.55, 0.1), (0.35, 0.2), (0.3, 0.1))


def _file_ref(path: Path, out_dir: str | Path | None) -> str:
    """How a scene file names ``path``: example-robot-data's short form, or a path from ``out_dir``."""
    import os

    from .scene.paths import ERD_PREFIX, example_robot_data_share

    p = path.resolve()
    try:
        robots = (example_robot_data_share() / "example-robot-data" / "robots").resolve()
        return ERD_PREFIX + p.relative_to(robots).as_posix()
    except (FileNotFoundError, ValueError):
        pass
    if out_dir is None:
        return str(p)
    return os.path.relpath(p, Path(out_dir).resolve())


def _dump(doc: dict) -> str:
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)


def _frames(x: float, y: float, top: float, floor_z: float, reach: float) -> list[dict]:
    """A floor with its top at ``floor_z``, a table at (``x``, ``y``) with its top at
    ``top``, a block on it."""
    half = 0.2 * reach
    h = top - floor_z
    floor = round(2.0 * max(1.0, reach, abs(x) + 2 * half, abs(y) + 2 * half), 3)
    return [
        {
            "name": "floor",
            "parent": "world",
            "pose": {"translation": [0.0, 0.0, round(floor_z - 0.01, 6)]},
            "geometry": {"type": "box", "size": [floor, floor, 0.02], "color": "gray"},
            "types": ["surface"],
        },
        {
            "name": "table",
            "parent": "floor",
            "pose": {"translation": [round(x, 4), round(y, 4) + 0.0, round(0.5 * h + 0.01, 4)]},
            "geometry": {"type": "box", "size": [round(2 * half, 4), round(4 * half, 4), round(h, 4)], "color": "wood"},
            "types": ["surface"],
        },
        {
            "name": "block_a",
            "parent": "table",
            "pose": {"translation": [0.0, 0.0, round(0.5 * h + BLOCK / 2, 4)]},
            "geometry": {"type": "box", "size": [BLOCK, BLOCK, BLOCK], "color": "red"},
            "types": ["moveable", "stackable"],
        },
    ]


#: Random configurations in which a pair of links must collide to be taken as touching by construction.
ALWAYS_SAMPLES = 100


def _always_colliding(robot: dict, allowed: list, urdf: str, seed: int) -> list[tuple[str, str]]:
    """Link pairs that collide in every one of :data:`ALWAYS_SAMPLES` random configurations
    (within the limits): parts that overlap by construction (a telescoping torso), not
    collisions a motion could avoid."""
    from .checker.core import Checker
    from .scene.model import SceneModel
    from .scene.parse import parse_scene_text

    doc = {"robot": robot, "frames": [], "allowed_collisions": [p for p in allowed if "floor" not in p]}
    scene = SceneModel.from_spec(parse_scene_text(_dump(doc), filename=f"<robot of {urdf}>", base_dir=Path.cwd()))
    checker = Checker(scene)
    always: set[frozenset[str]] | None = None
    for q in scene.random_q(np.random.default_rng(seed), ALWAYS_SAMPLES):
        pairs = {frozenset(p) for p in checker.collisions(q) if p[0] != p[1]}
        always = pairs if always is None else always & pairs
        if not always:
            return []
    return [tuple(sorted(p)) for p in sorted(always or (), key=sorted)]  # type: ignore[misc]


def _touching_pairs(tree: _Tree) -> list[tuple[str, str]]:
    """Link pairs that touch by construction: each joint's parent and child, and links fixed to each other."""
    out: list[tuple[str, str]] = []
    seen: set[frozenset[str]] = set()

    def add(a: str, b: str) -> None:
        k = frozenset((a, b))
        if a != b and k not in seen:
            seen.add(k)
            out.append((a, b))

    for j in tree.joints.values():
        add(j.parent, j.child)
    for ln in tree.links:
        for other in tree.rigid(ln):
            add(ln, other)
    return out
