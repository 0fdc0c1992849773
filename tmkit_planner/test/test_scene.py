"""Scene files: parsing, validation errors, the scene model and configuration helpers."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import yaml

from tmkit_planner.scene import (
    ConfigurationError,
    SceneError,
    SceneModel,
    SceneState,
    bundled_scenes,
    example_robot_data_share,
    load_scene,
    parse_scene_file,
    resolve_scene,
)

ARM = [f"panda_joint{i}" for i in range(1, 8)]
READY = {
    "panda_joint1": 0.0,
    "panda_joint2": -0.785,
    "panda_joint3": 0.0,
    "panda_joint4": -2.356,
    "panda_joint5": 0.0,
    "panda_joint6": 1.571,
    "panda_joint7": 0.785,
    "panda_finger_joint1": 0.04,
}

BASE = {
    "name": "t",
    "robot": {
        "urdf": "example-robot-data:panda",
        "group": ARM,
        "end_effector": "panda_hand_tcp",
        "gripper_links": ["panda_hand", "panda_leftfinger", "panda_rightfinger"],
        "configurations": {"ready": READY},
        "start": "ready",
    },
    "frames": [
        {
            "name": "table",
            "parent": "world",
            "pose": {"translation": [0.55, 0, 0.1]},
            "geometry": {"type": "box", "size": [0.4, 0.9, 0.2]},
            "types": ["surface"],
        },
        {
            "name": "block",
            "parent": "table",
            "pose": {"translation": [0, 0, 0.125]},
            "geometry": {"type": "box", "size": [0.05, 0.05, 0.05], "color": "red"},
            "types": ["moveable"],
        },
        {"name": "marker", "parent": "block"},
    ],
}


@pytest.fixture(scope="module")
def panda() -> SceneModel:
    return load_scene("panda_blocks")


def write_scene(tmp_path: Path, data: dict, name: str = "x.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def scene_error(tmp_path: Path, mutate) -> SceneError:
    data = copy.deepcopy(BASE)
    mutate(data)
    p = write_scene(tmp_path, data)
    with pytest.raises(SceneError) as ei:
        SceneModel.from_spec(parse_scene_file(p))
    assert ei.value.filename == str(p)
    assert str(ei.value).startswith(f"{p}: ")
    return ei.value


# ------------------------------------------------------------------ bundled scenes


def test_bundled_scenes_are_listed_and_resolve_by_name_and_path():
    names = bundled_scenes()
    assert {"panda_blocks", "ur5_blocks"} <= set(names)
    p = resolve_scene("panda_blocks")
    assert p.name == "panda_blocks.yaml" and p.is_file()
    assert resolve_scene(str(p)) == p
    assert resolve_scene("panda_blocks.yaml") == p
    with pytest.raises(SceneError, match="no bundled scene"):
        resolve_scene("no_such_scene")


def test_panda_blocks_content(panda):
    assert panda.nq == 9 and panda.joint_names[:7] == tuple(ARM)
    assert panda.group == tuple(ARM)
    assert panda.end_effector == "panda_hand_tcp"
    np.testing.assert_allclose(panda.start_q[:7], [0, -0.785, 0, -2.356, 0, 1.571, 0.785])
    assert panda.start_q[7] == panda.start_q[8] == 0.04  # finger_joint2 mimics finger_joint1
    assert set(panda.frames_of_type("moveable")) == {"block_a", "block_b", "block_c"}
    assert set(panda.frames_of_type("stackable")) == {"block_a", "block_b", "block_c"}
    assert "table" in panda.frames_of_type("surface")
    st = panda.initial_state
    assert st.parent("block_c") == "block_a" and st.parent("block_a") == "table" and st.parent("block_b") == "table"
    for b in ("block_a", "block_b", "block_c"):
        assert panda.frames[b].geometry.kind == "box" and panda.frames[b].geometry.size == (0.05, 0.05, 0.05)
    colors = {b: panda.frames[b].geometry.color[:3] for b in ("block_a", "block_b", "block_c")}
    assert colors["block_a"][0] > 0.5 > colors["block_a"][2]  # red
    assert colors["block_b"][2] > 0.5 > colors["block_b"][0]  # blue
    assert colors["block_c"][1] > 0.5 > colors["block_c"][0]  # green
    # SRDF applied: adjacent links are not a pair
    assert ("panda_link0", "panda_link1") not in panda.pair_names
    assert sum(1 for a, b in panda.pair_names if a.startswith("panda_") and b.startswith("panda_")) == 44


def test_ur5_scene_is_not_panda_specific():
    ur5 = load_scene("ur5_blocks")
    assert ur5.nq == 6 and ur5.end_effector == "tool0"
    assert ur5.group == (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    )
    assert not ur5.mimics


def test_minimal_scene_from_path_with_mesh_and_quaternion(tmp_path):
    data = copy.deepcopy(BASE)
    stl = example_robot_data_share() / "example-robot-data/robots/panda_description/meshes/collision/link0.stl"
    data["frames"].append(
        {
            "name": "thing",
            "parent": "world",
            "pose": {"translation": [0, 0.6, 0.3], "quaternion": [0, 0, 0.7071068, 0.7071068]},
            "geometry": {"type": "mesh", "file": str(stl), "scale": 0.5},
        }
    )
    data["frames"].append(
        {
            "name": "can",
            "parent": "table",
            "pose": {"translation": [0.1, 0.3, 0.15], "rpy": [0, 0, 1]},
            "geometry": {"type": "cylinder", "radius": 0.03, "length": 0.1, "color": [0, 1, 0]},
        }
    )
    s = load_scene(write_scene(tmp_path, data))
    assert s.frames["thing"].geometry.kind == "mesh" and s.frames["thing"].geometry.scale == (0.5, 0.5, 0.5)
    pose = s.initial_state.pose("thing")
    np.testing.assert_allclose(pose.rotation[:2, :2], [[0, -1], [1, 0]], atol=1e-6)
    assert "env/thing" in [g.name for g in s.geometry_model.geometryObjects]
    assert s.frames["can"].geometry.color == (0.0, 1.0, 0.0, 1.0)
    assert "marker" in s.frames and s.frames["marker"].geometry is None


# ------------------------------------------------------------------ every error class


def test_unknown_top_level_key(tmp_path):
    e = scene_error(tmp_path, lambda d: d.update(framez=[]))
    assert e.key == "framez" and "unknown key" in e.message


def test_unknown_frame_key(tmp_path):
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(colour="red"))
    assert e.key == "frames[1].colour"


def test_unknown_robot_and_geometry_keys(tmp_path):
    assert scene_error(tmp_path, lambda d: d["robot"].update(gruop=[])).key == "robot.gruop"
    assert (
        scene_error(tmp_path, lambda d: d["frames"][0]["geometry"].update(radius=1)).key == "frames[0].geometry.radius"
    )


def test_missing_parent(tmp_path):
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(parent="tabel"))
    assert e.key == "frames[1].parent" and "'tabel'" in e.message


def test_missing_required_key(tmp_path):
    e = scene_error(tmp_path, lambda d: d["frames"][2].pop("parent"))
    assert e.key == "frames[2].parent" and "missing" in e.message


def test_cycle(tmp_path):
    def mutate(d):
        d["frames"][0]["parent"] = "marker"  # table -> marker -> block -> table

    e = scene_error(tmp_path, mutate)
    assert e.key.startswith("frames[") and e.key.endswith("].parent") and "cycle" in e.message


def test_unknown_joint_in_group_and_configuration(tmp_path):
    e = scene_error(tmp_path, lambda d: d["robot"]["group"].append("panda_joint8"))
    assert e.key == "robot.group[7]" and "panda_joint8" in e.message
    e = scene_error(tmp_path, lambda d: d["robot"]["configurations"]["ready"].update(elbow=1.0))
    assert e.key == "robot.configurations.ready.elbow" and "unknown joint" in e.message


def test_configuration_missing_joint_or_out_of_limits(tmp_path):
    e = scene_error(tmp_path, lambda d: d["robot"]["configurations"]["ready"].pop("panda_joint3"))
    assert e.key == "robot.configurations.ready" and "panda_joint3" in e.message
    e = scene_error(tmp_path, lambda d: d["robot"]["configurations"]["ready"].update(panda_joint4=0.5))
    assert e.key == "robot.configurations.ready.panda_joint4" and "limits" in e.message


def test_bad_shapes(tmp_path):
    e = scene_error(tmp_path, lambda d: d["frames"][1]["geometry"].update(size=[0.05, 0.05]))
    assert e.key == "frames[1].geometry.size" and e.message.startswith("box size needs 3 positive numbers")
    e = scene_error(tmp_path, lambda d: d["frames"][1]["geometry"].update(size=[0.05, -1, 0.05]))
    assert e.key == "frames[1].geometry.size"
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(geometry={"type": "sphere", "radius": 0}))
    assert e.key == "frames[1].geometry.radius"
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(geometry={"type": "cone", "radius": 1}))
    assert e.key == "frames[1].geometry.type"
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(geometry={"type": "mesh", "file": "nope.stl"}))
    assert e.key == "frames[1].geometry.file" and "not found" in e.message


def test_bad_poses_types_names(tmp_path):
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(pose={"rpy": [0, 0, 0], "quaternion": [0, 0, 0, 1]}))
    assert e.key == "frames[1].pose"
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(pose={"quaternion": [0, 0, 0, 2]}))
    assert e.key == "frames[1].pose.quaternion"
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(pose={"translation": [0, "x", 0]}))
    assert e.key == "frames[1].pose.translation"
    e = scene_error(tmp_path, lambda d: d["frames"][1].update(types=["movable"]))
    assert e.key == "frames[1].types[0]"
    e = scene_error(tmp_path, lambda d: d["frames"][2].update(name="table"))
    assert e.key == "frames[2].name" and "duplicate" in e.message
    e = scene_error(tmp_path, lambda d: d["frames"][2].update(name="panda_hand"))
    assert e.key == "frames[2].name" and "robot frame" in e.message
    e = scene_error(tmp_path, lambda d: d.update(allowed_collisions=[["table", "nothing"]]))
    assert e.key == "allowed_collisions[0][1]"
    e = scene_error(tmp_path, lambda d: d["robot"].update(end_effector="tcp"))
    assert e.key == "robot.end_effector"
    e = scene_error(tmp_path, lambda d: d["robot"].update(urdf="example-robot-data:nao"))
    assert e.key == "robot.urdf" and "panda" in e.message


def test_yaml_errors_name_the_file(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text("robot: {}\nrobot: {}\n")
    with pytest.raises(SceneError, match="duplicate key 'robot'") as ei:
        parse_scene_file(p)
    assert ei.value.filename == str(p)
    p.write_text("robot: [unclosed\n")
    with pytest.raises(SceneError, match="invalid YAML"):
        parse_scene_file(p)
    with pytest.raises(SceneError, match="no such file"):
        parse_scene_file(tmp_path / "missing.yaml")


# ------------------------------------------------------------------ configurations and states


def test_configuration_helpers(panda):
    q = panda.q_from_dict({"panda_joint2": 0.3})
    assert q[1] == 0.3 and q[0] == panda.start_q[0]
    q = panda.q_from_dict({"panda_finger_joint1": 0.01})
    assert q[7] == q[8] == 0.01  # the mimic follows
    d = panda.q_to_dict(q)
    assert list(d) == list(panda.joint_names) and d["panda_finger_joint2"] == 0.01
    g = panda.group_values(panda.start_q)
    np.testing.assert_array_equal(g, panda.start_q[:7])
    q2 = panda.q_from_group(g + 0.1)
    np.testing.assert_allclose(q2[:7], panda.start_q[:7] + 0.1)
    assert q2[7] == panda.start_q[7]
    with pytest.raises(ConfigurationError, match="elbow, wrist"):
        panda.q_from_dict({"elbow": 1.0, "panda_joint1": 0.0, "wrist": 2.0})
    with pytest.raises(ConfigurationError):
        panda.check_q(np.zeros(7))
    states = panda.motion_states(
        ("panda_joint1", "panda_finger_joint1"), np.array([[0.1, 0.02], [0.2, 0.03]]), panda.start_q
    )
    assert states.shape == (2, 9)
    np.testing.assert_array_equal(states[:, 0], [0.1, 0.2])
    np.testing.assert_array_equal(states[:, 8], [0.02, 0.03])
    np.testing.assert_array_equal(states[:, 1], panda.start_q[1])
    assert panda.limit_violations(panda.start_q) == []
    q = panda.start_q.copy()
    q[3] = 0.1
    assert panda.limit_violations(q) == ["panda_joint4 above upper limit -0.0698 (value 0.1)"]


def test_scene_state_is_a_hashable_value(panda):
    st = panda.initial_state
    assert hash(st) == hash(panda.initial_state) and st == panda.initial_state
    st2 = st.with_parent("block_c", "panda_hand_tcp", (0, 0, 0, 0, 0, 0, 1), grasped_from="block_a")
    assert st.parent("block_c") == "block_a"  # the original is untouched
    assert st2.parent("block_c") == "panda_hand_tcp" and st2.held_from("block_c") == "block_a"
    assert st2 != st and len({st, st2}) == 2
    st3 = st2.with_parent("block_c", "table", (0, 0, 0.1, 0, 0, 0, 1))
    assert st3.held_from("block_c") is None
    assert st3.as_dict()["block_c"]["parent"] == "table"
    with pytest.raises(KeyError):
        st.parent("nothing")
    assert isinstance(st, SceneState)
