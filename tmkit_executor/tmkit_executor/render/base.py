"""What every picture shares: output formats, colours, :class:`RenderError` and small helpers."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np

from tmkit_planner.planfile import Action, MotionPlan, Reparent

matplotlib.use("Agg", force=False)  # headless; harmless when a backend is already chosen


#: Output extensions of a storyboard (matplotlib's savefig formats).
STORYBOARD_FORMATS = (".png", ".svg", ".pdf")
#: Output extensions of an animation.
ANIMATION_FORMATS = (".gif",)
#: Output extensions of a joint plot.
PLOT_FORMATS = (".png", ".svg", ".pdf")
#: Where robot meshes come from: the URDF's collision or visual geometry.
MESH_SOURCES = ("collision", "visual")

ROBOT_RGB = np.array([0.74, 0.75, 0.78])
OUTLINE = "#1a1a1a"
GHOST = "#333333"
PATH = "#d9480f"
BG = "white"
# mplot3d cannot add or draw empty line collections: a zero-length stand-in
NO_SEGMENTS = np.zeros((1, 2, 3))


class RenderError(ValueError):
    """A plan cannot be drawn over a scene (message says why and what to fix)."""


def op_where(i: int, op: object) -> str:
    kind = {Action: "action", MotionPlan: "motion", Reparent: "reparent"}.get(type(op), "op")
    return f"op {i} ({kind})"


def check_ext(path: str | os.PathLike[str], allowed: Sequence[str], what: str) -> str:
    ext = Path(path).suffix.lower()
    if ext not in allowed:
        raise RenderError(f"{path}: unknown {what} format {ext or '(none)'!r}; use one of {', '.join(allowed)}")
    return ext


def ellipsize(s: str, n: int) -> str:
    return s if len(s) <= n else s[: n - 1] + "\u2026"
