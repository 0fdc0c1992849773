"""A bare URDF as a scene robot (TMKit's way) and amino's names for its links and joints."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ..files import FileRefused, read_urdf
from .errors import SceneError
from .paths import resolve_urdf
from .spec import RobotSpec


def is_urdf(arg: str) -> bool:
    """True for a URDF path or ``package://`` URI argument (``.urdf``, ``.urdf.xml``)."""
    a = os.fspath(arg)
    return a.endswith(".urdf") or a.endswith(".urdf.xml")


@dataclass(frozen=True)
class _UrdfInfo:
    links: tuple[str, ...]
    joints: Mapping[str, tuple[str, str, str, float, float, bool]]  # name -> (type, parent, child, lower, upper, mimic)


def urdf_info(path: str) -> _UrdfInfo:
    try:
        _, root = read_urdf(path)
    except FileRefused as e:
        raise SceneError(path, "", f"cannot read URDF: {e}") from None
    links = tuple(el.get("name", "") for el in root.findall("link"))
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
    info = urdf_info(str(path))
    if grasp_link is None:
        depth = {ln: len(_chain(info, ln)) for ln in info.links}
        grasp_link = max(info.links, key=lambda ln: depth[ln]) if info.links else None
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
