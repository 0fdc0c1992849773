"""TF of a scene like robot_state_publisher's: composed along the tree, the transforms give
Pinocchio's poses of every link, tool frame and scene frame; a held object hangs from the
hand and moves with it (real scenes and Pinocchio; the message types, no DDS)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.urdf import urdf_info
from tmkit_ros.tf import SceneTf


def _tree(*msgs) -> dict[str, tuple[str, pin.SE3]]:
    """child -> (parent, transform); each child once."""
    out: dict[str, tuple[str, pin.SE3]] = {}
    for m in msgs:
        for t in m.transforms:
            assert t.child_frame_id not in out, f"{t.child_frame_id} has two parents"
            r, p = t.transform.rotation, t.transform.translation
            T = pin.XYZQUATToSE3(np.array([p.x, p.y, p.z, r.x, r.y, r.z, r.w]))
            out[t.child_frame_id] = (t.header.frame_id, T)
    return out


def _in_world(tree, name: str) -> pin.SE3:
    T = pin.SE3.Identity()
    seen = 0
    while name != "world":
        parent, rel = tree[name]
        T = rel * T
        name = parent
        seen += 1
        assert seen < 200, "a cycle"
    return T


def _close(a: pin.SE3, b: pin.SE3) -> bool:
    return np.allclose(a.translation, b.translation, atol=1e-9) and np.allclose(a.rotation, b.rotation, atol=1e-9)


@pytest.mark.parametrize("name", ["panda_blocks", "kinova_blocks", "ur5_blocks"])
def test_every_link_and_frame_composes_to_its_pinocchio_pose(name):
    scene = load_scene(name)
    tf = SceneTf(scene)
    rng = np.random.default_rng(3)
    q = scene.lower + rng.random(scene.nq) * np.minimum(scene.upper - scene.lower, 6.0)
    q = np.where(np.isfinite(q), q, 0.0)
    tree = _tree(tf.static_message(), tf.message(q, scene.initial_state, 5))
    ck = Checker(scene)
    links = urdf_info(scene.spec.robot.urdf).links
    for link in links:
        assert _close(_in_world(tree, link), ck.frame_pose(link, q)), link
    for t in scene.spec.robot.tool_frames:
        assert _close(_in_world(tree, t.name), ck.frame_pose(t.name, q)), t.name
    for f in scene.frames:
        assert _close(_in_world(tree, f), ck.frame_pose(f, q)), f
    # every transform carries the state's stamp
    assert {(t.header.stamp.sec, t.header.stamp.nanosec) for t in tf.message(q, None, 5).transforms} == {(0, 5)}


def test_a_held_object_hangs_from_the_hand_and_moves_with_it():
    scene = load_scene("panda_blocks")
    tf = SceneTf(scene)
    ck = Checker(scene)
    q = scene.start_q.copy()
    held = ck.reparent(scene.initial_state, q, "block_c", "panda_hand_tcp")
    tree = _tree(tf.static_message(), tf.message(q, held, 0))
    assert tree["block_c"][0] == "panda_hand_tcp"
    q2 = q.copy()
    q2[0] += 0.4
    tree2 = _tree(tf.static_message(), tf.message(q2, held, 0))
    moved = _in_world(tree2, "block_c")
    assert _close(moved, ck.frame_pose("block_c", q2, held))
    assert np.linalg.norm(moved.translation - _in_world(tree, "block_c").translation) > 0.05


def test_the_publisher_keeps_to_its_rate_of_stamps_and_sends_a_reparent_at_once():
    import rclpy
    from tf2_msgs.msg import TFMessage

    from tmkit_ros.tf import TF_QOS, TF_TOPIC, TfPublisher

    scene = load_scene("panda_blocks")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("tmkit_test_tf_rate", context=ctx)
    got: list = []
    node.create_subscription(TFMessage, TF_TOPIC, got.append, TF_QOS)
    try:
        tf = TfPublisher(node, scene, rate=50.0)  # one per 20 ms of stamps
        q = scene.start_q
        for k in range(24):  # 92 ms of a 250 Hz stream
            tf.publish(q, 1_000_000_000 + k * 4_000_000)
        held = Checker(scene).reparent(scene.initial_state, q, "block_c", "panda_hand_tcp")
        tf.set_state(held)
        tf.publish(q, 1_000_000_000 + 24 * 4_000_000)  # 16 ms after the last one sent: out at once
        executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        deadline = 200
        while len(got) < 6 and deadline:
            executor.spin_once(timeout_sec=0.1)
            deadline -= 1
        stamps = [m.transforms[0].header.stamp.nanosec for m in got]
        assert stamps == [0, 20_000_000, 40_000_000, 60_000_000, 80_000_000, 96_000_000]
        assert {t.header.frame_id for t in got[-1].transforms if t.child_frame_id == "block_c"} == {"panda_hand_tcp"}
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
