"""Pictures of task-motion plans: storyboards, animations and joint plots (ROS-free).

Three entry points, each taking a :class:`~tmkit_planner.scene.SceneModel` and a
parsed :class:`~tmkit_planner.planfile.Plan`:

- :func:`render_storyboard` draws the scene at the start and after every action
  (motions and reparents applied in order, as the checker does) in a grid of
  panels, one caption per action, the objects the action moved outlined and
  labelled, the hand's path of that action traced.  PNG, SVG or PDF.
- :func:`render_animation` plays the timed execution (the executor's own
  schedule, :func:`tmkit_executor.stream.build_schedule`: the same states it
  streams) into an animated GIF written with Pillow.
- :func:`plot_joints` plots joint positions and velocities over time with the
  action boundaries marked.

Everything is drawn with matplotlib's Agg canvas directly (no pyplot, no
display).  The robot is drawn from its Pinocchio geometry model: the collision
meshes by default (few triangles, quick) or the visual meshes (decimated by
vertex clustering), flat-shaded in a neutral gray with back faces culled;
environment objects are drawn as their shapes in the scene's colors; a ground
plane larger than the scene (the floor) becomes a light plane clipped to the
view.  All panels and frames share one camera, chosen from the robot base and
the objects (``azim``/``elev`` override it).

Errors a user can act on (variables not in the robot, bad reparents, a plan
without motions for an animation, an unknown output format) raise
:class:`RenderError`.
"""

from __future__ import annotations

import math
import os
import re
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import coal
import matplotlib
import matplotlib.patches

matplotlib.use("Agg", force=False)  # headless; harmless when a backend is already chosen

import itertools

import numpy as np
import pinocchio as pin
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from tmkit_planner.checker import Checker, start_configuration
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.scene import (
    WORLD,
    ConfigurationError,
    SceneModel,
    SceneState,
    package_dirs,
)
from tmkit_planner.walk import WalkError, walk

from .stream import DEFAULT_RATE, EventKind, ScheduleError, build_schedule

__all__ = [
    "ANIMATION_FORMATS",
    "MESH_SOURCES",
    "PLOT_FORMATS",
    "STORYBOARD_FORMATS",
    "AnimationInfo",
    "PanelLayout",
    "PlotInfo",
    "RenderError",
    "SceneDrawing",
    "Step",
    "StoryboardLayout",
    "Timeline",
    "View",
    "auto_view",
    "plan_steps",
    "plan_timeline",
    "plot_joints",
    "render_animation",
    "render_storyboard",
]

#: Output extensions of a storyboard (matplotlib's savefig formats).
STORYBOARD_FORMATS = (".png", ".svg", ".pdf")
#: Output extensions of an animation.
ANIMATION_FORMATS = (".gif",)
#: Output extensions of a joint plot.
PLOT_FORMATS = (".png", ".svg", ".pdf")
#: Where robot meshes come from: the URDF's collision or visual geometry.
MESH_SOURCES = ("collision", "visual")

_ROBOT_RGB = np.array([0.74, 0.75, 0.78])
_OUTLINE = "#1a1a1a"
_GHOST = "#333333"
_PATH = "#d9480f"
_BG = "white"
# mplot3d cannot add or draw empty line collections: a zero-length stand-in
_NO_SEGMENTS = np.zeros((1, 2, 3))


class RenderError(ValueError):
    """A plan cannot be drawn over a scene (message says why and what to fix)."""


# =========================================================================== plan walking


@dataclass(frozen=True)
class Step:
    """The scene after one action of a plan (``index`` 0 is the start).

    ``caption`` is ``"N. ACTION"`` (``"start"`` for index 0), ``q``/``state``
    the configuration and scene-graph state once the action's motions and
    reparents are done, ``q_before``/``state_before`` those before it,
    ``moved`` the environment frames the action moved (reparented, else
    moveable frames its text names) and ``motions`` the full configurations
    ``(n, nq)`` of the action's motions, concatenated (empty for none).
    """

    index: int
    caption: str
    action: str | None
    q: np.ndarray
    state: SceneState
    q_before: np.ndarray
    state_before: SceneState
    moved: tuple[str, ...]
    motions: np.ndarray


def _op_where(i: int, op: object) -> str:
    kind = {Action: "action", MotionPlan: "motion", Reparent: "reparent"}.get(type(op), "op")
    return f"op {i} ({kind})"


def _named_moveables(scene: SceneModel, text: str) -> list[str]:
    out: list[str] = []
    for word in re.split(r"[\s(),]+", text):
        f = scene.frames.get(word)
        if f is not None and f.moveable and word not in out:
            out.append(word)
    return out


def _walk(scene: SceneModel, plan: Plan, q: np.ndarray, checker: Checker):
    """The one plan walker (:func:`tmkit_planner.walk.walk`), errors as RenderErrors."""
    try:
        yield from walk(scene, plan, q, scene.initial_state, checker)
    except WalkError as e:
        op = plan.ops[e.op_index]
        msg = e.message[len("motion: ") :] if e.message.startswith("motion: ") else e.message
        raise RenderError(f"{_op_where(e.op_index, op)}: {msg}") from None


