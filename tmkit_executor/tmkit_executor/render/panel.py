"""Drawing one scene into a 3D axes (shading, outlines, the hand's path): :class:`Panel`."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from tmkit_planner.scene import SceneState

from .base import (
    GHOST,
    NO_SEGMENTS,
    OUTLINE,
    PATH,
)
from .camera import View
from .meshes import Part, SceneDrawing


def shade(rgb: np.ndarray, normals: np.ndarray, light: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Flat Lambert + a faint Blinn highlight; ``rgb`` (m, 3) or (3,)."""
    d = np.clip(normals @ light, 0.0, 1.0)
    hv = light + eye
    hv = hv / np.linalg.norm(hv)
    s = np.clip(normals @ hv, 0.0, 1.0) ** 24
    c = rgb * (0.42 + 0.58 * d)[:, None] + 0.18 * s[:, None]
    return np.clip(c, 0.0, 1.0)


def _corner(ix: int, iy: int, iz: int) -> int:
    return ix * 4 + iy * 2 + iz


# the 12 box edges: (corner a, corner b, (axis, side) of the two faces that meet there)
_BOX_EDGES: list[tuple[int, int, tuple[tuple[int, int], tuple[int, int]]]] = []
for _ax in range(3):
    _o1, _o2 = [a for a in range(3) if a != _ax]
    for _s1 in (0, 1):
        for _s2 in (0, 1):
            _ia = [0, 0, 0]
            _ia[_o1], _ia[_o2] = _s1, _s2
            _ib = list(_ia)
            _ib[_ax] = 1
            _BOX_EDGES.append((_corner(*_ia), _corner(*_ib), ((_o1, _s1), (_o2, _s2))))


def outline_segments(part: Part, pose: pin.SE3, eye: np.ndarray, grow: float = 0.0) -> np.ndarray:
    """The visible edges (k, 2, 3) of a part's box (or its bounding box), in the world.

    An edge is visible when one of the two faces meeting there faces the camera.
    """
    if part.box is not None:
        h = np.asarray(part.box) / 2.0 + grow
        lo, hi = -h, h
    else:
        pts = part.tris.reshape(-1, 3)
        lo, hi = pts.min(axis=0) - grow, pts.max(axis=0) + grow
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w = c @ pose.rotation.T + pose.translation
    facing = pose.rotation.T @ eye  # camera direction in the part frame
    segs = []
    for a, b, faces in _BOX_EDGES:
        if any((facing[axis] > 1e-9) if side else (facing[axis] < -1e-9) for axis, side in faces):
            segs.append([w[a], w[b]])
    return np.array(segs).reshape(-1, 2, 3)


