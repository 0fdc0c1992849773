"""Storyboards: the scene at the start and after every action, one panel each (:func:`render_storyboard`)."""

from __future__ import annotations

import itertools
import math
import os
import time
from dataclasses import dataclass

import matplotlib
import matplotlib.patches
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tmkit_planner.planfile import Action, Plan
from tmkit_planner.scene import SceneModel

from .base import (
    BG,
    GHOST,
    OUTLINE,
    PATH,
    STORYBOARD_FORMATS,
    check_ext,
    ellipsize,
)
from .camera import auto_view
from .meshes import SceneDrawing
from .panel import Panel
from .steps import plan_steps


@dataclass(frozen=True)
class PanelLayout:
    """One storyboard panel: its step, caption, moved frames and pixel box
    ``(left, top, right, bottom)`` in the written image (PNG)."""

    index: int
    caption: str
    moved: tuple[str, ...]
    box: tuple[int, int, int, int]


@dataclass(frozen=True)
class StoryboardLayout:
    """What :func:`render_storyboard` drew: grid shape, panels, image size (px)."""

    path: str
    rows: int
    columns: int
    panels: tuple[PanelLayout, ...]
    width: int
    height: int
    seconds: float = 0.0
    #: frames of the walls left out of the picture (:func:`~.camera.auto_view`)
    walls: tuple[str, ...] = ()


def _grid(n: int, columns: int | None) -> tuple[int, int]:
    if columns is None:
        columns = n if n <= 4 else (4 if n <= 8 else 5)
    columns = max(1, min(columns, n))
    return int(math.ceil(n / columns)), columns


