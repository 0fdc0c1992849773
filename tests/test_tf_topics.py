"""System test: the executor publishes TF like robot_state_publisher (real node over DDS).

/tf_static reaches a subscriber that joins late (transient local); /tf comes with every
joint state, stamped like it; composed, the tree puts the hand where Pinocchio's forward
kinematics of the published joint state puts it.  tf2_msgs is the published definition."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from rosidl_adapter.parser import parse_message_string
from sysproc import Ros, start_exec_node, stop_proc

from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene
from tmkit_ros.tf import TF_QOS, TF_STATIC_QOS, TF_STATIC_TOPIC, TF_TOPIC

pytestmark = pytest.mark.system


def test_tf2_msgs_is_the_published_definition():
    from ament_index_python.packages import get_package_share_directory

    text = (Path(get_package_share_directory("tf2_msgs")) / "msg" / "TFMessage.msg").read_text()
    spec = parse_message_string("tf2_msgs", "TFMessage", text)
    # ros2/geometry2 (Jazzy), tf2_msgs/msg/TFMessage.msg: one field
    assert [(f.name, str(f.type)) for f in spec.fields] == [("transforms", "geometry_msgs/TransformStamped[]")]
    assert not spec.constants


def test_the_executor_publishes_tf_static_and_tf_with_its_states():
    from tf2_msgs.msg import TFMessage

    scene = load_scene("panda_blocks")
    ex = start_exec_node("-p", "scene:=panda_blocks", "-p", "idle_rate:=20", "-p", "marker_rate:=0.0")
    ros = Ros("tmkit_test_tf")
    got: dict[str, list] = {"static": [], "tf": []}
    lock = threading.Lock()

    def keep(kind):
        def cb(m):
            with lock:
                got[kind].append(m)

        return cb

    try:
        ros.wait_for(lambda: len(ros.rec.joint_states) >= 3, 60, "the executor's idle states")
        # subscribed after the executor sent them: /tf_static is kept for late joiners
        ros.node.create_subscription(TFMessage, TF_STATIC_TOPIC, keep("static"), TF_STATIC_QOS)
        ros.node.create_subscription(TFMessage, TF_TOPIC, keep("tf"), TF_QOS)
        ros.wait_for(lambda: got["static"] and len(got["tf"]) >= 3, 60, "/tf_static and /tf")
        with lock:
            static, last = got["static"][0], got["tf"][-1]
        stamp = (last.transforms[0].header.stamp.sec, last.transforms[0].header.stamp.nanosec)
        ns = stamp[0] * 10**9 + stamp[1]
        ros.wait_for(lambda: any(s == ns for s, _, _ in ros.rec.joint_states), 30, "the joint state of that /tf")
        with ros.lock:
            states = {(s // 10**9, s % 10**9): pos for s, _, pos in ros.rec.joint_states}
        q = np.array(states[stamp])
        tree = {}
        for t in [*static.transforms, *last.transforms]:
            r, p = t.transform.rotation, t.transform.translation
            tree[t.child_frame_id] = (
                t.header.frame_id,
                pin.XYZQUATToSE3(np.array([p.x, p.y, p.z, r.x, r.y, r.z, r.w])),
            )
        T, name = pin.SE3.Identity(), "panda_hand_tcp"
        while name != "world":
            parent, rel = tree[name]
            T, name = rel * T, parent
        want = Checker(scene).frame_pose("panda_hand_tcp", q)
        assert np.allclose(T.translation, want.translation, atol=1e-9)
        assert {"block_a", "block_b", "block_c", "table", "floor"} <= set(tree)
    finally:
        stop_proc(ex)
        ros.close()