class Panel:
    """One 3D axes showing the scene; artists made once, updated per draw."""

    def __init__(self, fig: Figure, rect: Sequence[float], drawing: SceneDrawing, view: View, label_size: float = 8.0):
        self.drawing = drawing
        self.view = view
        self.label_size = label_size
        ax = fig.add_axes(rect, projection="3d")
        ax.set_proj_type("ortho")
        ax.computed_zorder = False
        ax.set_axis_off()
        ax.view_init(elev=view.elev, azim=view.azim)
        self.ax = ax
        if not view.fitted:
            view = self._fit(view)
            self.view = view
        self._apply(view)
        ax.patch.set_alpha(0.0)
        self._ground = None
        if view.ground and view.ground_rect is not None:
            rgba = np.mean([drawing.parts[g].rgba for g in view.ground], axis=0)
            pale = 0.6 + 0.4 * np.asarray(rgba[:3])  # a pale version of the floor color
            x0, y0, x1, y1 = view.ground_rect
            z = view.ground_z
            quad = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
            self._ground = Poly3DCollection(
                [quad], facecolors=[(*pale, 1.0)], edgecolors=[(0.78, 0.78, 0.78, 1.0)], linewidths=0.6, zorder=0
            )
            ax.add_collection3d(self._ground, autolim=False)
        self._mesh = Poly3DCollection(np.zeros((1, 3, 3)), zorder=1, linewidths=0.6, zsort="average")
        ax.add_collection3d(self._mesh, autolim=False)
        self._path = Line3DCollection(NO_SEGMENTS, colors=[PATH], linewidths=1.1, linestyles="-", alpha=0.8, zorder=2)
        ax.add_collection3d(self._path, autolim=False)
        self._ghost = Line3DCollection(
            NO_SEGMENTS, colors=[GHOST], linewidths=1.1, linestyles=(0, (3.0, 2.0)), zorder=3
        )
        ax.add_collection3d(self._ghost, autolim=False)
        self._outline = Line3DCollection(NO_SEGMENTS, colors=[OUTLINE], linewidths=1.0, zorder=4)
        ax.add_collection3d(self._outline, autolim=False)
        self._labels: list = []

    def _apply(self, view: View) -> None:
        ax = self.ax
        ax.set_xlim(view.lo[0], view.hi[0])
        ax.set_ylim(view.lo[1], view.hi[1])
        ax.set_zlim(view.lo[2], view.hi[2])
        ax.set_box_aspect(tuple(np.maximum(view.hi - view.lo, 1e-6)), zoom=view.zoom)

    def _project(self, pts: np.ndarray) -> np.ndarray:
        ax = self.ax
        xs, ys, _ = proj3d.proj_transform(pts[:, 0], pts[:, 1], pts[:, 2], ax.get_proj())
        return ax.transData.transform(np.stack([xs, ys], axis=1))

    def _fit(self, view: View, fill: float = 0.96) -> View:
        """Shift the limits and zoom so that ``view.points`` fill this axes, centred."""
        from dataclasses import replace

        self._apply(replace(view, zoom=1.0))
        pts = view.points if len(view.points) else np.array([view.lo, view.hi])
        disp = self._project(pts)
        # mplot3d shrinks the axes to a square; fill the whole rectangle it was given
        bb = self.ax.get_position(original=True).transformed(self.ax.figure.transFigure)
        dmin, dmax = disp.min(axis=0), disp.max(axis=0)
        off = (dmin + dmax) / 2.0 - np.array([(bb.x0 + bb.x1) / 2.0, (bb.y0 + bb.y1) / 2.0])
        size = np.maximum(dmax - dmin, 1.0)
        # screen right/up in the world, and their pixel images, to turn the offset into a shift
        a, e = math.radians(view.azim), math.radians(view.elev)
        right = np.array([-math.sin(a), math.cos(a), 0.0])
        up = np.array([-math.sin(e) * math.cos(a), -math.sin(e) * math.sin(a), math.cos(e)])
        c = (view.lo + view.hi) / 2.0
        p = self._project(np.array([c, c + right, c + up]))
        M = np.stack([p[1] - p[0], p[2] - p[0]], axis=1)
        try:
            u, v = np.linalg.solve(M, off)
        except np.linalg.LinAlgError:
            u, v = 0.0, 0.0
        shift = u * right + v * up
        zoom = float(min(bb.width / size[0], bb.height / size[1])) * fill
        return replace(view, lo=view.lo + shift, hi=view.hi + shift, zoom=zoom, fitted=True)

    def draw(
        self,
        q: np.ndarray,
        state: SceneState,
        highlight: Sequence[str] = (),
        ghosts: Sequence[tuple[str, pin.SE3]] = (),
        path: np.ndarray | None = None,
    ) -> None:
        """Pose everything at ``q``/``state``; outline and label ``highlight``
        frames, dash ``ghosts`` (frame, old pose), trace ``path`` (n, 3)."""
        d = self.drawing
        view = self.view
        eye, light = view.eye, view.light
        poses = d.poses(q, state)
        tri_list: list[np.ndarray] = []
        col_list: list[np.ndarray] = []
        by_name: dict[str, int] = {}
        for i, (part, T) in enumerate(zip(d.parts, poses, strict=True)):
            if part.frame is not None:
                by_name[part.frame] = i
            if i in view.ground or i in view.walls:
                continue
            R, p = T.rotation, T.translation
            n = part.normals @ R.T
            keep = (n @ eye) > -1e-6 if part.cull else np.ones(len(n), dtype=bool)
            if not keep.any():
                continue
            tri_list.append(part.tris[keep] @ R.T + p)
            col_list.append(shade(part.rgba[:3], n[keep], light, eye))
        if tri_list:
            tris = np.concatenate(tri_list)
            rgb = np.concatenate(col_list)
        else:
            tris, rgb = np.zeros((1, 3, 3)), np.ones((1, 3))
        rgba = np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1)
        self._mesh.set_verts(tris)
        self._mesh.set_facecolor(rgba)
        self._mesh.set_edgecolor(rgba)
        # highlights
        segs = [outline_segments(d.parts[by_name[f]], poses[by_name[f]], eye, 0.005) for f in highlight if f in by_name]
        self._outline.set_segments(np.concatenate(segs) if segs else NO_SEGMENTS)
        gsegs = [outline_segments(d.parts[by_name[f]], T, eye, 0.0) for f, T in ghosts if f in by_name]
        self._ghost.set_segments(np.concatenate(gsegs) if gsegs else NO_SEGMENTS)
        if path is not None and len(path) >= 2:
            self._path.set_segments(np.stack([path[:-1], path[1:]], axis=1))
        else:
            self._path.set_segments(NO_SEGMENTS)
        for t in self._labels:
            t.remove()
        self._labels = []
        top = view.hi[2] - view.lo[2]
        for f in highlight:
            if f not in by_name:
                continue
            i = by_name[f]
            p = poses[i].translation
            _lo, hi = d.bounds(poses, [i])
            color = d.parts[i].rgba
            txt = self.ax.text(
                p[0],
                p[1],
                hi[2] + 0.05 * top,
                f,
                fontsize=self.label_size,
                ha="center",
                va="bottom",
                zorder=5,
                color="#111111",
                bbox=dict(boxstyle="round,pad=0.18", fc=(1, 1, 1, 0.85), ec=tuple(color[:3]), lw=1.2),
            )
            self._labels.append(txt)
