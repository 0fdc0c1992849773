"""Many viewers of one view (real websocket clients): each scrubs its own timeline, control
is granted by flag or token, connections are bounded, and a viewer leaves nothing behind."""

from __future__ import annotations

import gc
import time
from pathlib import Path

import pytest

from tmkit_executor.bench.viewclient import ViewClient
from tmkit_executor.stream import build_schedule
from tmkit_executor.view.model import ViewModel
from tmkit_executor.view.timeline import Player, timeline_from_schedule
from tmkit_executor.view.viewer import Viewer, _ClientView, add_player_controls
from tmkit_planner import planfile
from tmkit_planner.scene import load_scene

PLAN = Path(__file__).resolve().parent / "data" / "sussman_planned.tmp"
SLIDER = "Time (s)"


@pytest.fixture(scope="module")
def timeline():
    scene = load_scene("panda_blocks")
    return scene, timeline_from_schedule(scene, build_schedule(scene, planfile.parse_file(PLAN), rate=100.0))


@pytest.fixture
def view(timeline):
    made = []

    def make(**kw) -> tuple[Viewer, Player]:
        scene, tl = timeline
        model = ViewModel(scene)
        v = Viewer(model, port=0, **kw)
        player = Player(tl, model)  # paused: the shared time moves only when someone moves it
        add_player_controls(v, player, 0.01)
        model.set_paths(tl.paths)
        v.start()
        made.append((v, player))
        return v, player

    yield make
    for v, p in made:
        p.close()
        v.stop()


def _panel(c: ViewClient) -> ViewClient:
    c.wait_for(lambda x: x.element(SLIDER) is not None, 60, "the viewer's timeline")
    return c


@pytest.mark.slow
def test_one_viewers_slider_does_not_move_anothers(view):
    v, player = view()
    with _panel(ViewClient(v.url)) as a, _panel(ViewClient(v.url)) as b:
        a.set(SLIDER, 3.0)
        v.draw_clients()  # whatever the draw loop does next, it must not move b or the shared time
        a.wait_for(lambda x: (x.element("Follow the shared timeline") or {}).get("visible"), 30, "a's own timeline")
        assert player.time == 0.0 and not player.playing
        assert b.value(SLIDER) == 0.0 and not (b.element("Follow the shared timeline") or {}).get("visible")
        # b plays on its own: a's and the shared time stay
        b.click("Play / pause")
        b.wait_for(lambda x: (x.value(SLIDER) or 0) > 0.2, 30, "b's own timeline to play")
        assert player.time == 0.0 and a.value(SLIDER) == 3.0
        # a goes back to the shared timeline
        a.click("Follow the shared timeline")
        a.wait_for(lambda x: x.value(SLIDER) == 0.0, 30, "a following the shared time again")


@pytest.mark.slow
def test_control_flag_lets_a_viewer_drive_everyones(view):
    v, player = view(control=True)
    with _panel(ViewClient(v.url)) as a, _panel(ViewClient(v.url)) as b:
        a.set(SLIDER, 4.0)
        b.wait_for(lambda x: x.value(SLIDER) == 4.0, 30, "b to follow a's change")
        assert player.time == 4.0


@pytest.mark.slow
def test_control_token_grants_control_to_who_types_it(view):
    v, player = view(control_token="s3cret")
    with _panel(ViewClient(v.url)) as a, _panel(ViewClient(v.url)) as b:
        a.set("Control token", "wrong")
        a.set(SLIDER, 2.0)  # not in control: its own timeline
        a.wait_for(lambda x: (x.element("Follow the shared timeline") or {}).get("visible"), 30, "a's own timeline")
        assert player.time == 0.0
        a.set("Control token", "s3cret")
        a.wait_for(lambda x: any("You drive" in m for m in x.markdown()), 30, "a in control")
        a.set(SLIDER, 5.0)
        b.wait_for(lambda x: x.value(SLIDER) == 5.0, 30, "b to follow the controller")
        assert player.time == 5.0


@pytest.mark.slow
def test_connections_are_bounded_and_one_more_is_refused_politely(view):
    v, _ = view(max_clients=2)
    a, b = _panel(ViewClient(v.url)), _panel(ViewClient(v.url))
    extra = ViewClient(v.url)
    assert extra.wait_closed(30) == 1013  # "try again later"
    assert "the most it serves" in extra.closed_reason
    extra.close()
    assert v.refused == 1
    a.close()
    # a place is free again
    with _panel(ViewClient(v.url)):
        assert v.n_clients == 2
    b.close()


@pytest.mark.slow
def test_a_viewer_leaves_nothing_behind(view):
    v, _ = view(max_clients=4)
    gc.collect()
    models_before = sum(isinstance(o, ViewModel) for o in gc.get_objects())
    for k in range(25):
        with _panel(ViewClient(v.url)) as c:
            c.set(SLIDER, float(k % 7 + 1))  # its own timeline: its own model and robot nodes
            c.wait_for(lambda x: (x.element("Follow the shared timeline") or {}).get("visible"), 30, "own timeline")
    # every disconnect has been handled: no viewer left, and none of their state is alive
    deadline = time.monotonic() + 30
    while v.n_clients and time.monotonic() < deadline:
        time.sleep(0.02)  # the server handles the last close on its own thread
    assert v.n_clients == 0
    gc.collect()
    assert not [o for o in gc.get_objects() if isinstance(o, _ClientView)]
    assert sum(isinstance(o, ViewModel) for o in gc.get_objects()) == models_before
