"""The 3D page: a viser server drawing a :class:`~.model.ViewModel` (three.js in the browser).

:class:`Viewer` binds 127.0.0.1 unless told otherwise, serves viser's bundled
client (no file is fetched from anywhere else at run time), builds the scene
once (robot visual meshes from the URDF, environment objects with their
colors, a grid) and then redraws at its own frame rate from the model's
latest snapshot, only when the model changed: body poses, red bodies of a
failed check, the end-effector path of each motion of the plan, the current
action as a caption (panel and a label over the hand), progress.
"""

from __future__ import annotations

import html
import io
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .model import Poser, RobotGeometry, Snapshot, ViewModel

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "Camera",
    "Viewer",
    "add_player_controls",
    "default_camera",
    "project",
]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
DEFAULT_FPS = 30.0

_RED = (230, 40, 40)
_PATH_COLORS = ((80, 170, 255), (255, 170, 60), (120, 220, 120), (220, 120, 220), (240, 230, 90), (90, 220, 220))
_DEFAULT_ROBOT = (0.85, 0.85, 0.88, 1.0)


def _rgb(c) -> tuple[int, int, int]:
    return tuple(int(round(255 * max(0.0, min(1.0, float(v))))) for v in c[:3])  # type: ignore[return-value]


@dataclass(frozen=True)
class Camera:
    """A perspective camera: position, target, up, vertical field of view (rad)."""

    position: np.ndarray
    look_at: np.ndarray
    up: np.ndarray
    fov: float


def default_camera(model_scene) -> Camera:
    """The page's initial camera for a scene: the robot and its work space from the front-left, above."""
    from tmkit_planner.checker import Checker

    scene = model_scene
    ee = np.array(Checker(scene).frame_pose(scene.end_effector, scene.start_q).translation)
    target = np.array([ee[0] * 0.5, ee[1] * 0.5, max(0.3, ee[2] * 0.6)])
    return Camera(target + np.array([1.1, -1.3, 0.7]), target, np.array([0.0, 0.0, 1.0]), math.radians(55.0))


