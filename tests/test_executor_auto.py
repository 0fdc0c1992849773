"""System test: with auto_execute the executor (a separate process) executes the plan
latched on /tmkit/plan, and draws the scene on /tmkit/scene_markers."""

from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sysproc import Ros, start_exec_node, stop_proc
from visualization_msgs.msg import Marker, MarkerArray

from tmkit_msgs.msg import ActionEvent, TaskMotionPlan
from tmkit_planner import planfile
from tmkit_planner.scene import load_scene
from tmkit_ros import planmsg

pytestmark = pytest.mark.system

DATA = Path(__file__).resolve().parents[1] / "tmkit_planner" / "test" / "data"
PROCS = Path(__file__).resolve().parent / "procs"


@pytest.fixture
def ros():
    r = Ros("tmkit_test_auto")
    yield r
    r.close()


def test_auto_execute_runs_plans_from_the_plan_topic_and_draws_the_scene(ros):
    scene = load_scene("panda_blocks")
    plan = planfile.parse_file(DATA / "panda_unstack_c.tmp")
    markers: list[MarkerArray] = []
    ros.node.create_subscription(MarkerArray, "/tmkit/scene_markers", markers.append, 10)
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    pub = ros.node.create_publisher(TaskMotionPlan, "/tmkit/plan", qos)
    pub.publish(planmsg.plan_to_msg(plan))  # published before the executor starts: transient local
    ros.clear()
    p = start_exec_node(
        "-p", "scene:=panda_blocks", "-p", "rate:=1000.0", "-p", "auto_execute:=true", "-p", "marker_rate:=20.0"
    )
    try:
        ros.wait_for(
            lambda: any(a.status == ActionEvent.FINISHED for a in ros.rec.actions),
            40,
            "the auto-executed plan to finish",
        )
        ros.wait_for(lambda: len(markers) >= 2, 5, "scene markers")
        m = [x for x in markers[-1].markers if x.action == Marker.ADD]
        assert sorted(x.text for x in m) == sorted(n for n, f in scene.frames.items() if f.geometry)
        assert all(x.type == Marker.CUBE and x.header.frame_id == "world" for x in m)
        c = next(x for x in m if x.text == "block_c")
        assert (round(c.color.g, 2), c.color.a) == (0.7, 1.0)
        # block_c was placed on the table by the plan: its marker is where the scene graph says
        assert [r.new_parent for r in ros.rec.reparents] == ["panda_hand_tcp", "table"]
        assert len(ros.rec.joint_states) > 1000
    finally:
        err = stop_proc(p)
    assert "executing plan from /tmkit/plan" in err
