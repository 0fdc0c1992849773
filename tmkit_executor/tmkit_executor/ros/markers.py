"""The scene as ``visualization_msgs/MarkerArray`` for RViz and Foxglove.

:func:`scene_shapes` is ROS-free: the world pose, kind, size and color of every
environment object with geometry (held objects move with the hand, since poses
come from the scene graph at the given configuration) and, optionally, of the
robot's collision geometries.  :func:`to_marker_array` turns the shapes into
messages: boxes, cylinders and spheres as primitives, meshes as
``MESH_RESOURCE`` with a ``file://`` URI.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
from visualization_msgs.msg import Marker, MarkerArray

from tmkit_planner.checker import Checker
from tmkit_planner.scene import SceneState, pose_to_xyzquat

__all__ = ["OBJECTS_NS", "ROBOT_NS", "Shape", "scene_shapes", "to_marker_array"]

#: Marker namespaces.
OBJECTS_NS = "tmkit/objects"
ROBOT_NS = "tmkit/robot"

_ROBOT_COLOR = (0.75, 0.75, 0.8, 0.6)


@dataclass(frozen=True)
class Shape:
    """One drawable body: ``kind`` is box, cylinder, sphere or mesh.

    ``scale`` is the marker scale (box edges; cylinder 2r, 2r, length; sphere
    2r, 2r, 2r; mesh scale); ``pose`` is the world pose (x, y, z, qx, qy, qz, qw).
    """

    name: str
    kind: str
    scale: tuple[float, float, float]
    pose: tuple[float, ...]
    color: tuple[float, float, float, float]
    mesh: str | None = None
    robot: bool = False


def _geometry_shape(
    name: str, geom: coal.CollisionGeometry, mesh_path: str, mesh_scale, pose: pin.SE3, color
) -> Shape | None:
    xyzq = pose_to_xyzquat(pose)
    if isinstance(geom, coal.Box):
        he = np.asarray(geom.halfSide, dtype=float) * 2
        return Shape(name, "box", (float(he[0]), float(he[1]), float(he[2])), xyzq, color, robot=True)
    if isinstance(geom, coal.Cylinder):
        r, h = float(geom.radius), float(geom.halfLength) * 2
        return Shape(name, "cylinder", (2 * r, 2 * r, h), xyzq, color, robot=True)
    if isinstance(geom, coal.Sphere):
        r = float(geom.radius)
        return Shape(name, "sphere", (2 * r, 2 * r, 2 * r), xyzq, color, robot=True)
    if mesh_path and mesh_path.upper() not in ("BOX", "CYLINDER", "SPHERE", "CAPSULE"):
        s = [float(v) for v in mesh_scale]
        return Shape(name, "mesh", (s[0], s[1], s[2]), xyzq, color, mesh=mesh_path, robot=True)
    return None


def scene_shapes(checker: Checker, q: np.ndarray, state: SceneState, include_robot: bool = False) -> list[Shape]:
    """Every environment object with geometry at configuration ``q`` in scene state ``state``.

    With ``include_robot``, the robot's collision geometries too.  Uses (and
    overwrites) ``checker``'s Pinocchio data, so pass a Checker of the caller's own.
    """
    scene = checker.scene
    q = scene.check_q(q)
    out: list[Shape] = []
    for name, f in scene.frames.items():
        g = f.geometry
        if g is None:
            continue
        pose = checker.frame_pose(name, q, state)
        xyzq = pose_to_xyzquat(pose)
        if g.kind == "box":
            assert g.size is not None
            out.append(Shape(name, "box", tuple(g.size), xyzq, g.color))  # type: ignore[arg-type]
        elif g.kind == "cylinder":
            assert g.radius is not None and g.length is not None
            out.append(Shape(name, "cylinder", (2 * g.radius, 2 * g.radius, g.length), xyzq, g.color))
        elif g.kind == "sphere":
            assert g.radius is not None
            d = 2 * g.radius
            out.append(Shape(name, "sphere", (d, d, d), xyzq, g.color))
        elif g.kind == "mesh":
            out.append(Shape(name, "mesh", tuple(g.scale), xyzq, g.color, mesh=g.mesh))  # type: ignore[arg-type]
    if include_robot:
        gm = scene.geometry_model
        gdata = pin.GeometryData(gm)
        pin.updateGeometryPlacements(scene.model, checker.data, gm, gdata, q)
        for i in range(scene.n_robot_geometries):
            go = gm.geometryObjects[i]
            s = _geometry_shape(go.name, go.geometry, go.meshPath, go.meshScale, gdata.oMg[i], _ROBOT_COLOR)
            if s is not None:
                out.append(s)
    return out


def to_marker_array(shapes: list[Shape], stamp, frame_id: str = "world", delete_first: bool = False):
    """A ``MarkerArray`` of ``shapes`` (ids stable per name order); ``delete_first`` prepends DELETEALL."""
    kinds = {"box": Marker.CUBE, "cylinder": Marker.CYLINDER, "sphere": Marker.SPHERE, "mesh": Marker.MESH_RESOURCE}
    arr = MarkerArray()
    markers = []
    if delete_first:
        d = Marker()
        d.header.frame_id = frame_id
        d.header.stamp = stamp
        d.action = Marker.DELETEALL
        markers.append(d)
    ids: dict[str, int] = {}
    for s in shapes:
        m = Marker()
        m.header.frame_id = frame_id
        m.header.stamp = stamp
        m.ns = ROBOT_NS if s.robot else OBJECTS_NS
        ids[m.ns] = ids.get(m.ns, -1) + 1
        m.id = ids[m.ns]
        m.type = kinds[s.kind]
        m.action = Marker.ADD
        x, y, z, qx, qy, qz, qw = s.pose
        m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = qx, qy, qz, qw
        m.scale.x, m.scale.y, m.scale.z = (float(v) for v in s.scale)
        m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in s.color)
        m.frame_locked = False
        if s.mesh:
            m.mesh_resource = "file://" + s.mesh
            m.mesh_use_embedded_materials = False
        m.text = s.name
        markers.append(m)
    arr.markers = markers
    return arr


# --------------------------------------------------------------------------- robot_description

_MESH_URI = re.compile(r'(<mesh\b[^>]*?\bfilename\s*=\s*)(["\'])(.*?)\2', re.S)


def robot_description(scene) -> str:
    """The robot's URDF text for ``robot_description``, mesh URIs made absolute.

    Every mesh ``filename`` (``package://NAME/...`` as in example-robot-data, or a
    path relative to the URDF) becomes a ``file://`` URI of the mesh on this machine,
    so ``robot_state_publisher`` and RViz resolve it on a full install without a ROS
    package of that name.  A mesh that cannot be found raises ``FileNotFoundError``
    naming it, a URDF that cannot be read an ``OSError`` naming the file.
    """
    from tmkit_planner.files import FileRefused, read_urdf
    from tmkit_planner.scene import resolve_uri

    urdf = Path(scene.spec.robot.urdf)
    try:
        text, _ = read_urdf(urdf)
    except FileRefused as e:  # the node reports an unreadable URDF as it reports a missing mesh
        raise OSError(str(e)) from None
    missing: list[str] = []

    def fix(m: re.Match) -> str:
        uri = m.group(3)
        p = resolve_uri(uri, urdf.parent)
        if p is None:
            missing.append(uri)
            return m.group(0)
        return f"{m.group(1)}{m.group(2)}file://{p.resolve()}{m.group(2)}"

    out = _MESH_URI.sub(fix, text)
    if missing:
        raise FileNotFoundError(f"{urdf}: meshes not found: {', '.join(sorted(set(missing))[:5])}")
    return out