def plan_steps(scene: SceneModel, plan: Plan, start: object = None) -> list[Step]:
    """Walk ``plan`` from ``start`` (see :func:`~tmkit_planner.checker.start_configuration`)
    and return the start plus one :class:`Step` per action.

    Ops before the first action (rare) form a step captioned
    ``"(before the first action)"``.  Raises :class:`RenderError` for
    variables not in the robot and for invalid reparents.
    """
    checker = Checker(scene)
    try:
        q = start_configuration(scene, start)
    except ConfigurationError as e:
        raise RenderError(f"start configuration: {e}") from None
    state = scene.initial_state
    empty = np.zeros((0, scene.nq))
    steps: list[Step] = [Step(0, "start", None, q.copy(), state, q.copy(), state, (), empty)]
    n_actions = 0
    cur: dict | None = None

    def close() -> None:
        if cur is None:
            return
        moved = cur["moved"]
        if cur["text"] is not None and not moved:
            moved = _named_moveables(scene, cur["text"])
        steps.append(
            Step(
                index=len(steps),
                caption=cur["caption"],
                action=cur["text"],
                q=cur["q"].copy(),
                state=cur["state"],
                q_before=cur["q0"],
                state_before=cur["s0"],
                moved=tuple(moved),
                motions=np.concatenate(cur["qs"]) if cur["qs"] else empty,
            )
        )

    for st in _walk(scene, plan, q, checker):
        op = st.op
        if isinstance(op, Action) or cur is None:
            close()
            if isinstance(op, Action):
                n_actions += 1
                caption = f"{n_actions}. {op.text}" if op.text else f"{n_actions}. (empty action)"
                text = op.text
            else:
                caption, text = "(before the first action)", None
            cur = {
                "caption": caption,
                "text": text,
                "q0": st.q_before.copy(),
                "s0": st.state_before,
                "moved": [],
                "qs": [],
                "q": st.q_before,
                "state": st.state_before,
            }
        if isinstance(op, MotionPlan):
            cur["qs"].append(st.motion_states(scene))
        elif isinstance(op, Reparent) and op.frame not in cur["moved"]:
            cur["moved"].append(op.frame)
        cur["q"], cur["state"] = st.q_after, st.state_after
    close()
    return steps


class _SpanPath:
    """The streamed motion of one schedule span, as the pictures sample it."""

    def __init__(self, span):
        self.span = span
        self.interp = span.interpolation

    @property
    def duration(self) -> float:
        return self.interp.duration

    def sample(self, t: float):
        return self.interp.sample(self.interp.times[0] + min(max(t, 0.0), self.duration))

    def sample_uniform(self, dt: float):
        """Samples every ``dt`` s plus every waypoint: (t, q, qd, qdd), t from the motion's start."""
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"sample period must be positive, got {dt}")
        t0 = self.interp.times[0]
        ts = np.union1d(np.arange(0.0, self.duration, dt), self.interp.times - t0)
        q, qd, qdd = self.interp.sample(ts + t0)
        return ts, q, qd, qdd


@dataclass(frozen=True)
class _Segment:
    step: int
    t0: float
    path: _SpanPath
    indices: np.ndarray
    q_base: np.ndarray
    q_end: np.ndarray

    @property
    def t1(self) -> float:
        return self.t0 + self.path.duration


@dataclass
class Timeline:
    """The executed plan in time, exactly as the executor streams it (its
    :class:`~tmkit_executor.stream.Schedule`): motions back to back one stream
    period apart, actions and reparents instantaneous at the motion boundaries.

    ``step_times[k]`` is when step ``k`` (action ``k``; 0 is the start) begins,
    ``duration`` the total time.  :meth:`sample` gives the full configuration,
    velocity, scene-graph state and current step at any time.
    """

    scene: SceneModel
    q_start: np.ndarray
    segments: list[_Segment]
    events: list[tuple[float, SceneState]]  # (time, state from then on), sorted
    step_times: list[float]
    captions: list[str]
    duration: float
    variables: tuple[str, ...] = field(default=())

    def step_at(self, t: float) -> int:
        """Index of the step running at time ``t`` (the latest step begun by ``t``)."""
        k = 0
        for i, ts in enumerate(self.step_times):
            if ts <= t + 1e-12:
                k = i
        return k

    def state_at(self, t: float) -> SceneState:
        """Scene-graph state at time ``t`` (reparents at ``t`` included)."""
        st = self.events[0][1]
        for te, s in self.events:
            if te <= t + 1e-12:
                st = s
            else:
                break
        return st

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, SceneState, int]:
        """``(q, qd, state, step)`` at time ``t`` (clamped to [0, duration])."""
        t = min(max(t, 0.0), self.duration)
        q = self.q_start.copy()
        qd = np.zeros_like(q)
        for seg in self.segments:
            if t < seg.t0:
                break
            if t <= seg.t1:
                qq, vv, _ = seg.path.sample(t - seg.t0)
                q = seg.q_base.copy()
                q[seg.indices] = qq
                qd[seg.indices] = vv
                self.scene.apply_mimics(q, seg.indices)
                break
            q = seg.q_end.copy()
        return q, qd, self.state_at(t), self.step_at(t)


