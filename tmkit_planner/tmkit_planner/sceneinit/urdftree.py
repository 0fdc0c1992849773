"""The URDF as ``scene init`` reads it: links, joints, the chain to a tip, what moves what (ROS-free)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..files import FileRefused, read_urdf
from ..scene.errors import SceneError

_MOVING = ("revolute", "continuous", "prismatic")


_TOOL_NAMES = ("tcp", "grasp", "tool", "end_effector", "eef", "ee")


#: A branch with at most this many moving joints, or at most this long (m), is a finger, not an arm.
_FINGER_JOINTS = 2


_FINGER_LENGTH = 0.2


#: Words in the name of a gripper's one moving jaw (a joint, or the link it moves).
_JAW_NAMES = ("gripper", "finger", "jaw", "claw")


@dataclass(frozen=True)
class UrdfJoint:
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


class UrdfTree:
    def __init__(self, path: Path, shown: str):
        self.shown = shown
        try:
            _, root = read_urdf(path, shown)
        except FileRefused as e:
            raise SceneError(f"{shown}:{e.line}:{e.column}" if e.line else shown, "", e.reason) from None
        self.name = root.get("name") or path.stem
        self.links = [el.get("name", "") for el in root.findall("link")]
        self.joints: dict[str, UrdfJoint] = {}
        for j in root.findall("joint"):
            p, c = j.find("parent"), j.find("child")
            if p is None or c is None:
                raise SceneError(shown, "", f"joint {j.get('name')!r} has no <parent> or <child>")
            lim = j.find("limit")
            lo = float(lim.get("lower", "-inf")) if lim is not None else -math.inf
            hi = float(lim.get("upper", "inf")) if lim is not None else math.inf
            jt = UrdfJoint(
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
        self.children: dict[str, list[UrdfJoint]] = {ln: [] for ln in self.links}
        for j in self.joints.values():
            self.children.setdefault(j.parent, []).append(j)
        roots = [ln for ln in self.links if ln not in self.by_child]
        if len(roots) != 1:
            raise SceneError(shown, "", f"a URDF needs one root link, this one has {len(roots)}: {', '.join(roots)}")
        self.root = roots[0]

    def chain(self, link: str) -> list[UrdfJoint]:
        out: list[UrdfJoint] = []
        while link in self.by_child:
            j = self.by_child[link]
            out.append(j)
            link = j.parent
        return out[::-1]

    def depth(self, j: UrdfJoint) -> int:
        """Most moving joints on a path down from (and including) joint ``j``."""
        below = [self.depth(c) for c in self.children.get(j.child, [])]
        return int(j.moving) + (max(below) if below else 0)

    def length(self, j: UrdfJoint) -> float:
        """Longest path (m, joint origin to joint origin) down from (and including) joint ``j``."""
        below = [self.length(c) for c in self.children.get(j.child, [])]
        return j.length + (max(below) if below else 0.0)

    def is_arm(self, j: UrdfJoint) -> bool:
        """A branch with more than two moving joints and longer than a hand is an arm, not a finger."""
        return self.depth(j) > _FINGER_JOINTS and self.length(j) > _FINGER_LENGTH

    def is_jaw(self, j: UrdfJoint) -> bool:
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

    def find_tip(self) -> tuple[str, list[UrdfJoint]]:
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


def tool_link(tree: UrdfTree, tip: str) -> str:
    rigid = [ln for ln in tree.rigid(tip) if ln in tree.below(tip)]
    for key in _TOOL_NAMES:
        for ln in rigid:
            low = ln.lower()
            if key == "ee" and not (low.endswith("_ee") or low.startswith("ee_") or "_ee_" in low):
                continue
            if key in low:
                return ln
    return tip


def zero_config(tree: UrdfTree, gripper: list[str]) -> dict[str, float]:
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


def unmoved_links(tree: UrdfTree, group: set[str]) -> list[str]:
    """Links that no joint of ``group`` moves (the root first, in the URDF's order)."""
    out = [ln for ln in tree.links if not any(j.name in group for j in tree.chain(ln))]
    return sorted(out, key=lambda ln: ln != tree.root)


def touching_pairs(tree: UrdfTree) -> list[tuple[str, str]]:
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
