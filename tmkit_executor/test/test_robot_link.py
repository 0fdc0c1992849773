"""Controller mode's feedback (``ros.robot_link``): a driver's joint_states become the measured
state the executor follows. An rclpy node of the test's own context; the states are handed to
the link's subscription callback directly (no other process)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from sensor_msgs.msg import JointState

from tmkit_executor.ros.robot_link import RobotLinkNode
from tmkit_planner.scene import load_scene


@pytest.fixture()
def node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node("robot_link_test", context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def _state(names, q, t: int) -> JointState:
    m = JointState(name=list(names), position=[float(x) for x in q])
    m.header.stamp.sec = t
    return m


def test_a_driver_reporting_a_continuous_joint_wrapped_is_followed_the_short_way(node):
    scene = load_scene("kinova_blocks")
    link = RobotLinkNode(node, scene, "arm_controller", interface="topic")
    q = scene.start_q.copy()
    seen = []
    for i, a in enumerate(np.arange(2.9, 3.5, 0.05)):  # the base joint turns past pi
        q[0] = a
        wrapped = q.copy()
        wrapped[0] = math.atan2(math.sin(a), math.cos(a))
        link._on_state(_state(scene.joint_names, wrapped, i + 1))
        seen.append(link.latest().q[0])
    assert np.allclose(seen, np.arange(2.9, 3.5, 0.05), atol=1e-9), seen
    # an angle reported unwrapped (a driver that counts turns) stays as reported near the last one
    q[0] = 3.55
    link._on_state(_state(scene.joint_names, q, 100))
    assert link.latest().q[0] == pytest.approx(3.55)
    # joints that are not continuous are taken as numbers
    q[1] = 2.92 + 0.01
    link._on_state(_state(scene.joint_names, q, 101))
    assert link.latest().q[1] == pytest.approx(2.93)
    link.close()
