"""The scene draft ``scene init`` writes: the YAML document, its gaps marked ``# FILL IN:`` (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from .urdftree import UrdfTree

#: Size (m) of the block the scene puts on the table.
BLOCK = 0.05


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


class Draft:
    """The scene document as the steps fill it in, and its gaps."""

    def __init__(self, tree: UrdfTree, path: Path, urdf: str, name: str | None):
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
        self.doc["frames"] = table_frames(x, y, top, floor_z, reach)

    def scene(self, urdf: str):
        from ..scene.model import SceneModel
        from ..scene.parse import parse_scene_text

        text = dump_yaml(self.doc)
        return SceneModel.from_spec(parse_scene_text(text, filename=f"<scene of {urdf}>", base_dir=Path.cwd()))

    def result(self, *, tip: str, ee: str, group: list[str], gripper: list[str], reach: float, out_dir) -> InitResult:
        robot = self.robot
        robot["urdf"] = file_ref(self.path, out_dir)
        if "srdf" in robot:
            robot["srdf"] = file_ref(Path(robot["srdf"]), out_dir)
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
        text = header + annotate(dump_yaml(self.doc), self.gaps)
        gaps = tuple(f"{'.'.join(k)}: {w}" for k, w in self.gaps)
        return InitResult(text, tuple(group), tip, ee, tuple(gripper), reach, gaps)


def annotate(text: str, gaps: list[tuple[tuple[str, ...], str]]) -> str:
    """``text`` (YAML as :func:`dump_yaml` writes it) with a ``# FILL IN:`` comment above the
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


def file_ref(path: Path, out_dir: str | Path | None) -> str:
    """How a scene file names ``path``: example-robot-data's short form, or a path from ``out_dir``."""
    import os

    from ..scene.paths import ERD_PREFIX, example_robot_data_share

    p = path.resolve()
    try:
        robots = (example_robot_data_share() / "example-robot-data" / "robots").resolve()
        return ERD_PREFIX + p.relative_to(robots).as_posix()
    except (FileNotFoundError, ValueError):
        pass
    if out_dir is None:
        return str(p)
    return os.path.relpath(p, Path(out_dir).resolve())


def dump_yaml(doc: dict) -> str:
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)


def table_frames(x: float, y: float, top: float, floor_z: float, reach: float) -> list[dict]:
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
