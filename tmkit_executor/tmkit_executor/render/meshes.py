"""Drawable triangles of the robot and the objects: :class:`SceneDrawing`."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from tmkit_planner.checker import Checker
from tmkit_planner.scene import SceneModel, SceneState, package_dirs

from .base import (
    MESH_SOURCES,
    ROBOT_RGB,
    RenderError,
)


def _box_triangles(size: Sequence[float], max_cell: float | None = None) -> np.ndarray:
    """Outward-facing triangles (m, 3, 3) of a box centred at the origin; faces
    larger than ``max_cell`` are split into a grid (better depth sorting)."""
    h = np.asarray(size, dtype=np.float64) / 2.0
    tris: list[np.ndarray] = []
    for axis in range(3):
        u_ax, v_ax = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            nu = 1 if max_cell is None else max(1, int(math.ceil(2 * h[u_ax] / max_cell)))
            nv = 1 if max_cell is None else max(1, int(math.ceil(2 * h[v_ax] / max_cell)))
            us = np.linspace(-h[u_ax], h[u_ax], nu + 1)
            vs = np.linspace(-h[v_ax], h[v_ax], nv + 1)
            for a in range(nu):
                for b in range(nv):
                    corners = []
                    for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = np.zeros(3)
                        p[axis] = sign * h[axis]
                        p[u_ax] = us[a + du]
                        p[v_ax] = vs[b + dv]
                        corners.append(p)
                    c = np.array(corners)
                    # orient outward: (c1-c0)x(c2-c0) along sign*axis
                    n = np.cross(c[1] - c[0], c[2] - c[0])
                    if n[axis] * sign < 0:
                        c = c[::-1]
                    tris.append(c[[0, 1, 2]])
                    tris.append(c[[0, 2, 3]])
    return np.array(tris)


def _cylinder_triangles(radius: float, length: float, n: int = 24) -> np.ndarray:
    """Outward triangles of a z-axis cylinder centred at the origin."""
    a = np.linspace(0.0, 2 * math.pi, n + 1)[:-1]
    ring = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], axis=1)
    ct, cb = np.array([0, 0, length / 2]), np.array([0, 0, -length / 2])
    top = ring + ct
    bot = ring + cb
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris.append([bot[i], bot[j], top[j]])
        tris.append([bot[i], top[j], top[i]])
        tris.append([ct, top[i], top[j]])
        tris.append([cb, bot[j], bot[i]])
    return np.array(tris)


def _sphere_triangles(radius: float, n_lat: int = 10, n_lon: int = 18) -> np.ndarray:
    """Outward triangles of a UV sphere centred at the origin."""
    th = np.linspace(0.0, math.pi, n_lat + 1)
    ph = np.linspace(0.0, 2 * math.pi, n_lon + 1)

    def p(i: int, j: int) -> np.ndarray:
        return radius * np.array(
            [math.sin(th[i]) * math.cos(ph[j]), math.sin(th[i]) * math.sin(ph[j]), math.cos(th[i])]
        )

    tris = []
    for i in range(n_lat):
        for j in range(n_lon):
            a, b, c, d = p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)
            if i > 0:
                tris.append([a, b, d])
            if i < n_lat - 1:
                tris.append([b, c, d])
    return np.array(tris)


def _mesh_arrays(geom: coal.BVHModelBase) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangle indices (m, 3) of a coal BVH mesh."""
    v = np.array(geom.vertices(), dtype=np.float64).reshape(-1, 3)
    f = np.empty((geom.num_tris, 3), dtype=np.int64)
    for i in range(geom.num_tris):
        t = geom.tri_indices(i)
        f[i] = (t[0], t[1], t[2])
    return v, f


