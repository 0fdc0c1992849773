"""Property values of robray statements and their arithmetic helpers."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .nodes import Loc


@dataclass(frozen=True)
class Sym:
    """A bare identifier used as a value (``shape box``, ``parent table``)."""

    name: str


@dataclass
class Prop:
    key: str
    value: Any  # float | str | Sym | tuple[float, ...]
    loc: Loc


@dataclass
class Class:
    props: dict[str, Prop]  # resolved: own over classes
    types: frozenset[str]


def show(v: Any) -> str:
    if isinstance(v, Sym):
        return v.name
    if isinstance(v, tuple):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return repr(v)


def rpy_to_quat(r: float, p: float, y: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of R = Rz(y) Ry(p) Rx(r) (roll, pitch, yaw about fixed axes)."""
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )
