"""The 3D scene of the page (viser nodes): the robot's and the objects' bodies, made from the
model's geometry (mesh files loaded once), how a failed check shows on them (red), and the
initial camera."""

from __future__ import annotations

import contextlib
import io
import math
from dataclasses import dataclass

import numpy as np

from tmkit_planner.scene import SceneModel

from .model import Poser, RobotGeometry, Snapshot

__all__ = [
    "DEFAULT_ROBOT",
    "RED",
    "Bodies",
    "Body",
    "Camera",
    "SceneNodes",
    "default_camera",
    "place",
    "project",
    "rgb",
]

#: The color of a body in a failed check.
RED = (230, 40, 40)
#: The color of robot geometry that gives none.
DEFAULT_ROBOT = (0.85, 0.85, 0.88, 1.0)


def rgb(c) -> tuple[int, int, int]:
    return tuple(int(round(255 * max(0.0, min(1.0, float(v))))) for v in c[:3])  # type: ignore[return-value]


@dataclass(frozen=True)
class Camera:
    """A perspective camera: position, target, up, vertical field of view (rad)."""

    position: np.ndarray
    look_at: np.ndarray
    up: np.ndarray
    fov: float


def default_camera(model_scene) -> Camera:
    """The page's initial camera for a scene: the robot and its work space from the front-left, above."""
    from tmkit_planner.checker import Checker

    scene = model_scene
    ee = np.array(Checker(scene).frame_pose(scene.end_effector, scene.start_q).translation)
    target = np.array([ee[0] * 0.5, ee[1] * 0.5, max(0.3, ee[2] * 0.6)])
    return Camera(target + np.array([1.1, -1.3, 0.7]), target, np.array([0.0, 0.0, 1.0]), math.radians(55.0))


def project(points: np.ndarray, camera: Camera, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (n, 2) of world points seen by ``camera`` in a ``width`` x ``height`` view."""
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    f = camera.look_at - camera.position
    f = f / np.linalg.norm(f)
    r = np.cross(f, camera.up)
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    d = p - camera.position
    z = d @ f
    t = math.tan(camera.fov / 2)
    x = (d @ r) / (z * t * (width / height))
    y = (d @ u) / (z * t)
    return np.stack([(x + 1) / 2 * width, (1 - y) / 2 * height], axis=1)


@dataclass
class Body:
    """A scene node (``handle``) of one robot geometry or object."""

    handle: object
    red: object | None  # the red copy shown during a violation (meshes), or None (primitives recolor)
    color: tuple[int, int, int] | None


class Bodies:
    """The robot's and the objects' scene nodes in one scope: the server's (every viewer) or one
    client's (shadowing the server's nodes of the same names for that viewer only)."""

    def __init__(self, nodes: SceneNodes, sc):
        self.sc = sc
        self.robot = [nodes.robot_geometry(sc, g) for g in nodes.poser.geometries]
        self.objects = {n: nodes.object(sc, n) for n in nodes.poser.objects}
        self.drawn = -1

    def draw(self, poser: Poser, snap: Snapshot) -> None:
        bad = snap.bad_bodies
        for g, body, (p, wxyz) in zip(poser.geometries, self.robot, poser.robot_poses(snap.q), strict=True):
            place(body, p, wxyz, g.link in bad)
        for name, (p, wxyz) in poser.object_poses(snap.q, snap.state).items():
            place(self.objects[name], p, wxyz, name in bad)
        self.drawn = snap.version

    def remove(self) -> None:
        for b in [*self.robot, *self.objects.values()]:
            for h in (b.handle, b.red):
                if h is not None:
                    with contextlib.suppress(Exception):  # a client gone: its nodes went with it
                        h.remove()  # type: ignore[attr-defined]
        self.robot, self.objects = [], {}


def place(body: Body, p: np.ndarray, wxyz: np.ndarray, bad: bool) -> None:
    h = body.handle
    h.position = p  # type: ignore[attr-defined]
    h.wxyz = wxyz  # type: ignore[attr-defined]
    if body.red is not None:
        body.red.visible = bad  # type: ignore[attr-defined]
        h.visible = not bad  # type: ignore[attr-defined]
        if bad:
            body.red.position = p  # type: ignore[attr-defined]
            body.red.wxyz = wxyz  # type: ignore[attr-defined]
    elif body.color is not None:
        want = RED if bad else body.color
        if tuple(h.color) != want:  # type: ignore[attr-defined]
            h.color = want  # type: ignore[attr-defined]


class SceneNodes:
    """Makes the nodes of ``scene``'s robot geometries and objects (as ``poser`` lists them) in a
    viser scope: the server's or one client's."""

    def __init__(self, scene: SceneModel, poser: Poser):
        self.scene = scene
        self.poser = poser
        self._meshes: dict[str, tuple[bytes, object]] = {}

    def mesh(self, path: str):
        """(GLB bytes with the file's materials, one merged trimesh) of a mesh file, cached."""
        if path not in self._meshes:
            import trimesh

            try:
                loaded = trimesh.load(path)
            except Exception as e:
                raise RuntimeError(f"cannot load mesh {path}: {e}") from None
            buf = io.BytesIO()
            loaded.export(buf, file_type="glb")
            merged = loaded.to_mesh() if isinstance(loaded, trimesh.Scene) else loaded
            self._meshes[path] = (
                buf.getvalue(),
                (np.asarray(merged.vertices, dtype=np.float32), np.asarray(merged.faces, dtype=np.uint32)),
            )
        return self._meshes[path]

    def robot_geometry(self, sc, g: RobotGeometry) -> Body:
        """The node of robot geometry ``g`` in scope ``sc`` (a mesh also gets its red copy, hidden)."""
        name = f"/robot/{g.name}"
        color = rgb(g.color) if g.color is not None else None
        if g.kind == "mesh":
            glb, (verts, faces) = self.mesh(g.mesh_path)
            if color is None:
                h = sc.add_glb(name, glb, scale=g.scale)
            else:
                h = sc.add_mesh_simple(name, verts * g.scale, faces, color=color)
            red = sc.add_mesh_simple(f"/robot_bad/{g.name}", verts * g.scale, faces, color=RED, visible=False)
            return Body(h, red, color)
        c = color or rgb(DEFAULT_ROBOT)
        if g.kind == "box":
            h = sc.add_box(name, color=c, dimensions=g.size)
        elif g.kind == "cylinder":
            h = sc.add_cylinder(name, radius=g.size[0], height=g.size[1], color=c)
        else:
            h = sc.add_icosphere(name, radius=g.size[0], color=c)
        return Body(h, None, c)

    def object(self, sc, name: str) -> Body:
        """The node of the scene's object ``name`` in scope ``sc``."""
        geom = self.scene.frames[name].geometry
        assert geom is not None
        color = rgb(geom.color)
        opacity = float(geom.color[3]) if geom.color[3] < 1 else None
        node = f"/objects/{name}"
        if geom.kind == "box":
            h = sc.add_box(node, color=color, dimensions=tuple(geom.size), opacity=opacity)
        elif geom.kind == "cylinder":
            h = sc.add_cylinder(node, radius=geom.radius, height=geom.length, color=color, opacity=opacity)
        elif geom.kind == "sphere":
            h = sc.add_icosphere(node, radius=geom.radius, color=color, opacity=opacity)
        else:
            _, (verts, faces) = self.mesh(geom.mesh)
            h = sc.add_mesh_simple(node, verts * np.asarray(geom.scale), faces, color=color, opacity=opacity)
        return Body(h, None, color)
