"""``robot.gripper_controller``: a gripper with a controller of its own (docs/scenes.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tmkit_planner.scene import SceneError, load_scene
from tmkit_planner.scene.parse import parse_scene_dict
from tmkit_planner.scene.spec import DEFAULT_GRIPPER_ACTION, GripperControllerSpec

SCENES = Path(__file__).resolve().parents[1] / "tmkit_planner" / "scenes"


def _panda(**gc) -> dict:
    d = yaml.safe_load((SCENES / "panda_blocks.yaml").read_text())
    d["robot"]["gripper_controller"] = gc
    return d


def test_the_key_parses_with_its_defaults_and_is_absent_by_default():
    assert parse_scene_dict(_panda(), base_dir=SCENES).robot.gripper_controller == GripperControllerSpec(
        DEFAULT_GRIPPER_ACTION, None
    )
    spec = parse_scene_dict(_panda(action="franka_gripper/gripper_action", max_effort=20), base_dir=SCENES)
    assert spec.robot.gripper_controller == GripperControllerSpec("franka_gripper/gripper_action", 20.0)
    assert load_scene("panda_blocks").spec.robot.gripper_controller is None


@pytest.mark.parametrize(
    ("gc", "words"),
    [
        ({"action": "/abs/name"}, "robot.gripper_controller.action: expected a relative action name"),
        ({"max_effort": 0}, "robot.gripper_controller.max_effort: must be a positive"),
        ({"max_effort": "strong"}, "robot.gripper_controller.max_effort: expected a finite number"),
        ({"speed": 1.0}, "speed"),
    ],
)
def test_bad_values_name_the_key(gc, words):
    with pytest.raises(SceneError, match=words.replace(".", r"\.")):
        parse_scene_dict(_panda(**gc), base_dir=SCENES)
