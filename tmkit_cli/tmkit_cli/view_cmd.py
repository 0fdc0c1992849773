"""``tmkit view``: the 3D browser view (viser), live or offline.

* ``tmkit view [--scene S] [--namespace NS]`` follows the running system:
  ``joint_states``, ``tmkit/reparent``, ``tmkit/action``, ``tmkit/check`` and
  ``tmkit/plan`` under the namespace.
* ``tmkit view PLAN.tmp --scene S`` plays the plan as the executor would stream
  it; ``tmkit view BAG_DIR`` plays a recorded execution; both with a timeline
  scrubber, play/pause, speed and loop.

The page is served on 127.0.0.1 only unless ``--host`` says otherwise; the URL
is printed on the first line of output.  Ctrl-C (or SIGTERM) stops.

Viewers are read-only for shared state: each browser has its own panel and
scrubs or plays its own timeline.  ``--control`` lets every viewer drive the
shared timeline (what viewers that follow it see); ``--control-token TOKEN``
only those that type TOKEN into their panel.  At most ``--max-clients``
viewers at once; one more is told the view is full and disconnected.
"""

from __future__ import annotations

import os
import re
import signal
import sys
import threading
import time
from pathlib import Path

import click

from tmkit_cli.options import positive, rate_option, scene_option, speed_scale_option, start_option


def _fail(message: str, code: int = 2) -> None:
    click.echo(f"tmkit view: error: {message}", err=True)
    raise SystemExit(code)


