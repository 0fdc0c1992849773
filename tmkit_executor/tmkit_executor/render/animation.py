"""Animated GIFs of the timed execution (:func:`render_animation`), written with Pillow."""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tmkit_planner.planfile import Plan
from tmkit_planner.scene import WORLD, SceneModel, SceneState

from .base import (
    ANIMATION_FORMATS,
    BG,
    RenderError,
    check_ext,
    ellipsize,
)
from .camera import auto_view
from .meshes import SceneDrawing
from .panel import Panel
from .steps import plan_steps
from .timeline import plan_timeline


@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`render_animation` wrote: frame count, frame rate (of the GIF),
    plan duration (s), image size (px) and the plan time of every frame."""

    path: str
    frames: int
    fps: float
    duration: float
    width: int
    height: int
    times: tuple[float, ...]
    seconds: float = 0.0


def animation_times(duration: float, fps: float, max_frames: int) -> np.ndarray:
    """Plan times of the frames: every ``1/fps`` s including the end, at most
    ``max_frames`` (then evenly spread over the plan, i.e. played faster)."""
    if not (fps > 0 and math.isfinite(fps)):
        raise RenderError(f"fps must be positive, got {fps}")
    if max_frames < 2:
        raise RenderError(f"max_frames must be at least 2, got {max_frames}")
    t = np.arange(int(math.floor(duration * fps + 1e-9)) + 1) / fps
    if duration - t[-1] > 1e-9:
        t = np.append(t, duration)  # the last frame shows the end
    if len(t) > max_frames:
        t = np.linspace(0.0, duration, max_frames)
    return t


def render_animation(
    scene: SceneModel,
    plan: Plan,
    path: str | os.PathLike[str],
    fps: float = 10.0,
    *,
    max_frames: int = 200,
    start: object = None,
    speed_scale: float = 1.0,
    size: tuple[int, int] = (640, 480),
    mesh: str = "collision",
    max_faces: int = 160,
    azim: float | None = None,
    elev: float | None = None,
    hold: float = 1.5,
    title: str | None = None,
    drawing: SceneDrawing | None = None,
) -> AnimationInfo:
    """Play the timed execution of ``plan`` (as the executor streams it) into an animated GIF.

    Motions are timed like the executor does (URDF velocity limits times
    ``speed_scale``); frames are sampled every ``1/fps`` s of plan time, or
    spread evenly when that would exceed ``max_frames``.  Each frame is
    captioned with the running action and the time; the last frame is held
    ``hold`` s.  ``size`` is (width, height) in pixels.  Raises
    :class:`RenderError` (also for a plan without motions).
    """
    from PIL import Image

    t_start = time.perf_counter()
    check_ext(path, ANIMATION_FORMATS, "animation")
    tl = plan_timeline(scene, plan, start, speed_scale=speed_scale)
    if not tl.segments:
        raise RenderError("the plan has no motions to animate; draw a storyboard (.png) instead")
    times = animation_times(tl.duration, fps, max_frames)
    d = drawing or SceneDrawing(scene, mesh=mesh, max_faces=max_faces)
    samples = [tl.sample(float(t)) for t in times]
    # view: the robot at every waypoint and every frame (cheap bounding boxes)
    configs = [(s[0], s[2]) for s in samples[:: max(1, len(samples) // 60)]] + [(samples[-1][0], samples[-1][2])]
    ee = d.end_effector_positions(np.array([s[0] for s in samples]))
    view = auto_view(d, configs, ee, azim=azim, elev=elev)
    w, h = size
    dpi = 100
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi, facecolor=BG)
    canvas = FigureCanvasAgg(fig)
    head = 0.11
    panel = Panel(fig, (0.0, 0.0, 1.0, 1.0 - head), d, view, label_size=8)
    if title is None:
        title = scene.name
    fig.text(0.015, 1 - head * 0.32, title, ha="left", va="center", fontsize=9, color="#666666")
    cap = fig.text(0.015, 1 - head * 0.74, "", ha="left", va="center", fontsize=11, color="#202020")
    clock = fig.text(
        0.985, 1 - head * 0.5, "", ha="right", va="center", fontsize=11, color="#202020", family="DejaVu Sans Mono"
    )
    # per-step trace of the hand, for the running action
    frames: list[Image.Image] = []
    steps = plan_steps(scene, plan, start)
    for t, (q, _qd, state, step) in zip(times, samples, strict=True):
        moved = steps[step].moved if step < len(steps) else ()
        moved = tuple(dict.fromkeys(moved + _held_frames(scene, state)))
        seg_mask = [i for i, tt in enumerate(times) if tl.step_at(float(tt)) == step and tt <= t + 1e-12]
        trace = ee[seg_mask] if len(seg_mask) >= 2 else None
        panel.draw(q, state, highlight=moved, path=trace)
        cap.set_text(ellipsize(tl.captions[step], 52))
        clock.set_text(f"t = {t:.1f} s / {tl.duration:.1f} s")
        canvas.draw()
        buf = np.asarray(canvas.buffer_rgba())[..., :3]
        frames.append(Image.fromarray(buf.copy()))
    # one palette for all frames (no flicker), from a mosaic of a few frames
    pick = frames[:: max(1, len(frames) // 6)][:6]
    mosaic = Image.new("RGB", (w, h * len(pick)))
    for i, im in enumerate(pick):
        mosaic.paste(im, (0, i * h))
    pal = mosaic.quantize(colors=96, method=Image.Quantize.MEDIANCUT)
    pframes = [im.quantize(palette=pal, dither=Image.Dither.NONE) for im in frames]
    durations = [int(round(1000.0 / fps))] * len(pframes)
    durations[-1] = int(round(1000.0 * max(hold, 1.0 / fps)))
    pframes[0].save(
        os.fspath(path),
        save_all=True,
        append_images=pframes[1:],
        duration=durations,
        loop=0,
        optimize=True,
        disposal=1,
    )
    return AnimationInfo(
        os.fspath(path),
        len(pframes),
        float(fps),
        tl.duration,
        w,
        h,
        tuple(float(t) for t in times),
        time.perf_counter() - t_start,
    )


def _held_frames(scene: SceneModel, state: SceneState) -> tuple[str, ...]:
    """Environment frames with geometry that hang from the robot in ``state``."""
    held = []
    for name in scene.frames:
        cur = name
        seen = 0
        while cur in scene.frames and seen <= len(scene.frames):
            cur = state.parent(cur)
            seen += 1
        if cur != WORLD and scene.frames[name].geometry is not None:
            held.append(name)
    return tuple(held)
