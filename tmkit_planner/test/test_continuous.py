"""Continuous joints (Pinocchio's nq != nv): one unbounded angle per joint everywhere, (cos, sin)
only at Pinocchio's boundary.  Real Pinocchio, coal, OMPL, on the Kinova Jaco 2 of
example-robot-data (three continuous joints)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.checker.plan import check_plan
from tmkit_planner.motion import MotionPlanner
from tmkit_planner.planfile.start import with_start_header
from tmkit_planner.scene import SceneError, load_scene, parse_scene_text
from tmkit_planner.scene.joints import angle_model, from_pinocchio, nearest_turn, to_pinocchio, unwrap
from tmkit_planner.scene.model import SceneModel
from tmkit_planner.tamp import TampOptions, plan_tamp

ARM = [f"j2s6s200_joint_{i}" for i in range(1, 7)]
CONTINUOUS = [True, False, False, True, False, True]


@pytest.fixture(scope="module")
def kinova() -> SceneModel:
    return load_scene("kinova_blocks")


@pytest.fixture(scope="module")
def urdf_model(kinova) -> pin.Model:
    """The URDF's own Pinocchio model: continuous joints with (cos, sin) entries."""
    return pin.buildModelFromUrdf(kinova.spec.robot.urdf)


def test_the_scene_has_one_unbounded_angle_per_joint(kinova, urdf_model):
    assert (urdf_model.nq, urdf_model.nv) == (9, 6)  # what Pinocchio makes of the URDF
    assert kinova.nq == kinova.model.nq == kinova.model.nv == 6
    assert kinova.joint_names == tuple(ARM)
    assert kinova.continuous.tolist() == CONTINUOUS
    assert np.isinf(kinova.lower[kinova.continuous]).all() and np.isinf(kinova.upper[kinova.continuous]).all()
    assert np.isfinite(kinova.lower[~kinova.continuous]).all()
    # velocity limits per joint, as in the URDF
    assert np.array_equal(kinova.model.velocityLimit, urdf_model.velocityLimit)
    # random samples are finite: a continuous joint within one turn
    q = kinova.random_q(np.random.default_rng(0), 200)
    assert np.isfinite(q).all() and (np.abs(q[:, kinova.continuous]) <= math.pi).all()


def test_forward_kinematics_at_an_angle_are_the_urdf_models_at_its_cos_and_sin(kinova, urdf_model):
    rng = np.random.default_rng(3)
    da, du = kinova.model.createData(), urdf_model.createData()
    for _ in range(20):
        q = rng.uniform(-8.0, 8.0, 6)  # beyond +-pi and beyond a turn
        pin.framesForwardKinematics(kinova.model, da, q)
        pin.framesForwardKinematics(urdf_model, du, to_pinocchio(urdf_model, q))
        for f in range(urdf_model.nframes):
            assert np.allclose(da.oMf[f].homogeneous, du.oMf[f].homogeneous, atol=1e-12)


def test_conversion_round_trip_keeps_angles_up_to_whole_turns(urdf_model):
    rng = np.random.default_rng(1)
    q = rng.uniform(-10.0, 10.0, (50, 6))
    qp = to_pinocchio(urdf_model, q)
    assert qp.shape == (50, 9)
    back = from_pinocchio(urdf_model, qp)
    c = np.array(CONTINUOUS)
    assert np.array_equal(back[:, ~c], q[:, ~c])  # bounded joints: exactly
    assert (np.abs(back[:, c]) <= math.pi).all()
    turns = (q[:, c] - back[:, c]) / (2 * math.pi)
    assert np.allclose(turns, np.round(turns), atol=1e-9)
    # Pinocchio's own unit-circle representation is what to_pinocchio writes
    jm = urdf_model.joints[1]
    assert np.allclose(qp[:, jm.idx_q] ** 2 + qp[:, jm.idx_q + 1] ** 2, 1.0)
    with pytest.raises(ValueError, match="6 joint values needed"):
        to_pinocchio(urdf_model, np.zeros(9))


def test_a_path_across_pi_unwraps_to_the_short_way():
    mask = np.array([True, False])
    angles = np.linspace(3.0, 3.5, 11)  # crosses +pi
    wrapped = np.stack([np.arctan2(np.sin(angles), np.cos(angles)), np.linspace(0, 1, 11)], axis=1)
    assert wrapped[0, 0] > 0 > wrapped[-1, 0]  # atan2 jumps by a turn
    out = unwrap(wrapped, mask)
    assert np.allclose(out[:, 0], angles)
    assert np.array_equal(out[:, 1], wrapped[:, 1])  # a bounded joint is left alone
    # the nearest turn of a goal: the same pose, at most half a turn from the reference
    g = nearest_turn(np.array([-3.0, 2.0]), np.array([3.0, -2.0]), mask)
    assert g[0] == pytest.approx(2 * math.pi - 3.0) and g[1] == 2.0


def test_angle_model_leaves_a_model_without_continuous_joints_alone():
    m = load_scene("panda_blocks").model
    same, mask = angle_model(m)
    assert same is m and not mask.any()