def plan_timeline(
    scene: SceneModel, plan: Plan, start: object = None, speed_scale: float = 1.0, rate: float = DEFAULT_RATE
) -> Timeline:
    """The timeline of ``plan`` as the executor streams it at ``rate`` and ``speed_scale``
    (:func:`tmkit_executor.stream.build_schedule`: timed motions keep their timing,
    untimed ones are timed through their waypoints under the URDF limits).

    Raises :class:`RenderError` like :func:`plan_steps`.
    """
    checker = Checker(scene)
    try:
        q = start_configuration(scene, start)
    except ConfigurationError as e:
        raise RenderError(f"start configuration: {e}") from None
    for _ in _walk(scene, plan, q, checker):  # names and reparents, as RenderErrors
        pass
    try:
        sch = build_schedule(scene, plan, rate=rate, start_q=q, speed_scale=speed_scale, checker=checker)
    except ScheduleError as e:
        where = _op_where(e.op_index, plan.ops[e.op_index]) if e.op_index is not None else "plan"
        raise RenderError(f"{where}: cannot time the plan: {e.message}") from None
    # step boundaries: each action starts a step; ops before any action form a step of their own
    step_of_op: list[int] = []
    step_times = [0.0]
    captions = ["start"]
    step = 0
    n_actions = 0
    first_op_time: dict[int, float] = {}
    for m in sch.motions:
        first_op_time[m.op_index] = sch.time(m.first_tick)
    for ev in sch.events:
        first_op_time.setdefault(ev.op_index, ev.time)
    t_cursor = 0.0
    for i, op in enumerate(plan.ops):
        t_cursor = first_op_time.get(i, t_cursor)
        if isinstance(op, Action):
            n_actions += 1
            step += 1
            step_times.append(t_cursor)
            captions.append(f"{n_actions}. {op.text}" if op.text else f"{n_actions}. (empty action)")
        elif step == 0:
            step = 1
            step_times.append(t_cursor)
            captions.append("(before the first action)")
        step_of_op.append(step)
    segments = []
    seen_vars: list[str] = []
    for m in sch.motions:
        q_end = m.q_base.copy()
        q_end[m.indices] = m.motion.waypoints[-1]
        scene.apply_mimics(q_end, m.indices)
        segments.append(
            _Segment(step_of_op[m.op_index], sch.time(m.first_tick), _SpanPath(m), m.indices, m.q_base.copy(), q_end)
        )
        for v in m.motion.variables:
            if v not in seen_vars:
                seen_vars.append(v)
    events: list[tuple[float, SceneState]] = [(-math.inf, sch.states[0])]
    for ev in sch.events:
        if ev.kind is EventKind.REPARENT:
            events.append((ev.time, sch.states[ev.state_index]))
    order = {n: k for k, n in enumerate(scene.joint_names)}
    return Timeline(
        scene=scene,
        q_start=q.copy(),
        segments=segments,
        events=events,
        step_times=step_times,
        captions=captions,
        duration=sch.duration,
        variables=tuple(sorted(seen_vars, key=lambda n: order.get(n, 0))),
    )


# =========================================================================== geometry


def _box_triangles(size: Sequence[float], max_cell: float | None = None) -> np.ndarray:
    """Outward-facing triangles (m, 3, 3) of a box centred at the origin; faces
    larger than ``max_cell`` are split into a grid (better depth sorting)."""
    h = np.asarray(size, dtype=np.float64) / 2.0
    tris: list[np.ndarray] = []
    for axis in range(3):
        u_ax, v_ax = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            nu = 1 if max_cell is None else max(1, int(math.ceil(2 * h[u_ax] / max_cell)))
            nv = 1 if max_cell is None else max(1, int(math.ceil(2 * h[v_ax] / max_cell)))
            us = np.linspace(-h[u_ax], h[u_ax], nu + 1)
            vs = np.linspace(-h[v_ax], h[v_ax], nv + 1)
            for a in range(nu):
                for b in range(nv):
                    corners = []
                    for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                        p = np.zeros(3)
                        p[axis] = sign * h[axis]
                        p[u_ax] = us[a + du]
                        p[v_ax] = vs[b + dv]
                        corners.append(p)
                    c = np.array(corners)
                    # orient outward: (c1-c0)x(c2-c0) along sign*axis
                    n = np.cross(c[1] - c[0], c[2] - c[0])
                    if n[axis] * sign < 0:
                        c = c[::-1]
                    tris.append(c[[0, 1, 2]])
                    tris.append(c[[0, 2, 3]])
    return np.array(tris)


def _cylinder_triangles(radius: float, length: float, n: int = 24) -> np.ndarray:
    """Outward triangles of a z-axis cylinder centred at the origin."""
    a = np.linspace(0.0, 2 * math.pi, n + 1)[:-1]
    ring = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], axis=1)
    top = ring + [0, 0, length / 2]
    bot = ring - [0, 0, length / 2]
    ct, cb = np.array([0, 0, length / 2]), np.array([0, 0, -length / 2])
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris.append([bot[i], bot[j], top[j]])
        tris.append([bot[i], top[j], top[i]])
        tris.append([ct, top[i], top[j]])
        tris.append([cb, bot[j], bot[i]])
    return np.array(tris)


