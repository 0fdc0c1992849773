"""Joint positions and velocities over time with the action boundaries marked (:func:`plot_joints`)."""

from __future__ import annotations

import os
from dataclasses import dataclass

import matplotlib
import matplotlib.patches
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tmkit_planner.planfile import Plan
from tmkit_planner.scene import SceneModel

from .base import (
    BG,
    PLOT_FORMATS,
    RenderError,
    check_ext,
    ellipsize,
)
from .timeline import plan_timeline


@dataclass(frozen=True)
class PlotInfo:
    """What :func:`plot_joints` drew: joints, samples, duration (s), image size (px)."""

    path: str
    joints: tuple[str, ...]
    samples: int
    duration: float
    width: int
    height: int
    step_times: tuple[float, ...]


def plot_joints(
    scene: SceneModel,
    plan: Plan,
    path: str | os.PathLike[str],
    *,
    start: object = None,
    speed_scale: float = 1.0,
    dt: float = 0.01,
    size: tuple[float, float] = (11.0, 6.5),
    dpi: int = 100,
    title: str | None = None,
    plan_name: str | None = None,
) -> PlotInfo:
    """Plot joint positions and velocities of ``plan`` as the executor streams it.

    Two stacked subplots share the time axis, one line per joint that a motion
    moves, a legend; every action start is a vertical line labelled with the
    action.  ``size`` is in inches; ``plan_name`` goes into the default title.
    Raises :class:`RenderError`.
    """
    check_ext(path, PLOT_FORMATS, "plot")
    tl = plan_timeline(scene, plan, start, speed_scale=speed_scale)
    if not tl.segments:
        raise RenderError("the plan has no motions: nothing to plot")
    joints = tl.variables
    jidx = scene.variable_indices(joints)
    ts: list[np.ndarray] = []
    qs: list[np.ndarray] = []
    vs: list[np.ndarray] = []
    for seg in tl.segments:
        t, q, qd, _ = seg.path.sample_uniform(dt)
        full = np.repeat(seg.q_base[None, :], len(t), axis=0)
        full[:, seg.indices] = q
        vel = np.zeros_like(full)
        vel[:, seg.indices] = qd
        ts.append(seg.t0 + t)
        qs.append(full[:, jidx])
        vs.append(vel[:, jidx])
    T = np.concatenate(ts)
    Q = np.concatenate(qs)
    V = np.concatenate(vs)
    fig = Figure(figsize=size, dpi=dpi, facecolor=BG)
    FigureCanvasAgg(fig)
    ax_q, ax_v = fig.subplots(2, 1, sharex=True)
    cmap = matplotlib.colormaps["tab10" if len(joints) <= 10 else "tab20"]
    for k, name in enumerate(joints):
        color = cmap(k % cmap.N)
        ax_q.plot(T, Q[:, k], color=color, lw=1.4, label=name)
        ax_v.plot(T, V[:, k], color=color, lw=1.2, label=name)
    ax_q.set_ylabel("position (rad or m)")
    ax_v.set_ylabel("velocity (rad/s or m/s)")
    ax_v.set_xlabel("time (s)")
    for ax in (ax_q, ax_v):
        ax.grid(True, color="#e6e6e6", lw=0.6)
        ax.set_xlim(0.0, max(tl.duration, 1e-6))
        for s in ax.spines.values():
            s.set_color("#999999")
    ymin, ymax = ax_q.get_ylim()
    ax_q.set_ylim(ymin, ymax + 0.18 * (ymax - ymin))
    for k in range(1, len(tl.step_times)):
        t0 = tl.step_times[k]
        for ax in (ax_q, ax_v):
            ax.axvline(t0, color="#555555", lw=0.8, ls="--", zorder=0)
        ax_q.text(
            t0,
            0.985,
            " " + ellipsize(tl.captions[k], 30),
            transform=ax_q.get_xaxis_transform(),
            rotation=0,
            ha="left",
            va="top",
            fontsize=7.5,
            color="#333333",
            bbox=dict(fc=(1, 1, 1, 0.9), ec="none", pad=0.6),
            zorder=5,
        )
    # stagger labels that would overlap: alternate heights
    _stagger(ax_q, fig)
    ax_q.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False)
    ax_v.axhline(0.0, color="#999999", lw=0.6)
    if title is None:
        where = f"{scene.name} \u2014 {plan_name}" if plan_name else scene.name
        title = f"{where}: joint positions and velocities ({tl.duration:.1f} s)"
    fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0.07, right=0.83, top=0.92, bottom=0.09, hspace=0.08)
    fig.savefig(os.fspath(path), dpi=dpi, facecolor=BG)
    return PlotInfo(
        os.fspath(path),
        tuple(joints),
        len(T),
        tl.duration,
        int(round(size[0] * dpi)),
        int(round(size[1] * dpi)),
        tuple(tl.step_times),
    )


def _stagger(ax: matplotlib.axes.Axes, fig: Figure) -> None:
    """Move action labels down a row when they would overlap the previous one."""
    canvas = fig.canvas
    renderer = canvas.get_renderer()  # type: ignore[attr-defined]
    texts = [t for t in ax.texts]
    rows_end: list[float] = []
    right = ax.bbox.x1
    for t in texts:
        bb = t.get_window_extent(renderer)
        if bb.x1 > right:  # would run into the legend: end it at the right edge instead
            x, y = t.get_position()
            t.set_position((ax.get_xlim()[1], y))
            t.set_horizontalalignment("right")
            bb = t.get_window_extent(renderer)
        row = 0
        while row < len(rows_end) and rows_end[row] > bb.x0 - 2:
            row += 1
        if row == len(rows_end):
            rows_end.append(bb.x1)
        else:
            rows_end[row] = bb.x1
        if row:
            x, _ = t.get_position()
            t.set_position((x, 0.985 - 0.065 * row))
