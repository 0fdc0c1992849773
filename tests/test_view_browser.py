"""System test: the live browser view during a replay, loaded in real headless Chromium.

``tmkit view`` (live) and ``tmkit replay`` run as processes of their own over
DDS; Debian's ``chromium`` loads the page (software WebGL), and two screenshots
a second apart must show the robot (pixel statistics over the region where
the robot stands, from the page's camera) and show it moved.  Chromium is not
installed at run time: the setup provides it (``.ci/run`` installs Debian's
package); where it is absent the test says so and skips.
"""

from __future__ import annotations

import io
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from sysproc import start, stop_proc

from tmkit_executor.view.browser import Browser, find_chromium

pytestmark = pytest.mark.system

PLAN = Path(__file__).resolve().parents[1] / "tmkit_executor" / "test" / "data" / "sussman_planned.tmp"
W, H = 1000, 700
PORT = 8127
#: the page's control panel: the smallest box holding both its title and its last control
PANEL_JS = """(() => {
  let best = null;
  for (const d of document.querySelectorAll('div')) {
    const t = d.innerText || '';
    if (!t.includes('tmkit view') || !t.includes('Plan paths')) continue;
    const r = d.getBoundingClientRect();
    if (best === null || r.width * r.height < best[4]) best = [r.left, r.top, r.right, r.bottom, r.width * r.height];
  }
  return best && best.slice(0, 4);
})()"""


def _start_view(*args: str) -> tuple[subprocess.Popen, str]:
    p = start([sys.executable, "-m", "tmkit_cli", "view", *args])
    assert p.stdout is not None
    for line in p.stdout:
        if line.startswith("tmkit view: http"):
            return p, line.split()[2]
    err = stop_proc(p)
    pytest.fail(f"tmkit view did not print its URL; stderr:\n{err}")


def _robot_region(scene, q_rows: np.ndarray) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1) around every robot geometry over the given configurations."""
    from tmkit_executor.view.model import Poser
    from tmkit_executor.view.viewer import default_camera, project

    poser = Poser(scene)
    pts = np.array([p for q in q_rows for p, _ in poser.robot_poses(q)])
    px = project(pts, default_camera(scene), W, H)
    x0, y0 = np.floor(px.min(axis=0)) - 40
    x1, y1 = np.ceil(px.max(axis=0)) + 40
    return int(max(0, x0)), int(max(0, y0)), int(min(W, x1)), int(min(H, y1))


def _rgb(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _drawn(img: np.ndarray, region) -> tuple[bool, dict]:
    """Is the robot drawn in ``region``: far from the background, with its light-gray links, not flat."""
    x0, y0, x1, y1 = region
    r = img[y0:y1, x0:x1]
    background = np.median(img[:40, 350:650].reshape(-1, 3), axis=0)  # top middle: empty space
    stats = {
        "drawn": float((np.abs(r - background).max(axis=2) > 40).mean()),
        "light": float(((r.min(axis=2) > 170) & (np.ptp(r, axis=2) < 30)).mean()),
        "std": float(r.std()),
    }
    return stats["drawn"] > 0.25 and stats["light"] > 0.02 and stats["std"] > 20, stats


@pytest.mark.timeout(240)
def test_live_view_in_chromium_during_replay(tmp_path):
    exe = find_chromium()
    if exe is None:
        pytest.skip(
            "chromium is not installed here: the browser test needs Debian's `chromium` package "
            "(apt-get install chromium; .ci/run installs it) and installs nothing at run time"
        )
    from tmkit_executor.stream import build_schedule
    from tmkit_planner import planfile
    from tmkit_planner.scene import load_scene

    scene = load_scene("panda_blocks")
    schedule = build_schedule(scene, planfile.parse_file(PLAN), rate=250.0, speed_scale=0.3)
    region = _robot_region(scene, schedule.positions[:: max(1, len(schedule) // 50)])

    view, url = _start_view("--scene", "panda_blocks", "--port", str(PORT))
    replay = None
    interrupted = False
    try:
        assert re.match(r"http://127\.0\.0\.1:\d+/$", url), url
        with Browser(W, H, executable=exe, timeout=60) as b:
            b.navigate(url)
            b.wait_for("document.querySelector('canvas')", 60, "the page's WebGL canvas")
            b.wait_for("document.body.innerText.includes('/joint_states')", 60, "the view's status line")
            # the client fades the scene in once its meshes are loaded: wait until the robot is drawn
            deadline = time.monotonic() + 90
            while not _drawn(_rgb(b.screenshot()), region)[0]:
                assert time.monotonic() < deadline, f"the robot was never drawn: {_drawn(_rgb(b.screenshot()), region)}"
                time.sleep(0.2)
            replay = start(
                [
                    *(sys.executable, "-m", "tmkit_cli", "replay", PLAN, "--scene", "panda_blocks"),
                    *("--speed-scale", "0.3", "--wait-subscribers", "1", "--wait-timeout", "30"),
                ]
            )
            # the page shows states arriving and the first action's caption
            b.wait_for(r"/([1-9]\d*) received/.test(document.body.innerText)", 60, "joint states in the page")
            b.wait_for("document.body.innerText.includes('UNSTACK')", 60, "the action caption")
            panel = b.evaluate(PANEL_JS)
            first = b.screenshot(tmp_path / "view_1.png")
            time.sleep(1.0)  # the two pictures are a second apart by design
            second = b.screenshot(tmp_path / "view_2.png")
            still_running = replay.poll() is None
            if still_running:  # seen what it had to show: Ctrl-C ends the replay (exit 130)
                replay.send_signal(signal.SIGINT)
                interrupted = True
            outside = [
                u for u in b.requests if not u.startswith(("data:", "blob:", "http://127.0.0.1", "ws://127.0.0.1"))
            ]
        assert still_running, "the replay ended before the second screenshot"
        assert outside == [], f"the page fetched from outside: {outside}"

        x0, y0, x1, y1 = region
        a, c = _rgb(first), _rgb(second)
        assert a.shape == (H, W, 3)
        for img in (a, c):
            ok, stats = _drawn(img, region)
            assert ok, f"robot region {region} not drawn: {stats}"
        # the control panel's counters change every frame: leave it out of the comparison
        mask = np.ones((H, W), dtype=bool)
        if panel:
            px0, py0, px1, py1 = (int(round(v)) for v in panel)
            mask[max(0, py0) : py1, max(0, px0) : px1] = False
        ra, rc, rm = a[y0:y1, x0:x1], c[y0:y1, x0:x1], mask[y0:y1, x0:x1]
        # moved: a second later, part of the robot region changed
        changed = (np.abs(ra - rc).max(axis=2) > 40)[rm].mean()
        assert changed > 0.003, f"the robot did not move between the screenshots ({changed:.2%} of {region} changed)"
        # outside the robot region (the far corner) nothing moves
        corner = (np.abs(a[:40, 350:650] - c[:40, 350:650]).max(axis=2) > 40).mean()
        assert corner < changed
    finally:
        try:
            if replay is not None:
                replay.wait(timeout=120)
                out, err = replay.communicate()
                assert replay.returncode == (130 if interrupted else 0), f"replay failed:\n{out}\n{err}"
        finally:
            stop_proc(view)  # whatever failed above: no view process outlives the test
