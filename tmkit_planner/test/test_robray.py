"""robray scene files: the parser, located errors, merging with URDF/YAML scenes, partial goal scenes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tmkit_planner.checker import Checker
from tmkit_planner.scene import (
    SceneError,
    load_goal_scene,
    load_scene,
    load_scene_args,
    parse_scene_args,
    robot_from_urdf,
    robray,
)
from tmkit_planner.scene.robray import RobrayError

DATA = Path(__file__).parent / "data" / "robray"
BAXTER = "package://baxter_description/urdf/baxter.urdf"


def _quat_of_rpy(r, p, y):
    q = pin.Quaternion(pin.rpy.rpyToMatrix(r, p, y))
    return (q.x, q.y, q.z, q.w)


def test_parse_units_classes_and_frames():
    s = robray.parse_file(DATA / "stack.robray")
    assert [Path(f).name for f in s.files] == ["stack.robray", "units.robray"]
    assert list(s.frames) == ["slab_top", "base", "cube_1", "cube_2", "pole", "ball"]
    base = s.frames["base"]
    assert base.parent is None
    assert base.translation == pytest.approx((0.5, -0.02, 0.1))
    assert base.quaternion == pytest.approx(_quat_of_rpy(0, 0, -math.pi / 4))
    slab = s.frames["slab_top"]
    assert slab.parent == "base"  # nested frame
    (g,) = slab.geometry
    assert (g.shape, g.dimension) == ("box", pytest.approx((0.4, 0.3, 0.02)))
    assert g.color == pytest.approx((1.0, 128 / 255, 0.0))
    assert slab.types == {"slab", "surface"}
    c1 = s.frames["cube_1"]
    assert c1.parent == "slab_top"
    assert c1.translation == pytest.approx((0, 0, 0.035))
    assert c1.quaternion == pytest.approx((0, 0, 1, 0))  # x y z w as written
    (g1,) = c1.geometry
    assert g1.color == (1.0, 0.0, 0.0) and g1.alpha == 0.5  # the later isa (red) wins
    assert g1.dimension == pytest.approx((0.05, 0.05, 0.05))
    assert c1.types == {"cube", "red", "moveable", "stackable"}
    (g2,) = s.frames["cube_2"].geometry
    assert g2.color == (0.0, 0.0, 1.0) and g2.alpha == 1.0  # cube wins over red; own alpha over both
    pole = s.frames["pole"]
    assert pole.quaternion == pytest.approx(_quat_of_rpy(math.pi / 2, 0, 0))
    assert (pole.geometry[0].shape, pole.geometry[0].radius, pole.geometry[0].height) == (
        "cylinder",
        0.01,
        pytest.approx(0.08),
    )
    ball = s.frames["ball"]
    assert ball.translation[0] == pytest.approx(0.0254) and ball.geometry[0].radius == pytest.approx(0.003)


def test_rpy_matches_pinocchio_convention():
    s = robray.parse_string("frame f { rpy [0.3, -0.7, 1.9]; }")
    assert s.frames["f"].quaternion == pytest.approx(_quat_of_rpy(0.3, -0.7, 1.9))


def test_arithmetic_precedence_and_unary_minus():
    s = robray.parse_string("def a 2; def b -a*3 + 10/4 - (1 - 2)^2; frame f { translation [b, -(a + 1)/2, 2^3^0]; }")
    assert s.frames["f"].translation == pytest.approx((-6 + 2.5 - 1, -1.5, 2.0))


@pytest.mark.parametrize(
    "text, where, needle",
    [
        ("frame f {\n  translation [0, 0, hight];\n}", "2:22", "undefined name 'hight'"),
        ("frame f {\n  geometry { isa nothing; shape box; dimension [1,1,1]; }\n}", "2:18", "unknown class 'nothing'"),
        ("def a 1\nframe f { }", "2:1", "expected ';' after the definition"),
        ("frame f { colour [1,0,0]; }", "1:11", "unknown attribute 'colour'"),
        ("/* never closed\nframe f {}", "1:1", "block comment"),
        ("frame f { geometry { shape box; } }", "1:11", "a box needs 'dimension"),
        ("frame f { geometry { shape cone; dimension [1,1,1]; } }", "1:22", "shape 'cone' is not supported"),
        ("frame f { quaternion [0, 0, 1]; }", "1:11", "quaternion needs an array of 4 numbers"),
        ("frame f { quaternion [0, 0, 2, 0]; }", "1:11", "unit norm"),
        ("frame f { }\nframe f { }", "2:7", "defined twice"),
        ('include "nowhere.robray"', "1:9", "included file not found"),
        ("frame f { type revolute; }", "1:11", "joint frames"),
        (
            "frame f { geometry { shape box; dimension [1,1,1]; color [2, 0, 0]; } }",
            "1:52",
            "color needs [r, g, b] in 0..1",
        ),
        ("def x 1/0;", "1:8", "division by zero"),
    ],
)
def test_errors_are_located(tmp_path, text, where, needle):
    p = tmp_path / "bad.robray"
    p.write_text(text)
    with pytest.raises(RobrayError) as ei:
        robray.parse_file(p)
    msg = str(ei.value)
    assert msg.startswith(f"{p}:{where}: "), msg
    assert needle in msg


def test_include_cycle_is_an_error(tmp_path):
    (tmp_path / "a.robray").write_text('include "b.robray"\n')
    (tmp_path / "b.robray").write_text('\n include "a.robray"\n')
    with pytest.raises(RobrayError, match=r"b\.robray:2:10: include cycle"):
        robray.parse_file(tmp_path / "a.robray")


# --------------------------------------------------------------------------- merged scenes


def _obstacle_file(tmp_path: Path) -> Path:
    p = tmp_path / "extra.robray"
    p.write_text(
        "def cm 1e-2;\n"
        "frame post { parent table; translation [0.1, 0.3, 10*cm + 5*cm]; rpy [0, 0, pi/2];\n"
        "  geometry { shape box; dimension [4*cm, 4*cm, 10*cm]; color [0, 1, 0]; alpha 0.25; } }\n"
        'allow_collision "panda_link0-collision" "floor";\n'
        'allow_collision "panda_joint1" "post";\n'
    )
    return p


def test_yaml_scene_plus_robray_merged_in_order(tmp_path):
    sc = load_scene_args(["panda_blocks", str(_obstacle_file(tmp_path))])
    assert list(sc.frames)[-1] == "post"
    post = sc.frames["post"]
    assert post.parent == "table"
    assert post.pose[:3] == pytest.approx((0.1, 0.3, 0.15))
    assert post.geometry.kind == "box" and post.geometry.color == pytest.approx((0, 1, 0, 0.25))
    # amino names mapped: LINK-collision -> LINK, a joint -> its child link
    assert frozenset(("panda_link0", "floor")) in sc.allowed_collisions
    assert frozenset(("panda_link1", "post")) in sc.allowed_collisions
    # the post stands on the table: a collision with the table itself is a fixed contact, not checked
    chk = Checker(sc)
    assert chk.check(sc.start_q, sc.initial_state).ok


def test_comma_separated_scene_argument(tmp_path):
    sc = load_scene(f"panda_blocks,{_obstacle_file(tmp_path)}")
    assert "post" in sc.frames and "block_c" in sc.frames


def test_unknown_allow_collision_name_is_located(tmp_path):
    p = tmp_path / "ac.robray"
    p.write_text('\nallow_collision "panda_link0" "pandalink9-collision";\n')
    with pytest.raises(RobrayError, match=r"ac\.robray:2:17: allow_collision: 'pandalink9-collision' is no link"):
        parse_scene_args(["panda_blocks", str(p)])


def test_robray_without_robot_says_what_to_add():
    with pytest.raises(SceneError, match=r"no robot: a \.robray scene names none"):
        parse_scene_args([str(DATA / "stack.robray")])


def test_cylinder_stands_on_its_frame_origin():
    sc = load_scene_args(["panda_blocks", str(DATA / "stack.robray")])
    aux = sc.frames["pole-cylinder"]
    assert aux.parent == "pole" and aux.pose[2] == pytest.approx(0.04)
    assert aux.geometry.kind == "cylinder" and aux.geometry.length == pytest.approx(0.08)


def test_partial_goal_scene_constrains_only_named_frames(tmp_path):
    from tmkit_planner.semantics import World
    from tmkit_planner.semantics.blocks import BlocksSemantics

    goal = tmp_path / "goal.robray"
    goal.write_text(
        "class blk { shape box; dimension [.05, .05, .05]; isa moveable; isa stackable; }\n"
        "frame block_a { parent block_b; translation [0, 0, .05]; geometry { isa blk; } }\n"
        "frame block_b { parent block_c; translation [0, 0, .05]; geometry { isa blk; } }\n"
    )
    start = load_scene("panda_blocks")
    # block_c (not named) stood on block_a: it stays where it starts, now under world
    g = load_goal_scene(["panda_blocks"], [str(goal)])
    assert g.goal_frames == {"block_a", "block_b"}
    assert g.initial_state.parent("block_c") == "world"
    sem = BlocksSemantics(start)
    w = World(start, Checker(start), start.start_q, start.initial_state)
    assert sem.goal_from_scene(w, g) == "(and (on block_a block_b) (on block_b block_c))"
    only_b = tmp_path / "b.robray"
    only_b.write_text(
        "frame block_b { parent block_c; translation [0, 0, .05]; "
        "geometry { shape box; dimension [.05,.05,.05]; isa moveable; } }\n"
    )
    g2 = load_goal_scene(["panda_blocks"], [str(only_b)])
    assert sem.goal_from_scene(w, g2) == "(and (on block_b block_c))"


# --------------------------------------------------------------------------- bare URDF robots


def test_robot_from_urdf_follows_the_grasp_frames_chain():
    warnings: list[str] = []
    rs = robot_from_urdf(
        BAXTER, grasp_link="right_endpoint", start={"left_s0": 2.04204, "right_s1": -0.5}, warn=warnings.append
    )
    assert rs.group == ("right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2")
    assert rs.end_effector == "right_gripper"  # the joint right_endpoint's child link
    assert "right_hand_link" in rs.gripper_links and "r_gripper_l_finger" not in rs.gripper_links
    start = rs.configurations["start"]
    assert start["left_s0"] == pytest.approx(1.70167993878) and start["right_s1"] == -0.5
    assert len(warnings) == 1 and "left_s0 2.04204 -> 1.70168" in warnings[0]


def test_start_outside_limits_in_the_group_is_an_error():
    with pytest.raises(SceneError, match=r"start value 2\.5 of joint 'right_s0' is outside its URDF limits"):
        robot_from_urdf(BAXTER, grasp_link="right_endpoint", start={"right_s0": 2.5})


def test_unknown_package_uri_names_the_search_path():
    with pytest.raises(SceneError, match="URDF file not found"):
        robot_from_urdf("package://no_such_description/urdf/x.urdf")


def test_baxter_urdf_with_robray_scene_builds_and_is_valid(tmp_path):
    p = tmp_path / "s.robray"
    p.write_text(
        "frame end_effector_grasp { parent left_endpoint; quaternion [0, 1, 0, 0]; translation [0, 0, .075]; }\n"
        "frame shelf { translation [.8, 0, .2]; geometry { shape box; dimension [.3, .3, .02]; isa surface; } }\n"
        'allow_collision "pedestal_fixed" "torso_t0";\n'
    )
    sc = load_scene_args([BAXTER, str(p)])
    assert sc.group[0] == "left_s0" and sc.end_effector == "left_gripper"
    assert sc.frames["end_effector_grasp"].parent == "left_gripper"
    assert frozenset(("pedestal", "torso")) in sc.allowed_collisions
    assert Checker(sc).check(sc.start_q, sc.initial_state).ok
    assert np.all(sc.start_q >= sc.lower) and np.all(sc.start_q <= sc.upper)


def test_package_uri_through_the_ament_index(tmp_path, monkeypatch):
    share = tmp_path / "prefix" / "share" / "tiny_description" / "urdf"
    share.mkdir(parents=True)
    (share / "tiny.urdf").write_text(
        '<robot name="tiny"><link name="base"/><link name="arm">'
        '<collision><geometry><box size="0.02 0.02 0.3"/></geometry><origin xyz="0 0 0.15"/></collision></link>'
        '<link name="tip"/>'
        '<joint name="yaw" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
        '<joint name="tip_fixed" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0 0 0.3"/></joint>'
        "</robot>"
    )
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "prefix"))
    warnings: list[str] = []
    rs = robot_from_urdf("package://tiny_description/urdf/tiny.urdf", start={"yaw": 0.5}, warn=warnings.append)
    assert rs.urdf == str(share / "tiny.urdf")
    assert rs.group == ("yaw",) and rs.end_effector == "tip"  # the deepest link without a grasp frame
    assert rs.configurations["start"] == {"yaw": 0.5} and warnings == []
    sc = load_scene_args(["package://tiny_description/urdf/tiny.urdf"])
    assert sc.joint_names == ("yaw",) and Checker(sc).check(sc.start_q, sc.initial_state).ok
