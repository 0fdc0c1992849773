"""The scene ``tmkit scene init`` writes, from URDFs of example-robot-data: the planning group,
end effector, gripper links and grasp frame it finds, and a scene that builds, whose ready
pose is collision-free and above the block."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yaml

from tmkit_planner.checker import Checker
from tmkit_planner.scene import SceneError, SceneModel, parse_scene_text
from tmkit_planner.sceneinit import init_scene


def _scene(res) -> SceneModel:
    return SceneModel.from_spec(parse_scene_text(res.text, filename="<init>"))


def test_panda_tip_before_the_fingers_tcp_as_end_effector_and_a_grasp_frame_at_the_fingertips():
    res = init_scene("package://panda_description/urdf/panda.urdf")
    assert res.group == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert (res.tip, res.end_effector) == ("panda_link7", "panda_hand_tcp")
    assert set(res.gripper_links) >= {"panda_hand", "panda_leftfinger", "panda_rightfinger"}
    s = _scene(res)
    d = s.model.createData()
    pin.framesForwardKinematics(s.model, d, s.start_q)
    g = d.oMf[s.robot_frame_id("end_effector_grasp")]
    tcp = d.oMf[s.robot_frame_id("panda_hand_tcp")]
    # the approach is the tcp's +z, the closing axis its y; the origin near the fingertips
    assert np.allclose(g.rotation[:, 2], tcp.rotation[:, 2], atol=1e-9)
    assert abs(g.rotation[:, 1] @ tcp.rotation[:, 1]) > 1 - 1e-9
    assert float(np.linalg.norm(tcp.actInv(g).translation)) < 0.03
    # ready: collision-free, pointing down, above the block, the fingers open
    assert Checker(s).check(s.start_q).ok
    assert s.q_to_dict(s.start_q)["panda_finger_joint1"] == 0.04
    assert g.rotation[2, 2] < -0.99
    block = Checker(s).frame_pose("block_a", s.start_q)
    assert g.translation[2] > block.translation[2] + 0.1
    assert np.linalg.norm(g.translation[:2] - block.translation[:2]) < 1e-3


def test_kinova_continuous_joints_and_a_sideways_hand_frame():
    res = init_scene("package://kinova_description/robots/kinova.urdf")
    assert res.group == tuple(f"j2s6s200_joint_{i}" for i in range(1, 7))
    assert res.end_effector == "j2s6s200_end_effector"
    s = _scene(res)
    assert s.continuous.tolist() == [True, False, False, True, False, True]
    d = s.model.createData()
    pin.framesForwardKinematics(s.model, d, s.start_q)
    g = d.oMf[s.robot_frame_id("end_effector_grasp")]
    ee = d.oMf[s.robot_frame_id("j2s6s200_end_effector")]
    assert np.allclose(g.rotation[:, 2], ee.rotation[:, 0], atol=1e-9)  # the hand points along its +x
    assert Checker(s).check(s.start_q).ok


def test_tip_and_grasp_offset_override_and_errors_name_the_problem(tmp_path):
    res = init_scene("package://ur_description/urdf/ur5_robot.urdf", tip="ee_link", grasp_offset=(0.0, 0.0, 0.02))
    assert res.group[-1] == "wrist_3_joint" and len(res.group) == 6
    assert res.gripper_links == ("ee_link",)
    assert "translation: [0.0, 0.0, 0.02]" in res.text
    assert Checker(_scene(res)).check(_scene(res).start_q).ok
    with pytest.raises(SceneError, match=r"--tip: no link 'link9' in the URDF; its links: world, link_base, link1, "):
        init_scene("package://xarm_description/urdf/xarm7.urdf", tip="link9")
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="a">\n<link name="x"/>\n<joint name="j" type="revolute"><parent link="x"/>\n</robot>')
    with pytest.raises(SceneError, match=rf"{bad}:4:\d+: not a readable URDF"):
        init_scene(str(bad))
    two = tmp_path / "two.urdf"
    two.write_text('<robot name="a"><link name="x"/><link name="y"/></robot>')
    with pytest.raises(SceneError, match="one root link, this one has 2: x, y"):
        init_scene(str(two))


def test_tiago_the_arm_not_a_finger_of_its_hand_beside_a_mobile_base_with_continuous_wheels():
    res = init_scene("package://tiago_description/robots/tiago.urdf")
    # the five-finger hand's branches are short: the tip is the wrist, not a fingertip
    assert res.tip == "arm_7_link"
    assert res.group == ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)))
    assert res.end_effector == "hand_grasping_frame"
    s = _scene(res)
    assert [n for n, c in zip(s.joint_names, s.continuous, strict=True) if c] == [
        "wheel_left_joint",
        "wheel_right_joint",
    ]
    assert Checker(s).check(s.start_q).ok  # the table stands clear of the base


def _ready_above_block(s: SceneModel) -> None:
    """The ready pose: collision-free, the grasp frame pointing down above block_a."""
    assert Checker(s).check(s.start_q).ok
    d = s.model.createData()
    pin.framesForwardKinematics(s.model, d, s.start_q)
    g = d.oMf[s.robot_frame_id("end_effector_grasp")]
    assert g.rotation[2, 2] < -0.99
    block = Checker(s).frame_pose("block_a", s.start_q)
    assert g.translation[2] > block.translation[2] + 0.03
    assert np.linalg.norm(g.translation[:2] - block.translation[:2]) < 1e-3


def test_z1_the_jaw_is_not_in_the_arm_and_a_tip_named_like_its_joint_is_the_link():
    res = init_scene("package://z1_description/urdf/z1.urdf")
    assert res.group == tuple(f"joint{i}" for i in range(1, 7)) and not res.gaps  # jointGripper is the jaw
    assert "gripperMover" in res.gripper_links
    _ready_above_block(_scene(res))
    # gripperStator is both a fixed joint and a link: the link is meant
    res = init_scene("package://z1_description/urdf/z1.urdf", tip="gripperStator")
    assert res.end_effector == "gripperStator" and not res.gaps
    assert Checker(_scene(res)).check(_scene(res).start_q).ok


def test_talos_arm_reaches_down_to_its_side_and_a_hand_shut_on_itself_is_opened(tmp_path):
    # the arm hangs from the shoulder and reaches down beside the body, not in front at table height
    res = init_scene("package://talos_data/robots/talos_left_arm.urdf")
    assert not res.gaps, res.gaps
    assert "srdf: example-robot-data:talos_data/srdf/talos.srdf" in res.text  # the whole robot's SRDF
    _ready_above_block(_scene(res))
    # without the SRDF, the gripper at 0 is shut on itself: its joint goes to an end of its range
    from tmkit_planner.scene.paths import resolve_urdf

    bare = tmp_path / "robots" / "talos_arm.urdf"
    bare.parent.mkdir()
    bare.write_text(resolve_urdf("package://talos_data/robots/talos_left_arm.urdf").read_text())
    res = init_scene(str(bare))
    assert not res.gaps and "srdf" not in yaml.safe_load(res.text)["robot"], res.gaps
    s = _scene(res)
    _ready_above_block(s)
    assert s.q_to_dict(s.start_q)["gripper_left_joint"] == -1.0471975512


def test_a_step_that_finds_nothing_leaves_a_draft_marked_at_the_gap(tmp_path):
    # both joints of this URDF have no range: no ready pose can be searched
    res = init_scene("package://double_pendulum_description/urdf/double_pendulum.urdf")
    assert len(res.gaps) == 1 and res.gaps[0].startswith("robot.configurations: the URDF gives joint1, joint2 no range")
    doc = yaml.safe_load(res.text)  # still a scene file, with what the other steps found
    assert doc["robot"]["group"] == ["joint1", "joint2"] and doc["robot"]["configurations"]["ready"]
    lines = res.text.splitlines()
    at = lines.index("  configurations:")
    assert lines[at - 2].startswith("  # FILL IN: the URDF gives joint1, joint2 no range"), lines[at - 3 : at]
    assert "# A DRAFT: 1 thing to fill in" in res.text
    # no moving joint at all: the group is the gap
    still = tmp_path / "still.urdf"
    still.write_text(
        '<robot name="still"><link name="a"/><link name="b"/>'
        '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>'
    )
    res = init_scene(str(still))
    assert [g.split(":")[0] for g in res.gaps] == ["robot.group"]
    assert "no moving joint between the root 'a' and 'b'" in res.gaps[0]
    assert yaml.safe_load(res.text)["robot"]["group"] == []
    # a mesh that cannot be found: Pinocchio's refusal is the gap, not an exception
    missing = tmp_path / "missing_mesh.urdf"
    missing.write_text(
        '<robot name="m"><link name="a"/><link name="b"><collision><geometry>'
        '<mesh filename="package://nowhere/none.stl"/></geometry></collision></link>'
        '<joint name="j" type="revolute"><parent link="a"/><child link="b"/>'
        '<limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>'
    )
    res = init_scene(str(missing))
    assert res.gaps and res.gaps[0].startswith("robot.urdf: Pinocchio cannot load the URDF")
    assert yaml.safe_load(res.text)["robot"]["group"] == ["j"]
