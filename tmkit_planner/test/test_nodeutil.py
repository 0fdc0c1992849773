"""What the nodes share: destroying a node, the start parameter, the joint_states source detector,
a request's start state."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from rclpy.action import ActionServer
from sensor_msgs.msg import JointState

from tmkit_msgs.action import ExecutePlan
from tmkit_planner.scene import ConfigurationError, load_scene
from tmkit_ros.nodeutil import PublisherSources, destroy_node, start_parameter
from tmkit_ros.planmsg import joint_state_to_dict


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


def test_start_parameter_is_the_scene_start_or_a_one_waypoint_plan_file(scene, tmp_path):
    assert np.array_equal(start_parameter(scene, ""), scene.start_q)
    f = tmp_path / "q0.tmp"
    f.write_text("m panda_joint1 panda_joint4\np 0.3 -2.0\n")
    q = start_parameter(scene, str(f))
    names = list(scene.joint_names)
    assert q[names.index("panda_joint1")] == 0.3 and q[names.index("panda_joint4")] == -2.0
    assert q[names.index("panda_joint2")] == scene.start_q[names.index("panda_joint2")]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (None, "No such file"),
        ("m panda_joint1\np 0\np 1\n", "exactly one 'm' line and one 'p' line"),
        ("m no_such_joint\np 0\n", "no_such_joint"),
    ],
)
def test_a_bad_start_parameter_names_the_parameter_and_the_file(scene, tmp_path, text, expected):
    f = tmp_path / "start.tmp"
    if text is not None:
        f.write_text(text)
    with pytest.raises(ConfigurationError, match=f"parameter start: {f}") as e:
        start_parameter(scene, str(f))
    assert expected.lower() in str(e.value).lower(), str(e.value)


def test_two_publishers_heard_within_the_window_are_a_conflict():
    s = PublisherSources(window=1.0)
    assert not s.see("a", 0.0) and not s.see("a", 0.5)
    assert s.see("b", 0.6), "the second publisher's first message: a conflict before it is judged"
    assert s.see("a", 0.7) and s.see("b", 1.2), "within the window"
    assert s.see("b", 1.65) and not s.see("b", 1.71), "a silent for a window: b alone"
    assert not s.see("c", 3.0), "a publisher that replaces another (b gone for 1.3 s) is no conflict"


def test_a_new_publisher_beside_a_stalled_one_still_in_the_graph_is_a_conflict():
    in_graph = {"a"}
    asked = []

    def alive(pub: str) -> bool:
        asked.append(pub)
        return pub in in_graph

    s = PublisherSources(window=1.0)
    assert not s.see("a", 0.0, alive)
    # a stalls for 2 s (a loaded machine) but is still a publisher: b does not replace it
    assert s.see("b", 2.0, alive), "a is in the graph: b's first message is a conflict"
    assert asked == ["a"]
    assert s.see("b", 2.5, alive), "within the window of that"
    assert not s.see("b", 3.1, alive), "b alone for a window"
    assert asked == ["a"], "the graph is asked only when a publisher appears"
    in_graph.clear()
    assert not s.see("c", 5.0, alive), "b has left the graph: c replaces it"
    assert asked == ["a", "b"]


def test_a_start_joint_state_is_a_dict_and_mismatched_lengths_are_refused():
    js = JointState(name=["a", "b"], position=[0.5, -1.0])
    assert joint_state_to_dict(js) == {"a": 0.5, "b": -1.0}
    with pytest.raises(ValueError, match="2 joint names but 1 positions"):
        joint_state_to_dict(JointState(name=["a", "b"], position=[0.5]))


@pytest.mark.system
def test_a_destroyed_node_with_an_action_server_leaves_the_graph():
    # rclpy's Node.destroy_node alone leaves the action server holding the node: the graph
    # (here, of another node of the same participant) still lists it, and a process that
    # ends then leaves it to other participants until its DDS lease runs out
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        observer = rclpy.create_node("tmkit_test_observer", context=ctx)
        for name, destroy, stays in (
            ("tmkit_test_plain", rclpy.node.Node.destroy_node, True),
            ("tmkit_test_leaving", destroy_node, False),
        ):
            node = rclpy.create_node(name, context=ctx)
            ActionServer(node, ExecutePlan, f"{name}/execute", lambda goal: None)
            assert name in observer.get_node_names()
            destroy(node)
            assert (name in observer.get_node_names()) is stays, name
        observer.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
