"""What robray files parse into: frames, geometries, the scene, and located errors."""

from __future__ import annotations

from dataclasses import dataclass, field

#: ``isa`` names that need no ``class``: this project's frame types.
BUILTIN_TYPES = frozenset({"surface", "moveable", "stackable"})


class RobrayError(ValueError):
    """A located problem in a robray file: ``FILE:LINE:COL: message``."""

    def __init__(self, filename: str, line: int, column: int, message: str):
        self.filename = filename
        self.line = line
        self.column = column
        self.message = message
        super().__init__(f"{filename}:{line}:{column}: {message}")


@dataclass(frozen=True)
class Loc:
    filename: str
    line: int
    column: int

    def err(self, message: str) -> RobrayError:
        return RobrayError(self.filename, self.line, self.column, message)

    def __str__(self) -> str:
        return f"{self.filename}:{self.line}:{self.column}"


@dataclass(frozen=True)
class RobrayGeometry:
    """One geometry of a frame, attributes resolved through its classes."""

    shape: str  # box | sphere | cylinder | mesh
    dimension: tuple[float, ...] | None
    radius: float | None
    height: float | None
    mesh: str | None  # resolved absolute path for meshes
    scale: float
    color: tuple[float, float, float] | None
    alpha: float
    types: frozenset[str]
    collision: bool
    loc: Loc


@dataclass(frozen=True)
class RobrayFrame:
    """A fixed frame: its parent (None: world) and pose in it."""

    name: str
    parent: str | None
    translation: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]  # amino's order: x, y, z, w
    geometry: tuple[RobrayGeometry, ...]
    types: frozenset[str]
    loc: Loc


@dataclass
class RobrayScene:
    """The frames (in file order) and allowed-collision pairs of robray files."""

    frames: dict[str, RobrayFrame] = field(default_factory=dict)
    allowed_collisions: list[tuple[str, str, Loc]] = field(default_factory=list)
    files: list[str] = field(default_factory=list)
