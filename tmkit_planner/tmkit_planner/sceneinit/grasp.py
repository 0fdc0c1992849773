"""The grasp frame ``scene init`` proposes: approach and closing axes and the fingertip midpoint (ROS-free)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .urdftree import UrdfJoint, UrdfTree


def _snap(v: np.ndarray, degrees: float = 30.0) -> np.ndarray:
    """``v`` (unit) as the nearest coordinate axis when within ``degrees``, else itself."""
    k = int(np.argmax(np.abs(v)))
    if abs(v[k]) >= math.cos(math.radians(degrees)):
        out = np.zeros(3)
        out[k] = math.copysign(1.0, v[k])
        return out
    return v


def geometry_points(model, data, gmodel, links: set[str]) -> list[np.ndarray]:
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


def grasp_frame(tree: UrdfTree, model, data, gmodel, tip: str, ee: str, fingers: list[UrdfJoint]):
    """(rotation, origin) of the grasp frame in the end-effector frame ``ee`` (after FK):
    +z the approach, +y the closing axis, the origin at the fingertip midpoint."""
    T_ee = data.oMf[frame_id(model, ee)]
    R_ee = T_ee.rotation
    pts = geometry_points(model, data, gmodel, set(tree.below(tip)) - {tip})
    approach = np.array([0.0, 0.0, 1.0])
    origin = np.zeros(3)
    if pts:
        P = np.vstack(pts)
        d = P.mean(axis=0) - data.oMf[frame_id(model, tip)].translation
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
            fp = geometry_points(model, data, gmodel, set(tree.below(f.child)))
            c.append(np.vstack(fp).mean(axis=0) if fp else data.oMf[frame_id(model, f.child)].translation)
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


def frame_id(model, name: str) -> int:
    """The frame of link ``name`` (a link and a fixed joint may share a name: the link's)."""
    if model.existFrame(name, pin.FrameType.BODY):
        return model.getFrameId(name, pin.FrameType.BODY)
    return model.getFrameId(name)
