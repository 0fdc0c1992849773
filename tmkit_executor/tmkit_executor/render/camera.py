"""One camera for every panel and frame: :class:`View`, :func:`auto_view`."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from tmkit_planner.scene import SceneState

from .meshes import SceneDrawing


@dataclass(frozen=True)
class View:
    """One camera for every panel and frame.

    ``azim``/``elev``: matplotlib's azimuth and elevation in degrees (orthographic
    projection); ``lo``/``hi``: the axes limits (equal scale on all axes);
    ``zoom``: mplot3d's box zoom; ``ground``: indices of the parts drawn as a
    ground plane at height ``ground_z`` over ``ground_rect`` (x0, y0, x1, y1);
    ``points``: world points of everything drawn (for fitting); ``fitted``:
    limits and zoom already fill the panel; ``walls``: parts left out of the
    picture (see :func:`auto_view`).
    """

    azim: float
    elev: float
    lo: np.ndarray
    hi: np.ndarray
    zoom: float = 1.0
    ground: tuple[int, ...] = ()
    ground_z: float = 0.0
    ground_rect: tuple[float, float, float, float] | None = None
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False, compare=False)
    fitted: bool = False
    #: indices of the walls: fixed parts reaching out of the framed region, not drawn (:func:`auto_view`)
    walls: tuple[int, ...] = ()

    @property
    def eye(self) -> np.ndarray:
        """Unit vector from the scene towards the camera."""
        a, e = math.radians(self.azim), math.radians(self.elev)
        return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])

    @property
    def light(self) -> np.ndarray:
        """Unit vector towards the key light: above, a little left of the camera."""
        eye = self.eye
        left = np.cross([0.0, 0.0, 1.0], eye)
        ln = np.linalg.norm(left)
        left = left / ln if ln > 1e-9 else np.array([1.0, 0.0, 0.0])
        v = 0.8 * eye + 0.9 * np.array([0.0, 0.0, 1.0]) + 0.45 * left
        return v / np.linalg.norm(v)


def _ground_parts(drawing: SceneDrawing, poses: list[pin.SE3]) -> list[int]:
    """Environment boxes whose footprint covers everything else (floors)."""
    nr = drawing.n_robot_parts
    env = list(range(nr, len(drawing.parts)))
    out = []
    for i in env:
        if drawing.parts[i].box is None:
            continue
        others = [j for j in range(len(drawing.parts)) if j != i and j not in out]
        olo, ohi = drawing.bounds(poses, others)
        plo, phi = drawing.bounds(poses, [i])
        if (plo[:2] <= olo[:2] - 0.05).all() and (phi[:2] >= ohi[:2] + 0.05).all() and phi[2] <= olo[2] + 0.05:
            out.append(i)
    return out


def content_points(
    drawing: SceneDrawing,
    configurations: Sequence[tuple[np.ndarray, SceneState]],
    exclude: Iterable[int] = (),
) -> np.ndarray:
    """World points (n, 3) of every part (up to 120 vertices each) in every configuration."""
    skip = set(exclude)
    pts = []
    for q, s in configurations:
        poses = drawing.poses(q, s)
        for i, T in enumerate(poses):
            if i not in skip:
                pts.append(drawing.sample_points[i] @ T.rotation.T + T.translation)
    return np.concatenate(pts) if pts else np.zeros((0, 3))


#: the framed region reaches this fraction of its size beyond the robot, the moved objects and the path
FOCUS_MARGIN = 0.25


def _focus_parts(drawing: SceneDrawing, ground: Sequence[int]) -> tuple[list[int], list[int]]:
    """(robot and moveable parts, fixed environment parts that are not the ground)."""
    scene = drawing.scene
    nr = drawing.n_robot_parts
    focus, fixed = list(range(nr)), []
    for i in range(nr, len(drawing.parts)):
        if i in ground:
            continue
        frame = scene.frames.get(drawing.parts[i].frame or "")
        (focus if frame is not None and frame.moveable else fixed).append(i)
    return focus, fixed


def auto_view(
    drawing: SceneDrawing,
    configurations: Sequence[tuple[np.ndarray, SceneState]],
    extra_points: np.ndarray | None = None,
    azim: float | None = None,
    elev: float | None = None,
    margin: float = 0.03,
) -> View:
    """A camera that frames the robot in every given configuration and the objects.

    The picture is framed on what the plan is about: the robot, the moveable
    objects and ``extra_points`` (the hand's path), and the fixed parts within
    :data:`FOCUS_MARGIN` of them (the tables the objects stand on).  A fixed part
    that reaches further out is low furniture when its top is below the middle of
    that region (drawn, cut at the picture's edge) and otherwise a wall, a curtain
    or a shelf (:attr:`View.walls`: not drawn, so that it neither hides the robot
    nor shrinks it to a speck).

    Default azimuth: 55 degrees off the direction from the robot base to the
    moveable objects, so that the arm reaches across the picture and objects
    side by side do not hide each other; default elevation 28 degrees.
    Environment boxes whose footprint covers everything else (the floor) are
    drawn as a ground plane under the scene.  The view is fitted to a panel
    when the first panel is made.
    """
    scene = drawing.scene
    q0, s0 = configurations[0]
    poses0 = drawing.poses(q0, s0)
    ground = _ground_parts(drawing, poses0)
    focus, fixed = _focus_parts(drawing, ground)
    everything = set(range(len(drawing.parts)))
    pts = content_points(drawing, configurations, exclude=everything - set(focus))
    if extra_points is not None and len(extra_points):
        pts = np.concatenate([pts, np.asarray(extra_points, dtype=np.float64).reshape(-1, 3)])
    flo, fhi = pts.min(axis=0), pts.max(axis=0)
    reach = FOCUS_MARGIN * float((fhi - flo).max())
    elo, ehi = flo - reach, fhi + reach
    walls: list[int] = []
    near: list[int] = []
    for i in fixed:
        plo, phi = drawing.bounds(poses0, [i])
        if (plo >= elo).all() and (phi <= ehi).all():
            near.append(i)
        elif phi[2] > 0.5 * (flo[2] + fhi[2]):
            walls.append(i)
    if near:
        pts = np.concatenate([pts, content_points(drawing, configurations[:1], exclude=everything - set(near))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = margin * float((hi - lo).max())
    ground_z = float(lo[2])
    rect = None
    if ground:
        ground_z = max(float(drawing.bounds(poses0, [g])[1][2]) for g in ground)
        rect = (float(lo[0] - pad), float(lo[1] - pad), float(hi[0] + pad), float(hi[1] + pad))
        corners = np.array([[rect[0], rect[1], ground_z], [rect[2], rect[3], ground_z]])
        pts = np.concatenate([pts, corners, [[rect[0], rect[3], ground_z], [rect[2], rect[1], ground_z]]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    lo, hi = lo - pad, hi + pad
    if azim is None:
        base = drawing.data.oMi[1].translation.copy() if scene.model.njoints > 1 else np.zeros(3)
        env = [i for i in range(drawing.n_robot_parts, len(drawing.parts)) if i not in ground and i not in walls]
        moveable = [i for i in env if scene.frames[drawing.parts[i].frame or ""].moveable]
        targets = moveable or env
        d = np.mean([poses0[i].translation for i in targets], axis=0) - base if targets else np.array([1.0, 0.0, 0.0])
        heading = math.degrees(math.atan2(d[1], d[0])) if np.linalg.norm(d[:2]) > 1e-6 else 0.0
        azim = heading - 55.0
    return View(
        azim=float(azim),
        elev=28.0 if elev is None else float(elev),
        lo=lo,
        hi=hi,
        ground=tuple(ground),
        ground_z=ground_z,
        ground_rect=rect,
        points=pts,
        walls=tuple(walls),
    )
