"""The 3D page: a viser server drawing a :class:`~.model.ViewModel` (three.js in the browser).

:class:`Viewer` binds 127.0.0.1 unless told otherwise, serves viser's bundled
client (no file is fetched from anywhere else at run time), builds the scene
once (robot visual meshes from the URDF, environment objects with their
colors, a grid: :mod:`.scene3d`) and then redraws at its own frame rate from the model's
latest snapshot, only when the model changed: body poses, red bodies of a
failed check, the end-effector path of each motion of the plan, the current
action as a caption (panel and a label over the hand), progress.

Shared and per viewer: the robot's and objects' nodes of the shared picture are the
server's (every viewer gets them); each viewer has its own panel, caption and plan
paths, and, offline, its own timeline controls.  A viewer that scrubs or plays on its
own gets its own model and robot nodes (client-scoped nodes of the same names shadow
the shared ones for it alone); only viewers given control (``control``,
``control_token``) move the shared timeline.  Connections are bounded
(``max_clients``); a viewer's state is dropped on disconnect and the freed memory is
given back to the system.
"""

from __future__ import annotations

import contextlib
import gc
import hmac
import html
import io
import math
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .model import Poser, Snapshot, ViewModel
from .scene3d import Bodies, Camera, SceneNodes, default_camera, project