def _sphere_triangles(radius: float, n_lat: int = 10, n_lon: int = 18) -> np.ndarray:
    """Outward triangles of a UV sphere centred at the origin."""
    th = np.linspace(0.0, math.pi, n_lat + 1)
    ph = np.linspace(0.0, 2 * math.pi, n_lon + 1)

    def p(i: int, j: int) -> np.ndarray:
        return radius * np.array(
            [math.sin(th[i]) * math.cos(ph[j]), math.sin(th[i]) * math.sin(ph[j]), math.cos(th[i])]
        )

    tris = []
    for i in range(n_lat):
        for j in range(n_lon):
            a, b, c, d = p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)
            if i > 0:
                tris.append([a, b, d])
            if i < n_lat - 1:
                tris.append([b, c, d])
    return np.array(tris)


def _mesh_arrays(geom: coal.BVHModelBase) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangle indices (m, 3) of a coal BVH mesh."""
    v = np.array(geom.vertices(), dtype=np.float64).reshape(-1, 3)
    f = np.empty((geom.num_tris, 3), dtype=np.int64)
    for i in range(geom.num_tris):
        t = geom.tri_indices(i)
        f[i] = (t[0], t[1], t[2])
    return v, f


def _decimate(v: np.ndarray, f: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering decimation down to at most ``max_faces`` triangles.

    Vertices are snapped to a grid (finer first, coarser until the face count
    fits), merged per cell at their mean, and collapsed or duplicate
    triangles are dropped.
    """
    if len(f) <= max_faces:
        return v, f
    lo = v.min(axis=0)
    ext = float((v.max(axis=0) - lo).max()) or 1.0
    cells = 64
    best = (v, f)
    while cells >= 3:
        cell = ext / cells
        key = np.floor((v - lo) / cell).astype(np.int64)
        _, inv = np.unique(key, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        nv = int(inv.max()) + 1
        sums = np.zeros((nv, 3))
        np.add.at(sums, inv, v)
        counts = np.bincount(inv, minlength=nv).astype(np.float64)
        v2 = sums / counts[:, None]
        f2 = inv[f]
        ok = (f2[:, 0] != f2[:, 1]) & (f2[:, 1] != f2[:, 2]) & (f2[:, 0] != f2[:, 2])
        f2 = f2[ok]
        if len(f2):
            _, first = np.unique(np.sort(f2, axis=1), axis=0, return_index=True)
            f2 = f2[np.sort(first)]
        best = (v2, f2)
        if len(f2) <= max_faces:
            break
        cells = int(cells * 0.8)
    return best


def _orient_outward(tris: np.ndarray) -> np.ndarray:
    """Flip all triangles when the mesh's signed volume is negative."""
    vol = float(np.einsum("ij,ij->i", tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum())
    return tris[:, ::-1] if vol < 0 else tris


def _normals(tris: np.ndarray) -> np.ndarray:
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    ln[ln == 0] = 1.0
    return n / ln


@dataclass
class _Part:
    """One rigid drawable: triangles in its own frame, a color, its owner."""

    name: str
    tris: np.ndarray  # (m, 3, 3)
    normals: np.ndarray  # (m, 3)
    rgba: np.ndarray  # (4,)
    cull: bool  # back faces may be culled (closed, outward mesh)
    joint: int = 0  # robot parts: parent joint
    placement: pin.SE3 = field(default_factory=pin.SE3.Identity)
    frame: str | None = None  # environment parts: the frame
    box: tuple[float, float, float] | None = None  # environment boxes: full size


def _shape_triangles(geom: coal.CollisionGeometry, max_faces: int, max_cell: float | None) -> np.ndarray | None:
    if isinstance(geom, coal.BVHModelBase):
        v, f = _mesh_arrays(geom)
        if len(f) == 0:
            return None
        v, f = _decimate(v, f, max_faces)
        return _orient_outward(v[f])
    if isinstance(geom, coal.Box):
        return _box_triangles(2.0 * np.asarray(geom.halfSide), max_cell)
    if isinstance(geom, coal.Cylinder):
        return _cylinder_triangles(geom.radius, 2.0 * geom.halfLength)
    if isinstance(geom, coal.Capsule):
        r, hl = geom.radius, geom.halfLength
        cyl = _cylinder_triangles(r, 2 * hl)
        sph = _sphere_triangles(r, 6, 12)
        top = sph.copy()
        top[..., 2] += hl
        bot = sph.copy()
        bot[..., 2] -= hl
        return np.concatenate([cyl, top, bot])
    if isinstance(geom, coal.Sphere):
        return _sphere_triangles(geom.radius)
    if isinstance(geom, coal.Cone):
        return _cylinder_triangles(geom.radius, 2.0 * geom.halfLength, 16)
    return None


class SceneDrawing:
    """The drawable geometry of a scene, prepared once and posed per state.

    ``mesh`` selects the robot meshes (``"collision"``: the collision model the
    checker uses; ``"visual"``: the URDF's visual meshes, reloaded);
    ``max_faces`` caps the triangles per robot mesh (vertex clustering).
    A robot geometry that cannot be turned into triangles is drawn as a
    capsule between its joint and the next one.
    """

    def __init__(self, scene: SceneModel, mesh: str = "collision", max_faces: int = 400):
        if mesh not in MESH_SOURCES:
            raise RenderError(f"mesh source must be one of {', '.join(MESH_SOURCES)}, got {mesh!r}")
        self.scene = scene
        self.model = scene.model
        self.data = scene.model.createData()
        self.checker = Checker(scene)
        self.parts: list[_Part] = []
        robot_geoms = self._robot_geometry_objects(mesh)
        missing_joints: set[int] = set()
        for go in robot_geoms:
            tris = _shape_triangles(go.geometry, max_faces, None)
            if tris is None:
                missing_joints.add(int(go.parentJoint))
                continue
            owner = self.model.frames[go.parentFrame].name
            # visual meshes are often open or inconsistently wound: no back-face culling
            cull = mesh == "collision" or not isinstance(go.geometry, coal.BVHModelBase)
            self.parts.append(
                _Part(
                    owner, tris, _normals(tris), np.r_[_ROBOT_RGB, 1.0], cull, int(go.parentJoint), go.placement.copy()
                )
            )
        for j in sorted(missing_joints):
            self._add_link_capsule(j)
        self.n_robot_parts = len(self.parts)
        for name, spec in scene.frames.items():
            g = spec.geometry
            if g is None:
                continue
            box = None
            if g.kind == "box" and g.size is not None:
                box = tuple(float(s) for s in g.size)
                tris = _box_triangles(g.size, max_cell=0.06)
            elif g.kind == "cylinder" and g.radius and g.length:
                tris = _cylinder_triangles(g.radius, g.length)
            elif g.kind == "sphere" and g.radius:
                tris = _sphere_triangles(g.radius)
            else:
                try:
                    shape = g.make_shape()
                except Exception:  # an unreadable mesh: draw nothing for it
                    continue
                tris = _shape_triangles(shape, 4 * max_faces, None)
                if tris is None:
                    continue
            self.parts.append(
                _Part(name, tris, _normals(tris), np.asarray(g.color, dtype=np.float64), True, frame=name, box=box)
            )
        # robot-only bounding boxes in part frames, for quick view bounds
        self._corners = [self._bbox_corners(p.tris) for p in self.parts]
        self.sample_points: list[np.ndarray] = []
        for p in self.parts:
            v = np.unique(p.tris.reshape(-1, 3).round(5), axis=0)
            if len(v) > 120:
                v = v[np.linspace(0, len(v) - 1, 120).astype(int)]
            self.sample_points.append(v)

    # -- construction helpers

    def _robot_geometry_objects(self, mesh: str) -> list[pin.GeometryObject]:
        scene = self.scene
        if mesh == "collision":
            return list(scene.geometry_model.geometryObjects[: scene.n_robot_geometries])
        try:
            vis = pin.buildGeomFromUrdf(
                scene.model, scene.spec.robot.urdf, pin.GeometryType.VISUAL, package_dirs=package_dirs()
            )
        except (ValueError, RuntimeError, OSError) as e:
            raise RenderError(f"cannot load the visual meshes of {scene.spec.robot.urdf}: {e}") from None
        return list(vis.geometryObjects)

    def _add_link_capsule(self, joint: int) -> None:
        """Fallback: a thin capsule from joint ``joint`` to its first child joint."""
        children = [j for j in range(1, self.model.njoints) if self.model.parents[j] == joint]
        end = self.model.jointPlacements[children[0]].translation if children else np.array([0.0, 0.0, 0.05])
        length = float(np.linalg.norm(end))
        if length < 1e-6:
            return
        z = end / length
        x = np.cross(z, [1.0, 0.0, 0.0])
        if np.linalg.norm(x) < 1e-6:
            x = np.cross(z, [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(z, x), z], axis=1)
        tris = _shape_triangles(coal.Capsule(0.03, length), 0, None)
        assert tris is not None
        place = pin.SE3(R, end / 2.0)
        self.parts.append(
            _Part(self.model.names[joint], tris, _normals(tris), np.r_[_ROBOT_RGB, 1.0], True, joint, place)
        )

    @staticmethod
    def _bbox_corners(tris: np.ndarray) -> np.ndarray:
        pts = tris.reshape(-1, 3)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])

    # -- posing

    def poses(self, q: np.ndarray, state: SceneState) -> list[pin.SE3]:
        """World pose of every part at configuration ``q`` in ``state``."""
        q = self.scene.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        out: list[pin.SE3] = []
        for p in self.parts:
            if p.frame is None:
                out.append(self.data.oMi[p.joint] * p.placement)
            else:
                out.append(self.checker.frame_pose(p.frame, q, state))
        return out

    def end_effector_positions(self, qs: np.ndarray) -> np.ndarray:
        """World positions (n, 3) of the scene's end effector at configurations ``qs``."""
        fid = self.scene.robot_frame_id(self.scene.end_effector)
        out = np.empty((len(qs), 3))
        for i, q in enumerate(qs):
            pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=np.float64))
            out[i] = self.data.oMf[fid].translation
        return out

    def bounds(self, poses: list[pin.SE3], parts: Iterable[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned world bounds (lo, hi) of the given parts (default all)."""
        idx = range(len(self.parts)) if parts is None else parts
        pts = [self._corners[i] @ poses[i].rotation.T + poses[i].translation for i in idx]
        if not pts:
            return np.zeros(3), np.zeros(3)
        allp = np.concatenate(pts)
        return allp.min(axis=0), allp.max(axis=0)


# =========================================================================== camera


@dataclass(frozen=True)
class View:
    """One camera for every panel and frame.

    ``azim``/``elev``: matplotlib's azimuth and elevation in degrees (orthographic
    projection); ``lo``/``hi``: the axes limits (equal scale on all axes);
    ``zoom``: mplot3d's box zoom; ``ground``: indices of the parts drawn as a
    ground plane at height ``ground_z`` over ``ground_rect`` (x0, y0, x1, y1);
    ``points``: world points of everything drawn (for fitting); ``fitted``:
    limits and zoom already fill the panel.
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


def auto_view(
    drawing: SceneDrawing,
    configurations: Sequence[tuple[np.ndarray, SceneState]],
    extra_points: np.ndarray | None = None,
    azim: float | None = None,
    elev: float | None = None,
    margin: float = 0.03,
) -> View:
    """A camera that shows the robot in every given configuration and all objects.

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
    pts = content_points(drawing, configurations, exclude=ground)
    if extra_points is not None and len(extra_points):
        pts = np.concatenate([pts, np.asarray(extra_points, dtype=np.float64).reshape(-1, 3)])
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
        env = [i for i in range(drawing.n_robot_parts, len(drawing.parts)) if i not in ground]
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
    )


# =========================================================================== drawing one scene


def _shade(rgb: np.ndarray, normals: np.ndarray, light: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Flat Lambert + a faint Blinn highlight; ``rgb`` (m, 3) or (3,)."""
    d = np.clip(normals @ light, 0.0, 1.0)
    hv = light + eye
    hv = hv / np.linalg.norm(hv)
    s = np.clip(normals @ hv, 0.0, 1.0) ** 24
    c = rgb * (0.42 + 0.58 * d)[:, None] + 0.18 * s[:, None]
    return np.clip(c, 0.0, 1.0)


def _corner(ix: int, iy: int, iz: int) -> int:
    return ix * 4 + iy * 2 + iz


# the 12 box edges: (corner a, corner b, (axis, side) of the two faces that meet there)
_BOX_EDGES: list[tuple[int, int, tuple[tuple[int, int], tuple[int, int]]]] = []
for _ax in range(3):
    _o1, _o2 = [a for a in range(3) if a != _ax]
    for _s1 in (0, 1):
        for _s2 in (0, 1):
            _ia = [0, 0, 0]
            _ia[_o1], _ia[_o2] = _s1, _s2
            _ib = list(_ia)
            _ib[_ax] = 1
            _BOX_EDGES.append((_corner(*_ia), _corner(*_ib), ((_o1, _s1), (_o2, _s2))))


def _outline_segments(part: _Part, pose: pin.SE3, eye: np.ndarray, grow: float = 0.0) -> np.ndarray:
    """The visible edges (k, 2, 3) of a part's box (or its bounding box), in the world.

    An edge is visible when one of the two faces meeting there faces the camera.
    """
    if part.box is not None:
        h = np.asarray(part.box) / 2.0 + grow
        lo, hi = -h, h
    else:
        pts = part.tris.reshape(-1, 3)
        lo, hi = pts.min(axis=0) - grow, pts.max(axis=0) + grow
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w = c @ pose.rotation.T + pose.translation
    facing = pose.rotation.T @ eye  # camera direction in the part frame
    segs = []
    for a, b, faces in _BOX_EDGES:
        if any((facing[axis] > 1e-9) if side else (facing[axis] < -1e-9) for axis, side in faces):
            segs.append([w[a], w[b]])
    return np.array(segs).reshape(-1, 2, 3)


class _Panel:
    """One 3D axes showing the scene; artists made once, updated per draw."""

    def __init__(self, fig: Figure, rect: Sequence[float], drawing: SceneDrawing, view: View, label_size: float = 8.0):
        self.drawing = drawing
        self.view = view
        self.label_size = label_size
        ax = fig.add_axes(rect, projection="3d")
        ax.set_proj_type("ortho")
        ax.computed_zorder = False
        ax.set_axis_off()
        ax.view_init(elev=view.elev, azim=view.azim)
        self.ax = ax
        if not view.fitted:
            view = self._fit(view)
            self.view = view
        self._apply(view)
        ax.patch.set_alpha(0.0)
        self._ground = None
        if view.ground and view.ground_rect is not None:
            rgba = np.mean([drawing.parts[g].rgba for g in view.ground], axis=0)
            pale = 0.6 + 0.4 * np.asarray(rgba[:3])  # a pale version of the floor color
            x0, y0, x1, y1 = view.ground_rect
            z = view.ground_z
            quad = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
            self._ground = Poly3DCollection(
                [quad], facecolors=[(*pale, 1.0)], edgecolors=[(0.78, 0.78, 0.78, 1.0)], linewidths=0.6, zorder=0
            )
            ax.add_collection3d(self._ground, autolim=False)
        self._mesh = Poly3DCollection(np.zeros((1, 3, 3)), zorder=1, linewidths=0.6, zsort="average")
        ax.add_collection3d(self._mesh, autolim=False)
        self._path = Line3DCollection(_NO_SEGMENTS, colors=[_PATH], linewidths=1.1, linestyles="-", alpha=0.8, zorder=2)
        ax.add_collection3d(self._path, autolim=False)
        self._ghost = Line3DCollection(
            _NO_SEGMENTS, colors=[_GHOST], linewidths=1.1, linestyles=(0, (3.0, 2.0)), zorder=3
        )
        ax.add_collection3d(self._ghost, autolim=False)
        self._outline = Line3DCollection(_NO_SEGMENTS, colors=[_OUTLINE], linewidths=1.0, zorder=4)
        ax.add_collection3d(self._outline, autolim=False)
        self._labels: list = []

    def _apply(self, view: View) -> None:
        ax = self.ax
        ax.set_xlim(view.lo[0], view.hi[0])
        ax.set_ylim(view.lo[1], view.hi[1])
        ax.set_zlim(view.lo[2], view.hi[2])
        ax.set_box_aspect(tuple(np.maximum(view.hi - view.lo, 1e-6)), zoom=view.zoom)

    def _project(self, pts: np.ndarray) -> np.ndarray:
        ax = self.ax
        xs, ys, _ = proj3d.proj_transform(pts[:, 0], pts[:, 1], pts[:, 2], ax.get_proj())
        return ax.transData.transform(np.stack([xs, ys], axis=1))

    def _fit(self, view: View, fill: float = 0.96) -> View:
        """Shift the limits and zoom so that ``view.points`` fill this axes, centred."""
        from dataclasses import replace

        self._apply(replace(view, zoom=1.0))
        pts = view.points if len(view.points) else np.array([view.lo, view.hi])
        disp = self._project(pts)
        # mplot3d shrinks the axes to a square; fill the whole rectangle it was given
        bb = self.ax.get_position(original=True).transformed(self.ax.figure.transFigure)
        dmin, dmax = disp.min(axis=0), disp.max(axis=0)
        off = (dmin + dmax) / 2.0 - np.array([(bb.x0 + bb.x1) / 2.0, (bb.y0 + bb.y1) / 2.0])
        size = np.maximum(dmax - dmin, 1.0)
        # screen right/up in the world, and their pixel images, to turn the offset into a shift
        a, e = math.radians(view.azim), math.radians(view.elev)
        right = np.array([-math.sin(a), math.cos(a), 0.0])
        up = np.array([-math.sin(e) * math.cos(a), -math.sin(e) * math.sin(a), math.cos(e)])
        c = (view.lo + view.hi) / 2.0
        p = self._project(np.array([c, c + right, c + up]))
        M = np.stack([p[1] - p[0], p[2] - p[0]], axis=1)
        try:
            u, v = np.linalg.solve(M, off)
        except np.linalg.LinAlgError:
            u, v = 0.0, 0.0
        shift = u * right + v * up
        zoom = float(min(bb.width / size[0], bb.height / size[1])) * fill
        return replace(view, lo=view.lo + shift, hi=view.hi + shift, zoom=zoom, fitted=True)

    def draw(
        self,
        q: np.ndarray,
        state: SceneState,
        highlight: Sequence[str] = (),
        ghosts: Sequence[tuple[str, pin.SE3]] = (),
        path: np.ndarray | None = None,
    ) -> None:
        """Pose everything at ``q``/``state``; outline and label ``highlight``
        frames, dash ``ghosts`` (frame, old pose), trace ``path`` (n, 3)."""
        d = self.drawing
        view = self.view
        eye, light = view.eye, view.light
        poses = d.poses(q, state)
        tri_list: list[np.ndarray] = []
        col_list: list[np.ndarray] = []
        by_name: dict[str, int] = {}
        for i, (part, T) in enumerate(zip(d.parts, poses, strict=True)):
            if part.frame is not None:
                by_name[part.frame] = i
            if i in view.ground:
                continue
            R, p = T.rotation, T.translation
            n = part.normals @ R.T
            keep = (n @ eye) > -1e-6 if part.cull else np.ones(len(n), dtype=bool)
            if not keep.any():
                continue
            tri_list.append(part.tris[keep] @ R.T + p)
            col_list.append(_shade(part.rgba[:3], n[keep], light, eye))
        if tri_list:
            tris = np.concatenate(tri_list)
            rgb = np.concatenate(col_list)
        else:
            tris, rgb = np.zeros((1, 3, 3)), np.ones((1, 3))
        rgba = np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1)
        self._mesh.set_verts(tris)
        self._mesh.set_facecolor(rgba)
        self._mesh.set_edgecolor(rgba)
        # highlights
        segs = [
            _outline_segments(d.parts[by_name[f]], poses[by_name[f]], eye, 0.005) for f in highlight if f in by_name
        ]
        self._outline.set_segments(np.concatenate(segs) if segs else _NO_SEGMENTS)
        gsegs = [_outline_segments(d.parts[by_name[f]], T, eye, 0.0) for f, T in ghosts if f in by_name]
        self._ghost.set_segments(np.concatenate(gsegs) if gsegs else _NO_SEGMENTS)
        if path is not None and len(path) >= 2:
            self._path.set_segments(np.stack([path[:-1], path[1:]], axis=1))
        else:
            self._path.set_segments(_NO_SEGMENTS)
        for t in self._labels:
            t.remove()
        self._labels = []
        top = view.hi[2] - view.lo[2]
        for f in highlight:
            if f not in by_name:
                continue
            i = by_name[f]
            p = poses[i].translation
            _lo, hi = d.bounds(poses, [i])
            color = d.parts[i].rgba
            txt = self.ax.text(
                p[0],
                p[1],
                hi[2] + 0.05 * top,
                f,
                fontsize=self.label_size,
                ha="center",
                va="bottom",
                zorder=5,
                color="#111111",
                bbox=dict(boxstyle="round,pad=0.18", fc=(1, 1, 1, 0.85), ec=tuple(color[:3]), lw=1.2),
            )
            self._labels.append(txt)


