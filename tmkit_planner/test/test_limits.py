"""Acceleration and jerk limits from the scene's ``robot.limits`` (issue 12, item 1)."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest

from tmkit_planner import planfile
from tmkit_planner import scene as sc
from tmkit_planner.trajectory.limits import DEFAULT_ACCELERATION, DEFAULT_JERK, LimitError, joint_limits
from tmkit_planner.trajectory.timeplan import time_plan

PANDA = (resources.files("tmkit_planner") / "scenes" / "panda_blocks.yaml").read_text()
ANCHOR = "  start: ready\n"
GROUP = [f"panda_joint{i}" for i in range(1, 8)]


def with_limits(block: str) -> str:
    """The bundled Panda scene with ``block`` (indented lines) added under ``robot``."""
    assert PANDA.count(ANCHOR) == 1
    return PANDA.replace(ANCHOR, ANCHOR + block)


def load(tmp_path, text: str, name: str = "lim.yaml") -> sc.SceneModel:
    path = tmp_path / name
    path.write_text(text)
    return sc.load_scene(path)


def test_defaults_when_the_scene_names_no_limits():
    panda = sc.load_scene("panda_blocks")
    assert panda.spec.robot.limits == {}
    lim = joint_limits(panda, GROUP)
    assert lim.acceleration.tolist() == [DEFAULT_ACCELERATION] * 7 == [3.0] * 7
    assert lim.jerk.tolist() == [DEFAULT_JERK] * 7 == [30.0] * 7


def test_one_number_applies_to_every_joint(tmp_path):
    scene = load(tmp_path, with_limits("  limits: {acceleration: 1.5, jerk: 12}\n"))
    lim = joint_limits(scene, [*GROUP, "panda_finger_joint1"])
    assert lim.acceleration.tolist() == [1.5] * 8
    assert lim.jerk.tolist() == [12.0] * 8
    assert lim.velocity.tolist()[:2] == [2.175, 2.175]  # velocity stays the URDF's


def test_per_joint_values_and_defaults_for_the_rest(tmp_path):
    scene = load(
        tmp_path,
        with_limits("  limits:\n    acceleration: {panda_joint1: 0.5, panda_joint7: 4.0}\n"),
    )
    lim = joint_limits(scene, ["panda_joint7", "panda_joint2", "panda_joint1"])
    assert lim.acceleration.tolist() == [4.0, DEFAULT_ACCELERATION, 0.5]
    assert lim.jerk.tolist() == [DEFAULT_JERK] * 3


def test_the_callers_values_win_over_the_scene(tmp_path):
    scene = load(tmp_path, with_limits("  limits: {acceleration: 1.5, jerk: {panda_joint1: 5}}\n"))
    lim = joint_limits(scene, ["panda_joint1", "panda_joint2"], acceleration=2.5, jerk=[7.0, 8.0])
    assert lim.acceleration.tolist() == [2.5, 2.5]
    assert lim.jerk.tolist() == [7.0, 8.0]
    lim = joint_limits(scene, ["panda_joint1", "panda_joint2"], acceleration=2.5)
    assert lim.jerk.tolist() == [5.0, DEFAULT_JERK]


def test_the_planner_times_with_the_scenes_limits(tmp_path):
    """A lower scene acceleration limit makes the same sweep slower, and never faster than allowed."""
    fast = sc.load_scene("panda_blocks")
    slow = load(tmp_path, with_limits("  limits: {acceleration: 0.75}\n"))
    q0 = fast.start_q[fast.group_indices]
    w = np.stack([q0, q0 + np.r_[1.0, np.zeros(6)]])
    plan = planfile.Plan([planfile.MotionPlan(tuple(fast.group), w)])
    durations = []
    for scene in (fast, slow):
        timed = time_plan(scene, plan)
        (motion,) = timed.motion_plans
        t = np.asarray(motion.times)
        durations.append(float(t[-1] - t[0]))
    # rest to rest over 1 rad: at least 2*sqrt(d/a) (bang-bang); a quarter of the acceleration doubles it
    assert durations[1] >= 2 * math.sqrt(1.0 / 0.75) - 1e-6
    assert durations[1] > 1.5 * durations[0]


@pytest.mark.parametrize(
    "block,key,what",
    [
        ("  limits: {acceleration: 0}\n", "robot.limits.acceleration", "positive, finite"),
        ("  limits: {jerk: -3}\n", "robot.limits.jerk", "positive, finite"),
        ("  limits: {acceleration: .inf}\n", "robot.limits.acceleration", "positive, finite"),
        ("  limits: {jerk: .nan}\n", "robot.limits.jerk", "positive, finite"),
        ("  limits: {acceleration: fast}\n", "robot.limits.acceleration", "got 'fast'"),
        ("  limits: {acceleration: true}\n", "robot.limits.acceleration", "got True"),
        ("  limits: {acceleration: {panda_joint1: 0.0}}\n", "robot.limits.acceleration.panda_joint1", "positive"),
        ("  limits: {jerk: {panda_joint2: .inf}}\n", "robot.limits.jerk.panda_joint2", "positive"),
        ("  limits: {acceleration: {}}\n", "robot.limits.acceleration", "empty mapping"),
        ("  limits: {velocity: 1.0}\n", "robot.limits.velocity", "unknown key; expected one of: acceleration, jerk"),
        ("  limits: [1, 2]\n", "robot.limits", "expected a mapping"),
    ],
)
def test_bad_limits_are_located_scene_errors(tmp_path, block, key, what):
    path = tmp_path / "bad.yaml"
    path.write_text(with_limits(block))
    with pytest.raises(sc.SceneError) as info:
        sc.parse_scene_file(path)
    assert info.value.filename == str(path) and info.value.key == key
    assert what in info.value.message
    assert str(info.value).startswith(f"{path}: {key}: ")


def test_unknown_joint_in_limits_names_the_key(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(with_limits("  limits:\n    jerk: {panda_joint1: 10, panda_joint9: 10}\n"))
    sc.parse_scene_file(path)  # names are checked against the robot when the model is built
    with pytest.raises(sc.SceneError) as info:
        sc.load_scene(path)
    assert info.value.key == "robot.limits.jerk.panda_joint9"
    assert "unknown joint 'panda_joint9'" in info.value.message and "panda_joint7" in info.value.message


def test_scene_limits_do_not_stand_in_for_a_missing_velocity_limit(tmp_path):
    """A URDF joint without a velocity limit is the same LimitError with or without robot.limits."""
    urdf_src = sc.example_robot_data_share() / "example-robot-data/robots/panda_description/urdf/panda.urdf"
    text = urdf_src.read_text()
    old = 'lower="-2.8973" upper="2.8973" velocity="2.175"/>'
    assert text.count(old) >= 1
    urdf = tmp_path / "panda_noveloc.urdf"
    urdf.write_text(text.replace(old, 'lower="-2.8973" upper="2.8973" velocity="0"/>', 1))
    srdf = sc.example_robot_data_share() / "example-robot-data/robots/panda_description/srdf/panda.srdf"
    base = PANDA.replace("urdf: example-robot-data:panda", f"urdf: {urdf}\n  srdf: {srdf}", 1)
    messages = []
    for name, text_ in (
        ("plain.yaml", base),
        ("lim.yaml", base.replace(ANCHOR, ANCHOR + "  limits: {acceleration: 1.0, jerk: 9}\n")),
    ):
        scene = load(tmp_path, text_, name)
        with pytest.raises(LimitError) as info:
            joint_limits(scene, GROUP)
        messages.append(str(info.value))
        with pytest.raises(LimitError) as info:
            time_plan(scene, planfile.Plan([planfile.MotionPlan(("panda_joint1",), np.array([[0.0], [0.5]]))]))
        assert str(info.value) == messages[-1]  # the planner says exactly the same
    assert messages[0] == messages[1]
    assert "panda_joint1 has no positive velocity limit in" in messages[0] and str(urdf) in messages[0]