__all__ = [
    "DEFAULT_FPS",
    "DEFAULT_HOST",
    "DEFAULT_MAX_CLIENTS",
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
#: Most viewers served at once (each costs its panel, and its own robot nodes while it scrubs alone).
DEFAULT_MAX_CLIENTS = 16

_PATH_COLORS = ((80, 170, 255), (255, 170, 60), (120, 220, 120), (220, 120, 220), (240, 230, 90), (90, 220, 220))


@dataclass
class _Cursor:
    """A viewer's own place on the timeline."""

    time: float = 0.0
    playing: bool = False
    speed: float = 1.0
    loop: bool = True


class _ClientView:
    """What one viewer has of its own: its panel, caption and plan paths, its timeline controls and,
    while it scrubs on its own, its own model and robot nodes.  Everything is dropped on disconnect."""

    def __init__(self, viewer: Viewer, client, control: bool):
        self.viewer = viewer
        self.client = client
        self.id = int(client.client_id)
        self.control = control
        gui, sc = client.gui, client.scene
        self.handles: list[object] = []
        add = self._keep
        self.status_md = add(gui.add_markdown(f"**{html.escape(viewer.title)}**"))
        self.action_md = add(gui.add_markdown("Action: -"))
        self.progress = add(gui.add_progress_bar(0.0, animated=False))
        self.check_md = add(gui.add_markdown("Check: no report yet"))
        self.notes_md = add(gui.add_markdown(""))
        self.show_paths = add(gui.add_checkbox("Plan paths", initial_value=True))
        self.show_paths.on_update(lambda _: self._paths_visible(bool(self.show_paths.value)))
        self.sc = sc
        self.caption = sc.add_label("/caption/0", "", font_screen_scale=1.2, visible=False)
        self.caption_text = ""
        self.caption_n = 0
        self.paths: list[object] = []
        self.drawn = -1
        self.drawn_plan = -1
        self.notes = ""
        # own timeline (offline views)
        self.cursor = _Cursor()
        self.private = False
        self.model: ViewModel | None = None
        self.bodies: Bodies | None = None
        self.slider = self.play_btn = self.speed = self.loop = self.follow_btn = self.mode_md = None
        self.shown_time = -1.0
        if viewer.player is not None:
            self._add_timeline(gui)

    def _keep(self, h):
        self.handles.append(h)
        return h

    # ------------------------------------------------------------------ timeline controls
    def _add_timeline(self, gui) -> None:
        v, player = self.viewer, self.viewer.player
        duration, step = v.duration, v.step
        self.cursor = _Cursor(time=player.time, speed=player.speed, loop=player.loop)
        folder = self._keep(gui.add_folder("Timeline"))
        with folder:
            self.mode_md = self._keep(gui.add_markdown(self._mode_text()))
            self.slider = self._keep(
                gui.add_slider("Time (s)", min=0.0, max=duration, step=step, initial_value=_snap(player.time, v))
            )
            self.play_btn = self._keep(gui.add_button("Play / pause"))
            self.speed = self._keep(gui.add_dropdown("Speed", ("0.25", "0.5", "1", "2", "4"), initial_value="1"))
            self.loop = self._keep(gui.add_checkbox("Loop", initial_value=player.loop))
            self.follow_btn = self._keep(gui.add_button("Follow the shared timeline", visible=False))
            if v.control_token:
                tok = self._keep(gui.add_text("Control token", initial_value=""))
                tok.on_update(lambda e: self._token(e, tok))
        self.slider.on_update(self._on_slider)
        self.play_btn.on_click(self._on_play)
        self.speed.on_update(self._on_speed)
        self.loop.on_update(self._on_loop)
        self.follow_btn.on_click(lambda e: self._mine(e) and self.follow())

    def _mode_text(self) -> str:
        if self.control:
            return "You drive the shared timeline (every viewer following it sees your changes)."
        if self.private:
            return "Your own timeline (other viewers do not see it)."
        return "Following the shared timeline; scrub or play to look on your own."

    def _mine(self, event) -> bool:
        """True for an event this viewer made (the server's own updates come without a client)."""
        c = getattr(event, "client", None)
        return c is not None and int(c.client_id) == self.id

    def _token(self, event, tok) -> None:
        if not self._mine(event) or self.viewer.control_token is None:
            return
        if hmac.compare_digest(str(tok.value).encode(), self.viewer.control_token.encode()):
            self.control = True
            if self.private:
                self.follow()
            self.mode_md.content = self._mode_text()  # type: ignore[union-attr]

    def _on_slider(self, event) -> None:
        if not self._mine(event):
            return
        t = float(self.slider.value)  # type: ignore[union-attr]
        if self.control:
            self.viewer.player.pause()
            self.viewer.player.seek(t)
            return
        self.go_private()
        self.cursor.time, self.cursor.playing = t, False
        self.shown_time = -1.0  # send it back: a shared time in flight may have overwritten it in the page

    def _on_play(self, event) -> None:
        if not self._mine(event):
            return
        player = self.viewer.player
        if self.control:
            player.pause() if player.playing else player.play()
            return
        if not self.private:
            self.go_private()
            self.cursor.playing = not player.playing
            return
        c = self.cursor
        if not c.playing and c.time >= self.viewer.duration:
            c.time = 0.0
        c.playing = not c.playing

    def _on_speed(self, event) -> None:
        if self._mine(event):
            self.cursor.speed = float(self.speed.value)  # type: ignore[union-attr]
            if self.control:
                self.viewer.player.speed = self.cursor.speed

    def _on_loop(self, event) -> None:
        if self._mine(event):
            self.cursor.loop = bool(self.loop.value)  # type: ignore[union-attr]
            if self.control:
                self.viewer.player.loop = self.cursor.loop

    def go_private(self) -> None:
        """Look on one's own: a model and robot nodes of this viewer only, at the shared time for now."""
        if self.private:
            return
        v = self.viewer
        self.model = ViewModel(v.model.scene)
        self.model.set_paths(v.timeline.paths)
        self.cursor.time, self.cursor.playing = v.player.time, False
        v.timeline.apply(self.model, self.cursor.time)
        self.bodies = Bodies(v.nodes, self.sc)  # shadows the shared robot for this viewer
        self.private = True
        self.drawn = -1
        self.follow_btn.visible = True  # type: ignore[union-attr]
        self.mode_md.content = self._mode_text()  # type: ignore[union-attr]

    def follow(self) -> None:
        """Back to the shared timeline: this viewer's own robot nodes go, the shared ones show again."""
        if self.bodies is not None:
            self.bodies.remove()
        self.bodies, self.model, self.private = None, None, False
        self.drawn = -1
        if self.follow_btn is not None:
            self.follow_btn.visible = False  # type: ignore[attr-defined]
            self.mode_md.content = self._mode_text()  # type: ignore[union-attr]

    # ------------------------------------------------------------------ drawing
    def step(self, dt: float, shared: Snapshot) -> None:
        """Advance this viewer's own time and redraw what changed for it."""
        v = self.viewer
        if self.private and self.model is not None:
            c = self.cursor
            if c.playing:
                t = c.time + dt * c.speed
                if t >= v.duration:
                    t, c.playing = (0.0, True) if c.loop else (v.duration, False)
                c.time = t
                v.timeline.apply(self.model, t)
            snap = self.model.snapshot()
            if self.bodies is not None and snap.version != self.bodies.drawn:
                with self.client.atomic():
                    self.bodies.draw(v.poser, snap)
            t_shown = c.time
        else:
            snap = shared
            t_shown = v.player.time if v.player is not None else 0.0
        if snap.version != self.drawn or (not self.private and self.drawn_plan != snap.plan_version):
            with self.client.atomic():
                self._draw_text(snap)
                if snap.plan_version != self.drawn_plan:
                    self._draw_paths(snap)
            self.drawn = snap.version
        if self.slider is not None and abs(t_shown - self.shown_time) >= v.step / 2:
            self.slider.value = _snap(t_shown, v)
            self.shown_time = t_shown

    def _paths_visible(self, visible: bool) -> None:
        for h in self.paths:
            h.visible = visible  # type: ignore[attr-defined]

    def _draw_paths(self, snap: Snapshot) -> None:
        for h in self.paths:
            h.remove()  # type: ignore[attr-defined]
        self.paths = []
        for i, pts in enumerate(snap.paths):
            if len(pts) < 2:
                continue
            seg = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
            self.paths.append(
                self.sc.add_line_segments(
                    f"/plan/motion_{i}",
                    seg,
                    _PATH_COLORS[i % len(_PATH_COLORS)],
                    thickness=3.0,
                    thickness_units="screen",
                    visible=bool(self.show_paths.value),
                )
            )
        self.drawn_plan = snap.plan_version

    def _draw_text(self, snap: Snapshot) -> None:
        v = self.viewer
        action = snap.action or "-"
        self.action_md.content = f"**Action** (op {snap.op_index}): `{action}`" if snap.action else "Action: -"
        self.progress.value = 0.0 if math.isnan(snap.progress) else 100.0 * snap.progress
        if snap.violations:
            lines = "\n".join(f"- {html.escape(x)}" for x in snap.violations[:8])
            self.check_md.content = f"**Check: violation**\n{lines}"
        elif snap.check_ok and snap.version > 0:
            self.check_md.content = "Check: ok"
        self.draw_status(snap)
        ee = v.poser.frame_position(v.model.scene.end_effector, snap.q, snap.state)
        text = action if not snap.violations else f"{action}\nVIOLATION: {snap.violations[0]}"
        visible = bool(snap.action or snap.violations)
        pos = ee + np.array([0.0, 0.0, 0.15])
        if text != self.caption_text:
            # the client does not redraw a label whose text changes: replace it
            self.caption.remove()  # type: ignore[attr-defined]
            self.caption_n += 1
            self.caption = self.sc.add_label(
                f"/caption/{self.caption_n}", text, font_screen_scale=1.2, position=pos, visible=visible
            )
            self.caption_text = text
        else:
            self.caption.position = pos  # type: ignore[attr-defined]
            self.caption.visible = visible  # type: ignore[attr-defined]

    def draw_status(self, snap: Snapshot) -> None:
        v = self.viewer
        extra = v.extra_status() if v.extra_status is not None else ""
        notes = "\n".join(f"- {html.escape(n)}" for n in snap.notes)
        content = "\n\n".join(x for x in (extra, notes) if x)
        if content != self.notes:
            self.notes_md.content = content
            self.notes = content

    def close(self) -> None:
        """Drop everything this viewer had (its handles, callbacks and model), so memory returns."""
        self.follow()
        self.handles.clear()
        self.paths.clear()
        self.caption = None
        self.slider = self.play_btn = self.speed = self.loop = self.follow_btn = self.mode_md = None
        self.client = None
        self.sc = None


def _release_memory() -> None:
    """Give freed memory back to the system (glibc's ``malloc_trim``; elsewhere nothing).

    A viewer costs some MB of short-lived native buffers (its messages, its meshes, its
    checker); freed, they stay in the allocator's arenas and RSS only grows with every
    viewer that comes and goes.  Trimming after disconnects returns them."""
    global _TRIM
    if _TRIM is None:
        try:
            import ctypes

            _TRIM = ctypes.CDLL("libc.so.6").malloc_trim
            _TRIM.argtypes = [ctypes.c_size_t]
        except (OSError, AttributeError):
            _TRIM = False
    gc.collect()
    if _TRIM:
        _TRIM(0)


_TRIM = None


def _snap(t: float, v: Viewer) -> float:
    return round(round(min(max(t, 0.0), v.duration) / v.step) * v.step, 6)


class Viewer:
    """Serve the view of ``model`` on ``host:port`` (port 0: any free port; a taken port: the next free one).

    Viewers are read-only for shared state: each has its own panel and, with a timeline
    (:meth:`attach_timeline`), scrubs and plays its own; ``control=True`` lets every viewer
    drive the shared timeline, ``control_token`` the viewers that type that token.  At most
    ``max_clients`` viewers at once; one more is told so and its connection closed (code
    1013, "try again later").
    """

    def __init__(
        self,
        model: ViewModel,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        title: str = "tmkit view",
        fps: float = DEFAULT_FPS,
        max_clients: int = DEFAULT_MAX_CLIENTS,
        control: bool = False,
        control_token: str | None = None,
    ):
        import viser

        # a draw racing a viewer's disconnect queues to its closed connection: harmless, not for the user
        warnings.filterwarnings("ignore", message="Queued a .* on a closed connection", category=UserWarning)
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {fps}")
        if max_clients < 1:
            raise ValueError(f"max_clients must be at least 1, got {max_clients}")
        self.model = model
        self.fps = fps
        self.title = title
        self.max_clients = int(max_clients)
        self.control = bool(control)
        self.control_token = control_token or None
        self.poser = Poser(model.scene)
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its own banner; we print the URL
            self.server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
        self.server.gui.configure_theme(dark_mode=True, show_share_button=False, control_width="medium")
        self.server.scene.set_up_direction("+z")
        self.nodes = SceneNodes(model.scene, self.poser)
        self._build_scene()
        self._drawn = -1
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.frames_drawn = 0
        self.refused = 0
        self.extra_status: Callable[[], str] | None = None
        self.before_draw: Callable[[], object] | None = None
        self.player = None
        self.timeline = None
        self.duration = 0.0
        self.step = 0.01
        self._clients: dict[int, _ClientView] = {}
        self._closing = 0  # viewers gone whose state is being dropped
        self._clients_lock = threading.Lock()
        self._left = threading.Event()  # a viewer left since the last memory release
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self.draw(force=True)

    # ------------------------------------------------------------------ setup

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.port}/"

    @property
    def n_clients(self) -> int:
        with self._clients_lock:
            return len(self._clients) + self._closing

    def attach_timeline(self, player, step: float) -> None:
        """Give every viewer timeline controls over ``player``'s timeline (see the class docstring)."""
        self.player = player
        self.timeline = player.timeline
        self.duration = max(player.timeline.duration, step)
        self.step = step

    def _build_scene(self) -> None:
        sc = self.server.scene
        sc.add_grid("/grid", width=4.0, height=4.0, cell_size=0.1, section_size=1.0, position=(0.0, 0.0, 0.0005))
        self._shared = Bodies(self.nodes, sc)
        self.robot = self._shared.robot
        self.objects = self._shared.objects
        cam = default_camera(self.model.scene)
        self.server.initial_camera.fov = cam.fov
        self.server.initial_camera.look_at = tuple(cam.look_at)
        self.server.initial_camera.position = tuple(cam.position)
        sc.add_light_directional("/lights/key", color=(255, 255, 255), intensity=1.2, position=(2.0, -2.5, 3.0))

    # ------------------------------------------------------------------ viewers
    def _on_connect(self, client) -> None:
        with self._clients_lock:
            full = len(self._clients) >= self.max_clients
            if not full:
                self._clients[int(client.client_id)] = None  # type: ignore[assignment]  # reserved
        if full:
            self.refused += 1
            self._refuse(client)
            return
        try:
            cv = _ClientView(self, client, control=self.control)
        except Exception:  # gone while its panel was built
            with self._clients_lock:
                self._clients.pop(int(client.client_id), None)
            return
        with self._clients_lock:
            if int(client.client_id) in self._clients:
                self._clients[int(client.client_id)] = cv
                return
            self._closing += 1
        try:
            cv.close()  # disconnected meanwhile
        finally:
            with self._clients_lock:
                self._closing -= 1

    def _refuse(self, client) -> None:
        """Tell one viewer too many that the view is full, and close its connection."""
        import asyncio

        reason = f"this view has {self.max_clients} viewers, the most it serves; try again later"
        with contextlib.suppress(Exception):
            client.add_notification("tmkit view is full", reason, auto_close_seconds=None, with_close_button=False)
        ws = getattr(self.server, "_websock_server", None)
        conn = getattr(ws, "_live_connections", {}).get(client.client_id) if ws is not None else None
        loop = getattr(ws, "_background_event_loop", None) if ws is not None else None
        if conn is not None and loop is not None:
            asyncio.run_coroutine_threadsafe(conn.close(1013, reason[:120]), loop)

    def _on_disconnect(self, client) -> None:
        with self._clients_lock:
            cv = self._clients.pop(int(client.client_id), None)
            self._closing += 1  # a viewer counts until its state is dropped
        try:
            if cv is not None:
                cv.close()
        finally:
            with self._clients_lock:
                self._closing -= 1
        self._left.set()

    def _views(self) -> list[_ClientView]:
        with self._clients_lock:
            return [c for c in self._clients.values() if c is not None]

    # ------------------------------------------------------------------ drawing

    def draw(self, force: bool = False) -> bool:
        """Draw the model's latest snapshot on the shared nodes if it changed; True when something was sent."""
        snap = self.model.snapshot()
        if not force and snap.version == self._drawn:
            return False
        with self.server.atomic():
            self._shared.draw(self.poser, snap)
        self._drawn = snap.version
        self.frames_drawn += 1
        return True

    def draw_clients(self, dt: float = 0.0) -> None:
        """Each viewer's own part: its panel, caption, paths and (scrubbing on its own) its robot."""
        snap = self.model.snapshot()
        for cv in self._views():
            try:
                cv.step(dt, snap)
            except Exception:  # a viewer that went away meanwhile: its disconnect drops it
                continue

    def _draw_status(self, snap: Snapshot) -> None:
        for cv in self._views():
            with contextlib.suppress(Exception):
                cv.draw_status(snap)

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
        last = nxt
        last_status = 0.0
        last_release = 0.0
        while not self._stop.is_set():
            if self.before_draw is not None:
                self.before_draw()
            drawn = self.draw()
            now = time.monotonic()
            self.draw_clients(now - last)
            last = now
            if self._left.is_set() and now - last_release >= 1.0:  # at most once a second
                self._left.clear()
                last_release = now
                _release_memory()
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


def add_player_controls(viewer: Viewer, player, step: float) -> None:
    """Timeline scrubber, play/pause, speed and loop in every viewer's panel (see :class:`Viewer`)."""
    viewer.attach_timeline(player, step)