# =========================================================================== storyboard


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


def _grid(n: int, columns: int | None) -> tuple[int, int]:
    if columns is None:
        columns = n if n <= 4 else (4 if n <= 8 else 5)
    columns = max(1, min(columns, n))
    return int(math.ceil(n / columns)), columns


def _check_ext(path: str | os.PathLike[str], allowed: Sequence[str], what: str) -> str:
    ext = Path(path).suffix.lower()
    if ext not in allowed:
        raise RenderError(f"{path}: unknown {what} format {ext or '(none)'!r}; use one of {', '.join(allowed)}")
    return ext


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
    _check_ext(path, STORYBOARD_FORMATS, "storyboard")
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
    fig = Figure(figsize=(fig_w, fig_h), dpi=dpi, facecolor=_BG)
    FigureCanvasAgg(fig)
    n_actions = sum(1 for op in plan.ops if isinstance(op, Action))
    if title is None:
        title = f"{scene.name}: {n_actions} action{'s' if n_actions != 1 else ''}"
    fig.text(0.5, 1 - (title_h * 0.5) / fig_h, title, ha="center", va="center", fontsize=13, weight="bold")
    _storyboard_legend(fig, 1 - (title_h * 0.5) / fig_h)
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
        panel = _Panel(fig, rect, d, view)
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
            _ellipsize(step.caption, 44),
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
    fig.savefig(os.fspath(path), dpi=dpi, facecolor=_BG)
    return StoryboardLayout(os.fspath(path), rows, cols, tuple(panels), W, H, time.perf_counter() - t_start)