def _decimate(v: np.ndarray, f: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering decimation down to at most ``max_faces`` triangles.

    Vertices are snapped to a grid (finer first, coarser until the face count
    fits), merged per cell at their mean, and collapsed or duplicate
    triangles are dropped.
    """
    if len(f) <= max_faces:
        return v, f
    lo = v.min(axis=0)
    ext = float((v.max(axis=0) - lo).max()) or 1.0
    cells = 64
    best = (v, f)
    while cells >= 3:
        cell = ext / cells
        key = np.floor((v - lo) / cell).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        nv = int(inv.max()) + 1
        sums = np.zeros((nv, 3))
        np.add.at(sums, inv, v)
        counts = np.bincount(inv, minlength=nv).astype(np.float64)
        v2 = sums / counts[:, None]
        f2 = inv[f]
        ok = (f2[:, 0] != f2[:, 1]) & (f2[:, 1] != f2[:, 2]) & (f2[:, 0] != f2[:, 2])
        f2 = f2[ok]
        if len(f2):
            _, first = np.unique(np.sort(f2, axis=1), axis=0, return_index=True)
            f2 = f2[np.sort(first)]
        best = (v2, f2)
        if len(f2) <= max_faces:
            break
        cells = int(cells * 0.8)
    return best


def _orient_outward(tris: np.ndarray) -> np.ndarray:
    """Flip all triangles when the mesh's signed volume is negative."""
    vol = float(np.einsum("ij,ij->i", tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum())
    return tris[:, ::-1] if vol < 0 else tris


def _normals(tris: np.ndarray) -> np.ndarray:
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    ln[ln == 0] = 1.0
    return n / ln


@dataclass
class Part:
    """One rigid drawable: triangles in its own frame, a color, its owner."""

    name: str
    tris: np.ndarray  # (m, 3, 3)
    normals: np.ndarray  # (m, 3)
    rgba: np.ndarray  # (4,)
    cull: bool  # back faces may be culled (closed, outward mesh)
    joint: int = 0  # robot parts: parent joint
    placement: pin.SE3 = field(default_factory=pin.SE3.Identity)
    frame: str | None = None  # environment parts: the frame
    box: tuple[float, float, float] | None = None  # environment boxes: full size


def _shape_triangles(geom: coal.CollisionGeometry, max_faces: int, max_cell: float | None) -> np.ndarray | None:
    if isinstance(geom, coal.BVHModelBase):
        v, f = _mesh_arrays(geom)
        if len(f) == 0:
            return None
        v, f = _decimate(v, f, max_faces)
        return _orient_outward(v[f])
    if isinstance(geom, coal.Box):
        return _box_triangles(2.0 * np.asarray(geom.halfSide), max_cell)
    if isinstance(geom, coal.Cylinder):
        return _cylinder_triangles(geom.radius, 2.0 * geom.halfLength)
    if isinstance(geom, coal.Capsule):
        r, hl = geom.radius, geom.halfLength
        cyl = _cylinder_triangles(r, 2 * hl)
        sph = _sphere_triangles(r, 6, 12)
        top = sph.copy()
        top[..., 2] += hl
        bot = sph.copy()
        bot[..., 2] -= hl
        return np.concatenate([cyl, top, bot])
    if isinstance(geom, coal.Sphere):
        return _sphere_triangles(geom.radius)
    if isinstance(geom, coal.Cone):
        return _cylinder_triangles(geom.radius, 2.0 * geom.halfLength, 16)
    return None


class SceneDrawing:
    """The drawable geometry of a scene, prepared once and posed per state.

    ``mesh`` selects the robot meshes (``"collision"``: the collision model the
    checker uses; ``"visual"``: the URDF's visual meshes, reloaded);
    ``max_faces`` caps the triangles per robot mesh (vertex clustering).
    A robot geometry that cannot be turned into triangles is drawn as a
    capsule between its joint and the next one.
    """

    def __init__(self, scene: SceneModel, mesh: str = "collision", max_faces: int = 400):
        if mesh not in MESH_SOURCES:
            raise RenderError(f"mesh source must be one of {', '.join(MESH_SOURCES)}, got {mesh!r}")
        self.scene = scene
        self.model = scene.model
        self.data = scene.model.createData()
        self.checker = Checker(scene)
        self.parts: list[Part] = []
        robot_geoms = self._robot_geometry_objects(mesh)
        missing_joints: set[int] = set()
        for go in robot_geoms:
            tris = _shape_triangles(go.geometry, max_faces, None)
            if tris is None:
                missing_joints.add(int(go.parentJoint))
                continue
            owner = self.model.frames[go.parentFrame].name
            # visual meshes are often open or inconsistently wound: no back-face culling
            cull = mesh == "collision" or not isinstance(go.geometry, coal.BVHModelBase)
            self.parts.append(
                Part(owner, tris, _normals(tris), np.r_[ROBOT_RGB, 1.0], cull, int(go.parentJoint), go.placement.copy())
            )
        for j in sorted(missing_joints):
            self._add_link_capsule(j)
        self.n_robot_parts = len(self.parts)
        for name, spec in scene.frames.items():
            g = spec.geometry
            if g is None:
                continue
            box = None
            if g.kind == "box" and g.size is not None:
                box = tuple(float(s) for s in g.size)
                tris = _box_triangles(g.size, max_cell=0.06)
            elif g.kind == "cylinder" and g.radius and g.length:
                tris = _cylinder_triangles(g.radius, g.length)
            elif g.kind == "sphere" and g.radius:
                tris = _sphere_triangles(g.radius)
            else:
                try:
                    shape = g.make_shape()
                except Exception:  # an unreadable mesh: draw nothing for it
                    continue
                tris = _shape_triangles(shape, 4 * max_faces, None)
                if tris is None:
                    continue
            self.parts.append(
                Part(name, tris, _normals(tris), np.asarray(g.color, dtype=np.float64), True, frame=name, box=box)
            )
        # robot-only bounding boxes in part frames, for quick view bounds
        self._corners = [self._bbox_corners(p.tris) for p in self.parts]
        self.sample_points: list[np.ndarray] = []
        for p in self.parts:
            v = np.unique(p.tris.reshape(-1, 3).round(5), axis=0)
            if len(v) > 120:
                v = v[np.linspace(0, len(v) - 1, 120).astype(int)]
            self.sample_points.append(v)

    # -- construction helpers

    def _robot_geometry_objects(self, mesh: str) -> list[pin.GeometryObject]:
        scene = self.scene
        if mesh == "collision":
            return list(scene.geometry_model.geometryObjects[: scene.n_robot_geometries])
        try:
            vis = pin.buildGeomFromUrdf(
                scene.model, scene.spec.robot.urdf, pin.GeometryType.VISUAL, package_dirs=package_dirs()
            )
        except (ValueError, RuntimeError, OSError) as e:
            raise RenderError(f"cannot load the visual meshes of {scene.spec.robot.urdf}: {e}") from None
        return list(vis.geometryObjects)

    def _add_link_capsule(self, joint: int) -> None:
        """Fallback: a thin capsule from joint ``joint`` to its first child joint."""
        children = [j for j in range(1, self.model.njoints) if self.model.parents[j] == joint]
        end = self.model.jointPlacements[children[0]].translation if children else np.array([0.0, 0.0, 0.05])
        length = float(np.linalg.norm(end))
        if length < 1e-6:
            return
        z = end / length
        x = np.cross(z, [1.0, 0.0, 0.0])
        if np.linalg.norm(x) < 1e-6:
            x = np.cross(z, [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], axis=1)
        tris = _shape_triangles(coal.Capsule(0.03, length), 0, None)
        assert tris is not None
        place = pin.SE3(R, end / 2.0)
        self.parts.append(
            Part(self.model.names[joint], tris, _normals(tris), np.r_[ROBOT_RGB, 1.0], True, joint, place)
        )

    @staticmethod
    def _bbox_corners(tris: np.ndarray) -> np.ndarray:
        pts = tris.reshape(-1, 3)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])

    # -- posing

    def poses(self, q: np.ndarray, state: SceneState) -> list[pin.SE3]:
        """World pose of every part at configuration ``q`` in ``state``."""
        q = self.scene.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        out: list[pin.SE3] = []
        for p in self.parts:
            if p.frame is None:
                out.append(self.data.oMi[p.joint] * p.placement)
            else:
                out.append(self.checker.frame_pose(p.frame, q, state))
        return out

    def end_effector_positions(self, qs: np.ndarray) -> np.ndarray:
        """World positions (n, 3) of the scene's end effector at configurations ``qs``."""
        fid = self.scene.robot_frame_id(self.scene.end_effector)
        out = np.empty((len(qs), 3))
        for i, q in enumerate(qs):
            pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=np.float64))
            out[i] = self.data.oMf[fid].translation
        return out

    def bounds(self, poses: list[pin.SE3], parts: Iterable[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned world bounds (lo, hi) of the given parts (default all)."""
        idx = range(len(self.parts)) if parts is None else parts
        pts = [self._corners[i] @ poses[i].rotation.T + poses[i].translation for i in idx]
        if not pts:
            return np.zeros(3), np.zeros(3)
        allp = np.concatenate(pts)
        return allp.min(axis=0), allp.max(axis=0)
