"""Pictures frame the robot and the objects that move, not the walls around them.

TMKit's Baxter lab scene closes the workspace with a 5 m backdrop and a shelf; a
storyboard framed on everything showed those two boxes and hid the robot.  Here the
Baxter bench scene gets two such walls (``data/walls.robray``): the view, and every
panel of the storyboard, must be exactly those of the scene without them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tmkit_executor import render as rnd
from tmkit_executor.render.camera import auto_view
from tmkit_executor.render.meshes import SceneDrawing
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.scene import load_scene_args

HERE = Path(__file__).resolve().parent
TMSMT = HERE.parents[1] / "tmkit_cli" / "test" / "data" / "tmsmt"
BAXTER = "package://baxter_description/urdf/baxter.urdf"
ARM = ("right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2")


def _scene(with_walls: bool):
    files = [BAXTER, str(TMSMT / "start.robray"), str(TMSMT / "hands.robray")]
    return load_scene_args(files + ([str(HERE / "data" / "walls.robray")] if with_walls else []))


@pytest.fixture(scope="module")
def scenes():
    return _scene(False), _scene(True)


def _plan(scene) -> Plan:
    q0 = scene.start_q[[scene.joint_names.index(j) for j in ARM]]
    q1 = q0 + np.array([0.3, 0.2, 0.0, -0.2, 0.0, 0.2, 0.0])
    return Plan(
        [
            Action("LIFT cube_c"),
            MotionPlan(ARM, np.array([q0, q1])),
            Reparent("cube_c", "right_gripper"),
            MotionPlan(ARM, np.array([q1, q0])),
        ]
    )


def test_walls_neither_widen_nor_hide(scenes):
    plain, walled = scenes
    views = []
    for sc in (plain, walled):
        d = SceneDrawing(sc)
        views.append((d, auto_view(d, [(sc.start_q, sc.initial_state)])))
    (_dp, vp), (dw, vw) = views
    assert sorted(dw.parts[i].frame for i in vw.walls) == ["back_wall", "side_wall"]
    assert vp.walls == ()  # the bench and the cubes are framed, never walls
    np.testing.assert_allclose(vw.lo, vp.lo)
    np.testing.assert_allclose(vw.hi, vp.hi)
    assert (vp.hi - vp.lo).max() < 2.5  # the robot and its bench, not a 5 m wall


@pytest.mark.slow
def test_storyboard_panels_are_the_same_with_walls_around(scenes, tmp_path):
    outs = []
    for k, sc in enumerate(scenes):
        out = tmp_path / f"sb{k}.png"
        lay = rnd.render_storyboard(sc, _plan(sc), out, title="framing", dpi=50)
        outs.append((lay, np.asarray(Image.open(out).convert("RGB"))))
    (lp, ip), (lw, iw) = outs
    assert lw.walls == ("back_wall", "side_wall") and lp.walls == ()
    assert ip.shape == iw.shape and len(lp.panels) == len(lw.panels) >= 2
    for pp, pw in zip(lp.panels, lw.panels, strict=True):
        assert pp.box == pw.box
        x0, y0, x1, y1 = pp.box
        # pixel for pixel the picture of the scene without walls: the robot is there, unhidden
        np.testing.assert_array_equal(iw[y0:y1, x0:x1], ip[y0:y1, x0:x1])
    robot = np.all(np.abs(ip.astype(int) - [189, 191, 199]) < 40, axis=2)  # the robot's grey, lit
    assert robot.mean() > 0.01
