"""System tests of the live view's ROS side and page server: a namespace over real DDS, and the viser scene.

A publisher process-equivalent (its own rclpy context, so its own DDS participant)
publishes into ``/r1`` and into the root namespace; the view node in ``/r1``
must follow only ``/r1``.  The page server must bind loopback and serve the
bundled client.
"""

from __future__ import annotations

import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from tmkit_executor.ros.live_view import ViewNode
from tmkit_executor.view.model import ViewModel
from tmkit_executor.view.viewer import Viewer
from tmkit_planner import planfile
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system

PLAN = Path(__file__).resolve().parents[1] / "tmkit_executor" / "test" / "data" / "sussman_planned.tmp"


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


def _until(pred, what: str, spin, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        spin()


@pytest.mark.timeout(120)
def test_view_node_follows_its_namespace_only(scene):
    from sensor_msgs.msg import JointState

    from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent, TaskMotionPlan
    from tmkit_ros.interfaces import EVENT_QOS, JOINT_STATE_QOS, PLAN_QOS
    from tmkit_ros.planmsg import plan_to_msg

    model = ViewModel(scene)
    vctx, pctx = rclpy.Context(), rclpy.Context()
    rclpy.init(context=vctx)
    rclpy.init(context=pctx)
    try:
        view = ViewNode(model, context=vctx, namespace="/r1")
        pub_node = rclpy.create_node("fake_system", context=pctx)
        js_r1 = pub_node.create_publisher(JointState, "/r1/joint_states", JOINT_STATE_QOS)
        js_root = pub_node.create_publisher(JointState, "/joint_states", JOINT_STATE_QOS)
        act = pub_node.create_publisher(ActionEvent, "/r1/tmkit/action", EVENT_QOS)
        rep = pub_node.create_publisher(Reparent, "/r1/tmkit/reparent", EVENT_QOS)
        chk = pub_node.create_publisher(CheckReport, "/r1/tmkit/check", EVENT_QOS)
        plan_pub = pub_node.create_publisher(TaskMotionPlan, "/r1/tmkit/plan", PLAN_QOS)
        ex = SingleThreadedExecutor(context=vctx)
        ex.add_node(view)
        assert view.resolve_topic_name("joint_states") == "/r1/joint_states"

        def spin() -> None:
            ex.spin_once(timeout_sec=0.05)
            view.pump()

        # the plan (transient local) is there for the view even though it was published first
        plan = planfile.parse_file(PLAN)
        plan_pub.publish(plan_to_msg(plan))
        _until(lambda: model.schedule is not None, "the plan", spin)
        assert len(model.snapshot().paths) == sum(isinstance(op, planfile.MotionPlan) for op in plan.ops)

        _until(
            lambda: (
                js_r1.get_subscription_count() >= 1
                and act.get_subscription_count() >= 1
                and rep.get_subscription_count() >= 1
                and chk.get_subscription_count() >= 1
            ),
            "the view's subscriptions",
            spin,
        )
        names = list(scene.joint_names)
        q_r1 = scene.start_q.copy()
        q_r1[0] = 0.7
        q_root = scene.start_q.copy()
        q_root[0] = -0.9
        act.publish(ActionEvent(op_index=0, action="UNSTACK block_c block_a", status=ActionEvent.STARTED))

        def publish_states() -> None:
            js_root.publish(JointState(name=names, position=q_root.tolist()))
            js_r1.publish(JointState(name=names, position=q_r1.tolist()))
            spin()

        _until(lambda: model.snapshot().q[0] == 0.7, "the /r1 joint state", publish_states)
        for _ in range(20):
            publish_states()
        assert model.snapshot().q[0] == 0.7  # never the root namespace's
        assert model.snapshot().action == "UNSTACK block_c block_a"

        r = Reparent(op_index=2, frame="block_c", new_parent="panda_hand_tcp")
        r.pose.position.z = 0.05
        r.pose.orientation.w = 1.0
        rep.publish(r)
        _until(lambda: model.snapshot().state.parent("block_c") == "panda_hand_tcp", "the reparent", spin)
        assert model.snapshot().state.poses[model.snapshot().state.index("block_c")][2] == pytest.approx(0.05)

        chk.publish(CheckReport(ok=False, op_index=3, violations=["collision block_c <-> table"]))
        _until(lambda: model.snapshot().bad_bodies == {"block_c", "table"}, "the check report", spin)
        assert view.stats.received >= 1 and "/r1/joint_states" in view.status_line()
    finally:
        rclpy.try_shutdown(context=vctx)
        rclpy.try_shutdown(context=pctx)


@pytest.mark.timeout(120)
def test_page_server_binds_loopback_and_marks_violations(scene):
    model = ViewModel(scene)
    viewer = Viewer(model, port=0)
    try:
        assert viewer.server.get_host() == "127.0.0.1"
        assert viewer.url == f"http://127.0.0.1:{viewer.port}/"
        with urllib.request.urlopen(viewer.url, timeout=10) as r:
            page = r.read()
        assert r.status == 200 and b"<html" in page[:200].lower()
        hand = [i for i, g in enumerate(viewer.poser.geometries) if g.link == "panda_hand"]
        assert hand
        model.set_check(False, ["collision panda_hand <-> block_b"])
        assert viewer.draw()
        for i, g in enumerate(viewer.poser.geometries):
            body = viewer.robot[i]
            assert body.red.visible == (g.link == "panda_hand")
            assert body.handle.visible == (g.link != "panda_hand")
        assert tuple(viewer.objects["block_b"].handle.color) == (230, 40, 40)
        assert tuple(viewer.objects["block_a"].handle.color) != (230, 40, 40)
        model.set_check(True, [])
        assert viewer.draw()
        assert not any(b.red.visible for b in viewer.robot)
        assert not viewer.draw()  # nothing changed: nothing sent
        # robot bodies follow the configuration
        q = scene.start_q.copy()
        q[0] += 0.5
        model.set_q(q)
        viewer.draw()
        pos = np.array(viewer.robot[hand[0]].handle.position)
        np.testing.assert_allclose(pos, viewer.poser.robot_poses(q)[hand[0]][0], atol=1e-6)
    finally:
        viewer.stop()
