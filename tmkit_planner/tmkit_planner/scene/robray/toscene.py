"""Parsed robray frames as this project's scene frames (:class:`~tmkit_planner.scene.FrameSpec`)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ..paths import resolve_uri
from ..spec import FRAME_TYPES, WORLD, FrameSpec, GeometrySpec
from .nodes import RobrayError, RobrayScene


def scene_frames(rs: RobrayScene, start_index: int) -> list[FrameSpec]:
    """This project's frames for the frames of a parsed robray scene, numbered from ``start_index``.

    Amino's cylinders stand on their frame's origin; ours are centred, so a child
    frame ``NAME-cylinder`` half the height up holds the geometry.
    """
    out: list[FrameSpec] = []
    i = start_index
    for f in rs.frames.values():
        pose = tuple(float(v) for v in f.translation) + tuple(float(v) for v in f.quaternion)
        geoms = [g for g in f.geometry if g.collision]
        if len(geoms) > 1:
            raise RobrayError(
                f.loc.filename,
                f.loc.line,
                f.loc.column,
                f"frame '{f.name}' has {len(geoms)} geometries; one per frame is supported",
            )
        spec = None
        aux: FrameSpec | None = None
        if geoms:
            g = geoms[0]
            rgb = g.color if g.color is not None else (0.7, 0.7, 0.7)
            color = (float(rgb[0]), float(rgb[1]), float(rgb[2]), float(g.alpha))
            if g.shape == "box":
                spec = GeometrySpec("box", size=tuple(float(v) for v in g.dimension), color=color)  # type: ignore[arg-type]
            elif g.shape == "sphere":
                spec = GeometrySpec("sphere", radius=float(g.radius), color=color)  # type: ignore[arg-type]
            elif g.shape == "cylinder":
                # amino's cylinder stands on the frame origin; ours is centred: a child frame holds it
                aux = FrameSpec(
                    name=f"{f.name}-cylinder",
                    parent=f.name,
                    pose=(0.0, 0.0, float(g.height) / 2, 0.0, 0.0, 0.0, 1.0),  # type: ignore[arg-type]
                    geometry=GeometrySpec("cylinder", radius=float(g.radius), length=float(g.height), color=color),  # type: ignore[arg-type]
                    types=frozenset(),
                    index=0,
                )
            else:
                mesh = g.mesh
                p = resolve_uri(mesh, Path.cwd()) if mesh.startswith("package://") else Path(mesh)
                if p is None or not p.is_file():
                    raise RobrayError(g.loc.filename, g.loc.line, g.loc.column, f"mesh file not found: {mesh}")
                spec = GeometrySpec("mesh", mesh=str(p), scale=(g.scale,) * 3, color=color)  # type: ignore[arg-type]
        types = frozenset(t for t in f.types if t in FRAME_TYPES)
        out.append(FrameSpec(name=f.name, parent=f.parent or WORLD, pose=pose, geometry=spec, types=types, index=i))
        i += 1
        if aux is not None:
            out.append(replace(aux, index=i))
            i += 1
    return out