def project(points: np.ndarray, camera: Camera, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (n, 2) of world points seen by ``camera`` in a ``width`` x ``height`` view."""
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    f = camera.look_at - camera.position
    f = f / np.linalg.norm(f)
    r = np.cross(f, camera.up)
    r = r / np.linalg.norm(r)
    u = np.cross(r, f)
    d = p - camera.position
    z = d @ f
    t = math.tan(camera.fov / 2)
    x = (d @ r) / (z * t * (width / height))
    y = (d @ u) / (z * t)
    return np.stack([(x + 1) / 2 * width, (1 - y) / 2 * height], axis=1)


@dataclass
class _Body:
    handle: object
    red: object | None  # the red copy shown during a violation (meshes), or None (primitives recolor)
    color: tuple[int, int, int] | None


class Viewer:
    """Serve the view of ``model`` on ``host:port`` (port 0: any free port; a taken port: the next free one)."""

    def __init__(
        self,
        model: ViewModel,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        title: str = "tmkit view",
        fps: float = DEFAULT_FPS,
    ):
        import viser

        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {fps}")
        self.model = model
        self.fps = fps
        self.poser = Poser(model.scene)
        import contextlib

        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own banner; we print the URL
            self.server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
        self.server.gui.configure_theme(dark_mode=True, show_share_button=False, control_width="medium")
        self.server.scene.set_up_direction("+z")
        self._meshes: dict[str, tuple[bytes, object]] = {}
        self._build_scene()
        self._build_gui(title)
        self._drawn = -1
        self._drawn_plan = -1
        self._bad: frozenset[str] = frozenset()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.frames_drawn = 0
        self.extra_status: Callable[[], str] | None = None
        self.before_draw: Callable[[], object] | None = None
        self.draw(force=True)

    # ------------------------------------------------------------------ setup

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.port}/"

    def _mesh(self, path: str):
        """(GLB bytes with the file's materials, one merged trimesh) of a mesh file, cached."""
        if path not in self._meshes:
            import trimesh

            try:
                loaded = trimesh.load(path)
            except Exception as e:
                raise RuntimeError(f"cannot load mesh {path}: {e}") from None
            buf = io.BytesIO()
            loaded.export(buf, file_type="glb")
            merged = loaded.to_mesh() if isinstance(loaded, trimesh.Scene) else loaded
            self._meshes[path] = (buf.getvalue(), merged)
        return self._meshes[path]

    def _add_robot_geometry(self, g: RobotGeometry) -> _Body:
        sc = self.server.scene
        name = f"/robot/{g.name}"
        color = _rgb(g.color) if g.color is not None else None
        if g.kind == "mesh":
            glb, merged = self._mesh(g.mesh_path)
            if color is None:
                h = sc.add_glb(name, glb, scale=g.scale)
            else:
                h = sc.add_mesh_simple(
                    name, np.asarray(merged.vertices) * g.scale, np.asarray(merged.faces), color=color
                )
            red = sc.add_mesh_simple(
                f"/robot_bad/{g.name}",
                np.asarray(merged.vertices) * g.scale,
                np.asarray(merged.faces),
                color=_RED,
                visible=False,
            )
            return _Body(h, red, color)
        c = color or _rgb(_DEFAULT_ROBOT)
        if g.kind == "box":
            h = sc.add_box(name, color=c, dimensions=g.size)
        elif g.kind == "cylinder":
            h = sc.add_cylinder(name, radius=g.size[0], height=g.size[1], color=c)
        else:
            h = sc.add_icosphere(name, radius=g.size[0], color=c)
        return _Body(h, None, c)

    def _add_object(self, name: str) -> _Body:
        sc = self.server.scene
        geom = self.model.scene.frames[name].geometry
        assert geom is not None
        color = _rgb(geom.color)
        opacity = float(geom.color[3]) if geom.color[3] < 1 else None
        node = f"/objects/{name}"
        if geom.kind == "box":
            h = sc.add_box(node, color=color, dimensions=tuple(geom.size), opacity=opacity)
        elif geom.kind == "cylinder":
            h = sc.add_cylinder(node, radius=geom.radius, height=geom.length, color=color, opacity=opacity)
        elif geom.kind == "sphere":
            h = sc.add_icosphere(node, radius=geom.radius, color=color, opacity=opacity)
        else:
            _, merged = self._mesh(geom.mesh)
            h = sc.add_mesh_simple(
                node,
                np.asarray(merged.vertices) * np.asarray(geom.scale),
                np.asarray(merged.faces),
                color=color,
                opacity=opacity,
            )
        return _Body(h, None, color)

    def _build_scene(self) -> None:
        sc = self.server.scene
        scene = self.model.scene
        sc.add_grid("/grid", width=4.0, height=4.0, cell_size=0.1, section_size=1.0, position=(0.0, 0.0, 0.0005))
        self.robot = [self._add_robot_geometry(g) for g in self.poser.geometries]
        self.objects = {n: self._add_object(n) for n in self.poser.objects}
        self.caption = sc.add_label("/caption/0", "", font_screen_scale=1.2, visible=False)
        self._caption_text = ""
        self._caption_n = 0
        self._paths: list[object] = []
        cam = default_camera(scene)
        self.server.initial_camera.fov = cam.fov
        self.server.initial_camera.look_at = tuple(cam.look_at)
        self.server.initial_camera.position = tuple(cam.position)
        sc.add_light_directional("/lights/key", color=(255, 255, 255), intensity=1.2, position=(2.0, -2.5, 3.0))

    def _build_gui(self, title: str) -> None:
        gui = self.server.gui
        self.status_md = gui.add_markdown(f"**{html.escape(title)}**")
        self.action_md = gui.add_markdown("Action: -")
        self.progress = gui.add_progress_bar(0.0, animated=False)
        self.check_md = gui.add_markdown("Check: no report yet")
        self.notes_md = gui.add_markdown("")
        self.show_paths = gui.add_checkbox("Plan paths", initial_value=True)
        self.show_paths.on_update(lambda _: self._set_paths_visible(self.show_paths.value))

    def _set_paths_visible(self, visible: bool) -> None:
        for h in self._paths:
            h.visible = visible  # type: ignore[attr-defined]

    # ------------------------------------------------------------------ drawing

    def draw(self, force: bool = False) -> bool:
        """Draw the model's latest snapshot if it changed; True when something was sent."""
        snap = self.model.snapshot()
        if not force and snap.version == self._drawn:
            return False
        with self.server.atomic():
            self._draw_bodies(snap)
            if snap.plan_version != self._drawn_plan:
                self._draw_paths(snap)
            self._draw_text(snap)
        self._drawn = snap.version
        self.frames_drawn += 1
        return True

    def _draw_bodies(self, snap: Snapshot) -> None:
        bad = snap.bad_bodies
        for g, body, (p, wxyz) in zip(self.poser.geometries, self.robot, self.poser.robot_poses(snap.q), strict=True):
            self._place(body, p, wxyz, g.link in bad)
        for name, (p, wxyz) in self.poser.object_poses(snap.q, snap.state).items():
            self._place(self.objects[name], p, wxyz, name in bad)
        self._bad = bad

    def _place(self, body: _Body, p: np.ndarray, wxyz: np.ndarray, bad: bool) -> None:
        h = body.handle
        h.position = p  # type: ignore[attr-defined]
        h.wxyz = wxyz  # type: ignore[attr-defined]
        if body.red is not None:
            body.red.visible = bad  # type: ignore[attr-defined]
            h.visible = not bad  # type: ignore[attr-defined]
            if bad:
                body.red.position = p  # type: ignore[attr-defined]
                body.red.wxyz = wxyz  # type: ignore[attr-defined]
        elif body.color is not None:
            want = _RED if bad else body.color
            if tuple(h.color) != want:  # type: ignore[attr-defined]
                h.color = want  # type: ignore[attr-defined]

    def _draw_paths(self, snap: Snapshot) -> None:
        for h in self._paths:
            h.remove()  # type: ignore[attr-defined]
        self._paths = []
        for i, pts in enumerate(snap.paths):
            if len(pts) < 2:
                continue
            seg = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
            color = _PATH_COLORS[i % len(_PATH_COLORS)]
            self._paths.append(
                self.server.scene.add_line_segments(
                    f"/plan/motion_{i}",
                    seg,
                    color,
                    thickness=3.0,
                    thickness_units="screen",
                    visible=self.show_paths.value,
                )
            )
        self._drawn_plan = snap.plan_version

    def _draw_text(self, snap: Snapshot) -> None:
        action = snap.action or "-"
        self.action_md.content = f"**Action** (op {snap.op_index}): `{action}`" if snap.action else "Action: -"
        if math.isnan(snap.progress):
            self.progress.value = 0.0
        else:
            self.progress.value = 100.0 * snap.progress
        if snap.violations:
            lines = "\n".join(f"- {html.escape(v)}" for v in snap.violations[:8])
            self.check_md.content = f"**Check: violation**\n{lines}"
        elif snap.check_ok and snap.version > 0:
            self.check_md.content = "Check: ok"
        self._draw_status(snap)
        ee = self.poser.frame_position(self.model.scene.end_effector, snap.q, snap.state)
        text = action if not snap.violations else f"{action}\nVIOLATION: {snap.violations[0]}"
        visible = bool(snap.action or snap.violations)
        pos = ee + np.array([0.0, 0.0, 0.15])
        if text != self._caption_text:
            # the client does not redraw a label whose text changes: replace it
            self.caption.remove()  # type: ignore[attr-defined]
            self._caption_n += 1
            self.caption = self.server.scene.add_label(
                f"/caption/{self._caption_n}", text, font_screen_scale=1.2, position=pos, visible=visible
            )
            self._caption_text = text
        else:
            self.caption.position = pos  # type: ignore[attr-defined]
            self.caption.visible = visible  # type: ignore[attr-defined]

    def _draw_status(self, snap: Snapshot) -> None:
        extra = self.extra_status() if self.extra_status is not None else ""
        notes = "\n".join(f"- {html.escape(n)}" for n in snap.notes)
        content = "\n\n".join(x for x in (extra, notes) if x)
        if content != self.notes_md.content:
            self.notes_md.content = content

    # ------------------------------------------------------------------ loop

    def start(self) -> Viewer:
        """Redraw on a thread of its own at :attr:`fps` (only when the model changed)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, name="tmkit-view-draw", daemon=True)
            self._thread.start()
        return self

    def _loop(self) -> None:
        period = 1.0 / self.fps
        nxt = time.monotonic()
        last_status = 0.0
        while not self._stop.is_set():
            if self.before_draw is not None:
                self.before_draw()
            drawn = self.draw()
            now = time.monotonic()
            if drawn:
                last_status = now
            elif self.extra_status is not None and now - last_status > 0.5:
                self._draw_status(self.model.snapshot())  # counters move even when the picture does not
                last_status = now
            nxt += period
            delay = nxt - time.monotonic()
            if delay < 0:
                nxt = time.monotonic()
                delay = 0
            self._stop.wait(delay)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.server.stop()


def add_player_controls(viewer: Viewer, player, step: float) -> dict:
    """Timeline scrubber, play/pause, speed and loop in the page's panel, bound to ``player``."""
    gui = viewer.server.gui
    tl = player.timeline
    duration = max(tl.duration, step)
    folder = gui.add_folder("Timeline")
    with folder:
        slider = gui.add_slider("Time (s)", min=0.0, max=duration, step=step, initial_value=0.0)
        play = gui.add_button("Play / pause")
        speed = gui.add_dropdown("Speed", ("0.25", "0.5", "1", "2", "4"), initial_value="1")
        loop = gui.add_checkbox("Loop", initial_value=player.loop)

    @slider.on_update
    def _(event) -> None:
        if event.client is not None:  # the user scrubbed (the player's own updates come without a client)
            player.pause()
            player.seek(slider.value)

    @play.on_click
    def _(_event) -> None:
        if player.playing:
            player.pause()
        else:
            player.play()

    @speed.on_update
    def _(_event) -> None:
        player.speed = float(speed.value)

    @loop.on_update
    def _(_event) -> None:
        player.loop = bool(loop.value)

    def on_time(t: float) -> None:
        slider.value = round(round(min(t, duration) / step) * step, 6)

    player.on_time = on_time
    return {"slider": slider, "play": play, "speed": speed, "loop": loop}
