"""The scene ``tmkit scene init`` writes, from URDFs of example-robot-data: the planning group,
end effector, gripper links and grasp frame it finds, and a scene that builds, whose ready
pose is collision-free and above the block."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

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
