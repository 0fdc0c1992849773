"""The control_msgs this system imports (``interfaces/control_msgs``, or a full ROS install's own)
is ros-controls' published control_msgs (Jazzy, 5.8.0) for the types tmkit uses: the same
fields, types, defaults and constants, and the same RIHS01 type hashes, so that it talks to
ros2_control's controllers over the wire.  The published definitions' fields and hashes are
recorded in ``tests/data/control_msgs_jazzy.json``."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import pytest
import rclpy
from ament_index_python.packages import get_package_share_directory
from catkin_pkg.package import parse_package
from rosidl_adapter.parser import parse_action_string, parse_message_string

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = json.loads((ROOT / "tests" / "data" / "control_msgs_jazzy.json").read_text())
SHARE = Path(get_package_share_directory("control_msgs"))
ACTION_PARTS = ("Goal", "Result", "Feedback")


def _installed_spec(type_name: str):
    """The rosidl spec of ``control_msgs/msg/X`` or ``control_msgs/action/X_Part`` as installed."""
    _, kind, name = type_name.split("/")
    if kind == "msg":
        return parse_message_string("control_msgs", name, (SHARE / "msg" / f"{name}.msg").read_text())
    action, _, part = name.rpartition("_")
    a = parse_action_string("control_msgs", action, (SHARE / "action" / f"{action}.action").read_text())
    return {"Goal": a.goal, "Result": a.result, "Feedback": a.feedback}[part]


def _python_class(type_name: str):
    _, kind, name = type_name.split("/")
    mod = importlib.import_module(f"control_msgs.{kind}")
    if kind == "msg":
        return getattr(mod, name)
    action, _, part = name.rpartition("_")
    return getattr(getattr(mod, action), part)


@pytest.mark.parametrize("type_name", sorted(PUBLISHED["types"]))
def test_fields_types_defaults_and_constants_are_the_published_ones(type_name):
    want = PUBLISHED["types"][type_name]
    spec = _installed_spec(type_name)
    assert [[f.name, str(f.type), f.default_value] for f in spec.fields] == want["fields"]
    assert [[c.name, c.type, c.value] for c in spec.constants] == want["constants"]
    # and the generated Python type is that definition
    cls = _python_class(type_name)
    assert list(cls.get_fields_and_field_types()) == [f[0] for f in want["fields"]]
    for name, _, value in want["constants"]:
        assert getattr(cls, name) == value


def _installed_hashes() -> dict[str, str]:
    out = {}
    for f in sorted(SHARE.glob("*/*.json")):
        for h in json.loads(f.read_text())["type_hashes"]:
            out[h["type_name"]] = h["hash_string"]
    return out


def test_every_type_hash_in_the_generated_descriptions_is_the_published_one():
    got = _installed_hashes()
    for type_name, want in PUBLISHED["hashes"].items():
        assert got.get(type_name) == want, type_name


def test_the_type_hash_on_the_wire_is_the_published_one():
    """The hash each endpoint announces in discovery (from the generated type support)."""
    from control_msgs.action import FollowJointTrajectory, GripperCommand
    from control_msgs.msg import GripperCommand as GripperCommandMsg
    from control_msgs.msg import JointTolerance
    from rclpy.action import ActionServer

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("control_msgs_hash_test", context=ctx)
    try:
        pubs = {
            "control_msgs/msg/JointTolerance": node.create_publisher(JointTolerance, "hash_test/tolerance", 1),
            "control_msgs/msg/GripperCommand": node.create_publisher(GripperCommandMsg, "hash_test/gripper", 1),
        }
        servers = {
            "control_msgs/action/FollowJointTrajectory_FeedbackMessage": ActionServer(
                node, FollowJointTrajectory, "hash_test/fjt", lambda h: FollowJointTrajectory.Result()
            ),
            "control_msgs/action/GripperCommand_FeedbackMessage": ActionServer(
                node, GripperCommand, "hash_test/grip", lambda h: GripperCommand.Result()
            ),
        }
        topics = {
            "control_msgs/msg/JointTolerance": "/hash_test/tolerance",
            "control_msgs/msg/GripperCommand": "/hash_test/gripper",
            "control_msgs/action/FollowJointTrajectory_FeedbackMessage": "/hash_test/fjt/_action/feedback",
            "control_msgs/action/GripperCommand_FeedbackMessage": "/hash_test/grip/_action/feedback",
        }
        for type_name, topic in topics.items():
            infos = node.get_publishers_info_by_topic(topic)
            assert len(infos) == 1, topic
            assert str(infos[0].topic_type_hash) == PUBLISHED["hashes"][type_name], type_name
        for s in servers.values():
            s.destroy()
        del pubs
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_the_package_in_the_tree_is_valid_linked_and_holds_what_tmkit_uses():
    pkg_dir = ROOT / "interfaces" / "control_msgs"
    pkg = parse_package(str(pkg_dir / "package.xml"))
    pkg.validate()
    assert pkg.name == "control_msgs" and pkg.package_format == 3
    link = ROOT / "ros_ws" / "src" / "control_msgs"
    assert link.is_symlink() and link.resolve() == pkg_dir.resolve()
    files = {p.relative_to(pkg_dir).as_posix() for p in pkg_dir.glob("*/*.*")}
    assert files == {
        "action/FollowJointTrajectory.action",
        "action/GripperCommand.action",
        "msg/GripperCommand.msg",
        "msg/JointComponentTolerance.msg",
        "msg/JointTolerance.msg",
    }
    for f in files:
        assert f'"{f}"' in (pkg_dir / "CMakeLists.txt").read_text()
    # every type tmkit uses is among the recorded ones
    recorded = {t.rsplit("_", 1)[0] if "/action/" in t else t for t in PUBLISHED["types"]}
    assert {f"control_msgs/{Path(f).parent}/{Path(f).stem}" for f in files} == recorded