def render_storyboard(
    scene: SceneModel,
    plan: Plan,
    path: str | os.PathLike[str],
    *,
    start: object = None,
    title: str | None = None,
    columns: int | None = None,
    panel_size: tuple[float, float] = (4.0, 3.3),
    dpi: int = 100,
    mesh: str = "collision",
    max_faces: int = 400,
    azim: float | None = None,
    elev: float | None = None,
    drawing: SceneDrawing | None = None,
) -> StoryboardLayout:
    """Draw the scene at the start and after every action of ``plan`` to ``path``.

    The format follows the extension (``.png``, ``.svg``, ``.pdf``).  Each panel
    is captioned with its action (``"1. UNSTACK block_c block_a"``), outlines
    and labels the objects the action moved, dashes where they were before and
    traces the end effector's path during the action.  ``panel_size`` is in
    inches; the image is ``columns * panel_size[0] * dpi`` pixels wide.
    Returns the :class:`StoryboardLayout`; raises :class:`RenderError`.
    """
    t_start = time.perf_counter()
    check_ext(path, STORYBOARD_FORMATS, "storyboard")
    steps = plan_steps(scene, plan, start)
    d = drawing or SceneDrawing(scene, mesh=mesh, max_faces=max_faces)
    configs = [(s.q, s.state) for s in steps]
    paths = [d.end_effector_positions(_densify(s.motions)) if len(s.motions) else None for s in steps]
    pts = [p for p in paths if p is not None]
    view = auto_view(d, configs, np.concatenate(pts) if pts else None, azim=azim, elev=elev)

    n = len(steps)
    rows, cols = _grid(n, columns)
    pw, ph = panel_size
    title_h = 0.55
    cap_h = 0.30
    fig_w = cols * pw
    fig_h = rows * (ph + cap_h) + title_h
    fig = Figure(figsize=(fig_w, fig_h), dpi=dpi, facecolor=BG)
    FigureCanvasAgg(fig)
    n_actions = sum(1 for op in plan.ops if isinstance(op, Action))
    if title is None:
        title = f"{scene.name}: {n_actions} action{'s' if n_actions != 1 else ''}"
    fig.text(0.5, 1 - (title_h * 0.5) / fig_h, title, ha="center", va="center", fontsize=13, weight="bold")
    _storyboard_legend(fig, 1 - (title_h * 0.5) / fig_h)
    walls = tuple(dict.fromkeys(d.parts[i].frame or "?" for i in view.walls))
    if walls:  # said where they would have been: the picture is framed without them
        fig.text(
            0.006,
            1 - (title_h * 0.5) / fig_h,
            ellipsize(f"not drawn (walls): {', '.join(walls)}", 60),
            ha="left",
            va="center",
            fontsize=8,
            color="#555555",
        )
    panels: list[PanelLayout] = []
    W, H = int(round(fig_w * dpi)), int(round(fig_h * dpi))
    for k, step in enumerate(steps):
        r, c = divmod(k, cols)
        left = c * pw / fig_w
        top_in = title_h + r * (ph + cap_h)
        bottom = 1 - (top_in + cap_h + ph) / fig_h
        rect = (left, bottom, pw / fig_w, ph / fig_h)
        # panel frame + caption
        fig.patches.append(
            matplotlib.patches.FancyBboxPatch(
                (left + 0.004, bottom + 0.004),
                pw / fig_w - 0.008,
                (ph + cap_h) / fig_h - 0.008,
                boxstyle="round,pad=0,rounding_size=0.004",
                transform=fig.transFigure,
                fc="#f7f7f5",
                ec="#d0d0d0",
                lw=0.8,
                zorder=-10,
            )
        )
        panel = Panel(fig, rect, d, view)
        view = panel.view  # fitted by the first panel, shared by all
        ghosts = []
        if step.index > 0:
            before = d.poses(step.q_before, step.state_before)
            names = {p.frame: i for i, p in enumerate(d.parts) if p.frame is not None}
            for f in step.moved:
                if f in names:
                    T_before = before[names[f]]
                    ghosts.append((f, T_before))
        panel.draw(step.q, step.state, highlight=step.moved, ghosts=ghosts, path=paths[k])
        cap_y = 1 - (top_in + cap_h * 0.55) / fig_h
        fig.text(
            left + 0.12 / fig_w,
            cap_y,
            ellipsize(step.caption, 44),
            ha="left",
            va="center",
            fontsize=10.5,
            weight="bold" if k == 0 else "normal",
            color="#202020",
            family="DejaVu Sans",
        )
        px_l = int(round(left * W))
        px_t = int(round(top_in * dpi))
        panels.append(
            PanelLayout(k, step.caption, step.moved, (px_l, px_t, px_l + int(pw * dpi), px_t + int((ph + cap_h) * dpi)))
        )
    fig.savefig(os.fspath(path), dpi=dpi, facecolor=BG)
    return StoryboardLayout(os.fspath(path), rows, cols, tuple(panels), W, H, time.perf_counter() - t_start, walls)


def _storyboard_legend(fig: Figure, y: float) -> None:
    """Key to the marks, at the right end of the title row."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D(
            [], [], color=OUTLINE, lw=1.2, marker="s", mfc="none", mec=OUTLINE, ms=7, ls="none", label="moved object"
        ),
        Line2D([], [], color=GHOST, lw=1.1, ls=(0, (3.0, 2.0)), label="where it was"),
        Line2D([], [], color=PATH, lw=1.3, label="hand path"),
    ]
    fig.legend(
        handles=handles,
        loc="center right",
        bbox_to_anchor=(0.995, y),
        ncol=3,
        frameon=False,
        fontsize=8.5,
        handlelength=1.8,
        columnspacing=1.2,
    )


def _densify(qs: np.ndarray, per_segment: int = 6) -> np.ndarray:
    """Configurations along the polyline through ``qs`` (joint-space interpolation)."""
    if len(qs) < 2:
        return qs
    out = [qs[0]]
    for a, b in itertools.pairwise(qs):
        for s in np.linspace(0, 1, per_segment + 1)[1:]:
            out.append(a + (b - a) * s)
    return np.array(out)