def _wait_for_stop(duration: float | None) -> None:
    """Block until SIGINT or SIGTERM (or ``duration`` seconds); rclpy's own SIGINT handler is set aside."""
    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stop.wait(duration)
    except KeyboardInterrupt:
        pass
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@click.command("view")
@click.argument("source", required=False, type=click.Path(exists=True), metavar="[PLAN.tmp|BAG_DIR]")
@scene_option(
    "Bundled scene name, scene YAML, URDF or .robray file: the robot and objects to draw (a bag must "
    "match it); repeat to merge several in order, as tmkit check does",
    multiple=True,
)
@click.option(
    "--namespace",
    "-n",
    default="",
    metavar="NS",
    help="ROS namespace of the system to follow (live) or of the recorded topics (bag).",
)
@click.option(
    "--host",
    default="127.0.0.1",
    show_default=True,
    help="Interface to serve on; anything but loopback exposes the page to the network.",
)
@click.option(
    "--port",
    "-p",
    type=click.IntRange(0, 65535),
    default=8080,
    show_default=True,
    help="HTTP/WebSocket port (0: any free port; a taken port: the next free one).",
)
@click.option("--fps", type=float, default=30.0, show_default=True, callback=positive, help="Most redraws per second.")
@rate_option("Stream rate the plan is timed at (the executor's `rate`), Hz.")
@speed_scale_option(help="Velocity scale of untimed plan-file motions, in (0, 1] (as tmkit replay --speed-scale).")
@start_option(exists=True)
@click.option("--play/--no-play", default=True, show_default=True, help="Offline: start playing at once.")
@click.option("--loop/--no-loop", default=True, show_default=True, help="Offline: play in a loop.")
@click.option(
    "--at",
    "at_time",
    type=float,
    default=None,
    metavar="T",
    help="Offline: start at T seconds into the timeline, paused.",
)
@click.option(
    "--screenshot",
    "screenshot_path",
    type=click.Path(dir_okay=False),
    default=None,
    metavar="FILE.png",
    help="Offline: load the page in headless Chromium, save a screenshot once it is drawn, and exit.",
)
@click.option("--size", default="1280x800", show_default=True, metavar="WxH", help="Screenshot size.")
@click.option(
    "--control",
    is_flag=True,
    default=False,
    help="Offline: every viewer drives the shared timeline (default: each viewer scrubs its own).",
)
@click.option(
    "--control-token",
    default=None,
    metavar="TOKEN",
    envvar="TMKIT_VIEW_CONTROL_TOKEN",
    help="Offline: a viewer that types TOKEN into its panel drives the shared timeline "
    "(or set TMKIT_VIEW_CONTROL_TOKEN, which other users cannot read in the process list).",
)
@click.option(
    "--max-clients",
    type=click.IntRange(1, 1024),
    default=16,
    show_default=True,
    help="Most viewers at once; one more is told the view is full and disconnected.",
)
@click.option(
    "--duration",
    "-d",
    type=float,
    default=None,
    callback=positive,
    help="Stop after this many seconds (default: until Ctrl-C).",
)
def view(
    source: str | None,
    scene_name: tuple[str, ...],
    namespace: str,
    host: str,
    port: int,
    fps: float,
    rate: float,
    speed_scale: float,
    start_path: str | None,
    play: bool,
    loop: bool,
    at_time: float | None,
    screenshot_path: str | None,
    size: str,
    duration: float | None,
    control: bool,
    control_token: str | None,
    max_clients: int,
) -> None:
    """Serve a 3D view of the robot, the scene, the plan and the checks in the browser.

    Without SOURCE: follow the live system (joint_states, tmkit/reparent,
    tmkit/action, tmkit/check, tmkit/plan).  With a plan file or a bag
    directory: play it offline with a timeline.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from tmkit_cli.render_cmd import load_scenes
    from tmkit_planner.scene import ConfigurationError, SceneError
    from tmkit_planner.scene.robray import RobrayError

    try:
        scene = load_scenes(scene_name)
    except (SceneError, RobrayError, ConfigurationError, FileNotFoundError) as e:
        _fail(str(e))
    from tmkit_executor.view.model import ViewError, ViewModel
    from tmkit_executor.view.viewer import Viewer, add_player_controls

    model = ViewModel(scene)
    if source is None and (screenshot_path or at_time is not None):
        _fail("--screenshot and --at need a plan file or a bag (offline)")
    if source is None:
        _run_live(model, scene_name, namespace, host, port, fps, rate, duration, max_clients)
        return
    path = Path(source)
    try:
        if path.is_dir():
            from tmkit_executor.bag import BagError
            from tmkit_executor.view.timeline import timeline_from_bag
            from tmkit_planner import files

            try:
                files.check_bag(path)  # no FIFO or device in it: a reader would block or read forever
                tl = timeline_from_bag(scene, path, namespace=namespace)
            except ViewError:
                raise
            except (BagError, ValueError) as e:  # not a bag, or joint states that disagree with each other
                raise ViewError(f"{path}: {e}") from None
            import numpy as np

            step = float(max(1e-3, min(0.01, np.median(np.diff(tl.times))))) if len(tl) > 1 else 0.01
            what = f"bag {path} ({len(tl)} states, {tl.duration:.2f} s)"
        else:
            tl, step = _plan_timeline(scene, path, rate, speed_scale, start_path)
            what = f"plan {path} ({len(tl)} ticks at {rate:g} Hz, {tl.duration:.2f} s)"
    except ViewError as e:
        _fail(str(e), 1)
    from tmkit_executor.view.timeline import Player

    viewer = Viewer(
        model,
        host=host,
        port=port,
        title=f"tmkit view: {path.name}",
        fps=fps,
        max_clients=max_clients,
        control=control,
        control_token=control_token,
    )
    player = Player(tl, model)
    player.loop = loop
    add_player_controls(viewer, player, step)
    model.set_paths(tl.paths)
    viewer.start()
    click.echo(f"tmkit view: {viewer.url}  ({what}, scene {scene.name}; Ctrl-C stops)", nl=True)
    sys.stdout.flush()
    if at_time is not None:
        player.seek(at_time)
    elif play:
        player.play()
    if screenshot_path:
        try:
            _screenshot(viewer.url, screenshot_path, size)
        finally:
            player.close()
            viewer.stop()
        click.echo(f"tmkit view: wrote {screenshot_path}")
        return
    try:
        _wait_for_stop(duration)
    finally:
        player.close()
        viewer.stop()


_HIDE_NOTIFICATIONS = """document.querySelectorAll(
  'button[class*="Notification-close"], .mantine-Notification-closeButton'
).forEach(b => b.click()); true"""


def _screenshot(url: str, path: str, size: str) -> None:
    """Save a screenshot of the page once the scene is drawn and still (two equal frames in a row)."""
    from tmkit_executor.view.browser import Browser, BrowserError, find_chromium

    m = re.fullmatch(r"(\d+)x(\d+)", size)
    if not m:
        _fail(f"--size must be WIDTHxHEIGHT, got {size!r}")
    if find_chromium() is None:
        _fail("--screenshot needs chromium (Debian: apt-get install chromium)")
    w, h = int(m.group(1)), int(m.group(2))
    try:
        with Browser(w, h, timeout=60) as b:
            b.navigate(url)
            b.wait_for("document.querySelector('canvas')", 60, "the page's canvas")
            deadline = time.monotonic() + 90
            prev = None
            while True:
                b.evaluate(_HIDE_NOTIFICATIONS)
                time.sleep(0.5)
                png = b.screenshot()
                if png == prev:
                    break
                if time.monotonic() > deadline:
                    raise BrowserError("the page did not settle in 90 s")
                prev = png
            Path(path).write_bytes(png)
    except BrowserError as e:
        _fail(f"screenshot: {e}", 1)


def _plan_timeline(scene, path: Path, rate: float, speed: float, start_path: str | None):
    from tmkit_executor.stream import ScheduleError, build_schedule
    from tmkit_executor.view.model import ViewError
    from tmkit_executor.view.timeline import timeline_from_schedule
    from tmkit_planner import planfile

    try:
        plan = planfile.parse_file(path)
    except planfile.PlanFileError as e:  # type: ignore[attr-defined]
        raise ViewError(str(e)) from None
    start_q = None
    if start_path:
        from tmkit_cli.startconf import StartError, read_start_file

        try:
            start_q = scene.q_from_dict(read_start_file(start_path))
        except StartError as e:
            raise ViewError(str(e)) from None
        except ValueError as e:
            raise ViewError(f"{start_path}: {e}") from None
    try:
        schedule = build_schedule(scene, plan, rate=rate, start_q=start_q, speed_scale=speed)
    except ScheduleError as e:
        raise ViewError(f"{path}: {e}") from None
    return timeline_from_schedule(scene, schedule, source=str(path)), 1.0 / rate


def start_live_view(
    scene_name: str,
    namespace: str = "",
    port: int = 8080,
    host: str = "127.0.0.1",
    env: dict[str, str] | None = None,
    log=None,
):
    """Start ``tmkit view`` (live) in a process of its own; returns (Popen, URL).

    For other commands (``tmkit demo --view``).  Waits until the page is
    served; raises RuntimeError with the view's output when it does not start.
    """
    import subprocess

    cmd = [
        sys.executable,
        "-m",
        "tmkit_cli",
        "view",
        "--scene",
        scene_name,
        "--port",
        str(port),
        "--host",
        host,
    ]
    if namespace:
        cmd += ["--namespace", namespace]
    p = subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=log if log is not None else subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    assert p.stdout is not None
    seen = []
    for line in p.stdout:
        if line.startswith("tmkit view: http"):
            break
        seen.append(line)
    else:
        p.wait()
        raise RuntimeError(f"the view did not start (exit code {p.returncode}): {''.join(seen)}")
    url = line.split()[2]
    # keep draining stdout so that the view never blocks on a full pipe
    threading.Thread(target=lambda: [None for _ in p.stdout], daemon=True).start()  # type: ignore[union-attr]
    return p, url


def _run_live(
    model,
    scene_name: tuple[str, ...],
    namespace: str,
    host: str,
    port: int,
    fps: float,
    rate: float,
    duration: float | None,
    max_clients: int = 16,
) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from tmkit_executor.ros.live_view import ViewNode
    from tmkit_executor.view.viewer import Viewer
    from tmkit_ros.interfaces import JOINT_STATES_TOPIC, PLAN_TOPIC

    ns = namespace.strip()
    if ns and not ns.startswith("/"):
        ns = "/" + ns
    context = rclpy.Context()
    rclpy.init(args=["tmkit_view", "--ros-args", "--log-level", "warn"], context=context)
    try:
        try:
            node = ViewNode(model, rate=rate, context=context, namespace=ns or "/")
        except Exception as e:  # rclpy raises its own exception types for bad names
            if "namespace" in type(e).__name__.lower() or "namespace" in str(e).lower():
                _fail(f"--namespace {namespace!r}: {e}")
            raise
        viewer = Viewer(
            model,
            host=host,
            port=port,
            title=f"tmkit view: {model.scene.name} (live{', ' + ns if ns else ''})",
            fps=fps,
            max_clients=max_clients,
        )
        viewer.before_draw = node.pump
        viewer.extra_status = node.status_line
        ex = SingleThreadedExecutor(context=context)
        ex.add_node(node)
        spinner = threading.Thread(target=ex.spin, daemon=True)
        spinner.start()
        viewer.start()
        topic = node.resolve_topic_name(JOINT_STATES_TOPIC)
        click.echo(
            f"tmkit view: {viewer.url}  (live: {topic}, {node.resolve_topic_name(PLAN_TOPIC)}, ...; "
            f"scene {model.scene.name}; Ctrl-C stops)"
        )
        sys.stdout.flush()
        try:
            _wait_for_stop(duration)
        finally:
            viewer.stop()
            st = node.stats
            click.echo(
                f"tmkit view: {topic}: {st.received} received, {st.decoded} drawn in {viewer.frames_drawn} "
                f"frames; newest state age when drawn: mean {st.latency_mean_ms:.1f} ms, "
                f"max {st.latency_max_ms:.1f} ms",
                err=True,
            )
            ex.shutdown(timeout_sec=1.0)
            spinner.join(timeout=2.0)
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        time.sleep(0)