def _storyboard_legend(fig: Figure, y: float) -> None:
    """Key to the marks, at the right end of the title row."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D(
            [], [], color=_OUTLINE, lw=1.2, marker="s", mfc="none", mec=_OUTLINE, ms=7, ls="none", label="moved object"
        ),
        Line2D([], [], color=_GHOST, lw=1.1, ls=(0, (3.0, 2.0)), label="where it was"),
        Line2D([], [], color=_PATH, lw=1.3, label="hand path"),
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


def _ellipsize(s: str, n: int) -> str:
    return s if len(s) <= n else s[: n - 1] + "\u2026"


def _densify(qs: np.ndarray, per_segment: int = 6) -> np.ndarray:
    """Configurations along the polyline through ``qs`` (joint-space interpolation)."""
    if len(qs) < 2:
        return qs
    out = [qs[0]]
    for a, b in itertools.pairwise(qs):
        for s in np.linspace(0, 1, per_segment + 1)[1:]:
            out.append(a + (b - a) * s)
    return np.array(out)


# =========================================================================== animation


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
    _check_ext(path, ANIMATION_FORMATS, "animation")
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
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi, facecolor=_BG)
    canvas = FigureCanvasAgg(fig)
    head = 0.11
    panel = _Panel(fig, (0.0, 0.0, 1.0, 1.0 - head), d, view, label_size=8)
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
        cap.set_text(_ellipsize(tl.captions[step], 52))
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


# =========================================================================== joint plot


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
    _check_ext(path, PLOT_FORMATS, "plot")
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
    fig = Figure(figsize=size, dpi=dpi, facecolor=_BG)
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
            " " + _ellipsize(tl.captions[k], 30),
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
    fig.savefig(os.fspath(path), dpi=dpi, facecolor=_BG)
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