def test_ik_and_ompl_take_the_short_way_across_pi(kinova):
    mp = MotionPlanner(kinova, iterations=2000)
    q0 = kinova.start_q.copy()
    q0[5] = math.pi - 0.2  # joint 6 (continuous) just below +pi
    target = mp.ik.frame_pose(np.r_[q0[:5], math.pi + 0.2])  # its pose 0.4 rad on, across +pi
    res = mp.plan_to_pose(q0, target, seed=0)
    assert res.ok, res.message
    j6 = res.path[:, 5]
    assert j6[-1] == pytest.approx(math.pi + 0.2, abs=1e-3)  # not -pi + 0.2: the short way
    assert float(np.max(np.abs(np.diff(j6)))) < 0.5
    # far from zero (after turns), the same, through OMPL (no straight line first): its
    # window follows the start
    ompl = MotionPlanner(kinova, iterations=2000, try_direct=False)
    q1 = q0.copy()
    q1[5] += 4 * math.pi
    res = ompl.plan_to_pose(q1, target, seed=0)
    assert res.ok, res.message
    assert res.planner != "direct"
    assert res.path[-1, 5] == pytest.approx(5 * math.pi + 0.2, abs=1e-3)
    assert (res.path[:, 5] > 4 * math.pi).all()
    # a goal configuration is taken as given: the straight way in angle
    qg = q0.copy()
    qg[0] += 2 * math.pi
    res = mp.plan_to_configuration(q0, qg, seed=0)
    assert res.ok, res.message
    assert res.path[-1, 0] == pytest.approx(qg[0])


def test_a_pick_on_the_kinova_passes_the_checker_and_the_plan_file_round_trips(kinova, tmp_path):
    res = plan_tamp(kinova, goal="(holding block_a)", options=TampOptions(timeout=120, seed=0, deterministic=True))
    assert res.ok, res.message
    assert [t.split()[0] for t in res.task_plan] == ["PICK-UP"]
    motions = [op for op in res.plan.ops if isinstance(op, planfile.MotionPlan)]
    assert motions and all(m.variables == tuple(ARM) for m in motions)
    report = check_plan(kinova, res.plan)
    assert report.ok, report.violations
    path = tmp_path / "pick.tmp"
    planfile.write_file(res.plan.geometry(), path)
    again = planfile.parse_file(path)
    assert again == res.plan.geometry()
    assert check_plan(kinova, again).ok


def test_angles_beyond_pi_are_plain_numbers_in_plan_files_and_are_checked(kinova):
    q0 = kinova.start_q
    a = q0.tolist()
    b = list(a)
    b[0] += 2 * math.pi + 0.3  # more than a turn of joint 1
    b[5] = math.pi + 0.25  # joint 6 across +pi
    plan = with_start_header(planfile.Plan([planfile.MotionPlan(tuple(ARM), [a, b])]), ARM, q0)
    text = planfile.dumps(plan)
    again = planfile.parse_string(text)
    assert again == plan
    assert again.ops[-1].waypoints[-1][0] == pytest.approx(q0[0] + 2 * math.pi + 0.3)
    rep = check_plan(kinova, again)
    assert rep.ok, rep.violations
    # a bounded joint past its limit is still refused
    c = list(a)
    c[1] = float(kinova.upper[1]) + 0.1
    rep = check_plan(kinova, planfile.Plan([planfile.MotionPlan(tuple(ARM), [a, c])]), start=q0)
    assert not rep.ok and any("j2s6s200_joint_2" in v for v in rep.violations)
    assert Checker(kinova).check(np.array(b)).ok


def test_joints_with_more_than_one_variable_are_refused_by_name(tmp_path):
    urdf = tmp_path / "planar.urdf"
    urdf.write_text(
        '<robot name="p"><link name="a"/><link name="b"/>'
        '<joint name="slide" type="planar"><parent link="a"/><child link="b"/></joint></robot>'
    )
    text = (
        f"robot:\n  urdf: {urdf}\n  group: [slide]\n  end_effector: b\n"
        "  configurations: {s: {slide: 0}}\n  start: s\n"
    )
    with pytest.raises(SceneError, match=r"'slide'.*only one-dof joints \(revolute, continuous, prismatic\)"):
        SceneModel.from_spec(parse_scene_text(text, filename=str(tmp_path / "s.yaml")))


def test_tool_frames_name_the_end_effector_and_bad_ones_are_located(kinova, tmp_path):
    fid = kinova.robot_frame_id("end_effector_grasp")
    d = kinova.model.createData()
    pin.framesForwardKinematics(kinova.model, d, kinova.start_q)
    ee = d.oMf[kinova.robot_frame_id("j2s6s200_end_effector")]
    # +z of the grasp frame is the hand's +x (its approach axis), pointing down at the start
    assert np.allclose(d.oMf[fid].rotation[:, 2], ee.rotation[:, 0])
    assert d.oMf[fid].rotation[2, 2] < -0.99
    src = tmp_path / "k.yaml"
    text = Path(kinova.filename).read_text().replace("parent: j2s6s200_end_effector", "parent: no_such_link")
    src.write_text(text)
    with pytest.raises(SceneError, match=r"robot\.tool_frames\[0\]\.parent: unknown robot link 'no_such_link'"):
        load_scene(str(src))


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "name: end_effector_grasp              # approach",
            "name: j2s6s200_link_6              # approach",
            r"robot\.tool_frames\[0\]\.name: 'j2s6s200_link_6' is already a frame of the robot",
        ),
        ("pose: {rpy: [0.0, 1.5707963267948966, 0.0]}", "pose: {rpy: [0.0, 1.5]}", r"tool_frames\[0\]\.pose\.rpy"),
        ("  end_effector: end_effector_grasp", "  end_effector: no_grasp", r"robot\.end_effector: unknown robot frame"),
    ],
)
def test_bad_tool_frames_are_located(kinova, tmp_path, old, new, message):
    text = Path(kinova.filename).read_text()
    assert old in text
    src = tmp_path / "k.yaml"
    src.write_text(text.replace(old, new))
    with pytest.raises(SceneError, match=message):
        load_scene(str(src))
