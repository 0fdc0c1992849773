"""``tmkit render``, ``plot`` and ``view`` take several ``--scene`` arguments and merge them
in order, as ``tmkit check`` does (a URDF robot, then TMKit's robray files)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from tmkit_cli import main
from tmkit_cli.render_cmd import load_scenes

DATA = Path(__file__).resolve().parent / "data" / "tmsmt"
SCENES = ("package://baxter_description/urdf/baxter.urdf", str(DATA / "start.robray"), str(DATA / "hands.robray"))


@pytest.fixture(scope="module")
def turn_plan(tmp_path_factory) -> Path:
    """A plan of one action that turns Baxter's right shoulder by 0.2 rad from the scene's start."""
    scene = load_scenes(SCENES)
    q = dict(zip(scene.joint_names, scene.start_q.tolist(), strict=True))
    path = tmp_path_factory.mktemp("plans") / "turn.tmp"
    s0, s1 = q["right_s0"], q["right_s1"]
    path.write_text(f"a TURN\nm right_s0 right_s1\np {s0!r} {s1!r}\np {s0 + 0.2!r} {s1!r}\n")
    return path


def _scene_args(scenes=SCENES) -> list[str]:
    return [a for s in scenes for a in ("--scene", s)]


def test_several_scenes_are_merged_in_order():
    scene = load_scenes(SCENES)
    assert "right_s0" in scene.joint_names
    assert {"cube_a", "cube_b", "cube_c"} <= set(scene.frames)


def test_render_and_plot_draw_over_merged_scenes(turn_plan, tmp_path):
    r = CliRunner().invoke(
        main, ["render", str(turn_plan), *_scene_args(), "-o", str(tmp_path / "s.png"), "--dpi", "30"]
    )
    assert r.exit_code == 0, r.output
    assert "2 panels" in r.output and (tmp_path / "s.png").stat().st_size > 1000
    r = CliRunner().invoke(main, ["plot", str(turn_plan), *_scene_args(), "-o", str(tmp_path / "j.png"), "--dpi", "30"])
    assert r.exit_code == 0, r.output
    assert "2 joints" in r.output


def test_the_robray_files_alone_have_no_robot(turn_plan, tmp_path):
    # what keeping only the last --scene used to draw: an error naming the file, exit 2
    r = CliRunner().invoke(main, ["render", str(turn_plan), *_scene_args(SCENES[1:]), "-o", str(tmp_path / "s.png")])
    assert r.exit_code == 2 and "robot" in r.output


def test_view_serves_merged_scenes(turn_plan):
    r = CliRunner().invoke(main, ["view", str(turn_plan), *_scene_args(), "--port", "0", "--duration", "0.2"])
    assert r.exit_code == 0, r.output
    (line,) = [ln for ln in r.output.splitlines() if ln.startswith("tmkit view: http://127.0.0.1:")]
    assert "plan " in line and "scene " in line
