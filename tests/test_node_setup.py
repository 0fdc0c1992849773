"""Node setup over real DDS: parameters (read-only where they cannot change, integers for
floats), robot_description, a second joint_states publisher, late reparents in the monitor."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from sysproc import Ros, proc_env, start_exec_node, start_tmkit, stop_proc

from tmkit_msgs.msg import Reparent
from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene
from tmkit_ros.interfaces import WORLD_QOS

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tmkit_planner" / "test" / "data"
TMKIT = shutil.which("tmkit")


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_setup")
    yield r
    r.close()


def _set(ros: Ros, node: str, name: str, value) -> tuple[bool, str]:
    cli = ros.node.create_client(SetParameters, f"/{node}/set_parameters")
    try:
        assert cli.wait_for_service(timeout_sec=20), f"no /{node}/set_parameters"
        v = ParameterValue()
        if isinstance(value, bool):
            v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
        elif isinstance(value, int):
            v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
        elif isinstance(value, float):
            v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
        else:
            v.type, v.string_value = ParameterType.PARAMETER_STRING, value
        fut = cli.call_async(SetParameters.Request(parameters=[ParameterMsg(name=name, value=v)]))
        ros.wait_for(fut.done, 20, f"set {name}")
        r = fut.result().results[0]
        return r.successful, r.reason
    finally:
        ros.node.destroy_client(cli)


def test_executor_parameters_robot_description_and_a_second_joint_states_source(ros, tmp_path):
    got: list[String] = []
    ros.node.create_subscription(String, "/robot_description", got.append, WORLD_QOS)
    ex = start_exec_node("-p", "scene:=panda_blocks", "-p", "rate:=250", "-p", "idle_rate:=20")  # an integer rate
    # any publisher's stream (stream_source:='*', quoted for YAML): two at once are a conflict
    # (the default, the executor's stream only, ignores the second: tests/test_world_trust.py)
    any_source = ("-p", "stream_source:='*'")
    mon = start_tmkit(
        "node", "monitor", "--ros-args", "-p", "summary_period:=0.2", *any_source, stdout=subprocess.DEVNULL
    )
    try:
        ros.wait_for(lambda: got, 30, "robot_description")
        urdf = got[-1].data
        uris = [u.split('"')[0] for u in urdf.split('filename="')[1:]]
        assert uris and all(u.startswith("file://") and os.path.isfile(u[len("file://") :]) for u in uris)
        assert "<robot" in urdf and "panda_joint1" in urdf
        # safety settings cannot be changed by any peer; run-time ones can, integers for floats too
        for name, value in [
            ("check_resolution", 1.0),
            ("allow_unchecked", True),
            ("jump_tolerance", 0.5),
            ("scene", "ur5_blocks"),
        ]:
            ok, reason = _set(ros, "tmkit_executor", name, value)
            assert not ok and "read-only" in reason.lower(), (name, reason)
        assert _set(ros, "tmkit_executor", "rate", 300) == (True, "")
        assert _set(ros, "tmkit_monitor", "pose_tolerance", 1.0)[0] is False

        # a second joint_states publisher, with a colliding state: reported as two sources, not as collisions
        scene = load_scene("panda_blocks")
        chk = Checker(scene)
        q = scene.start_q.copy()
        q[1], q[3] = 1.6, -0.3  # the arm reaches down through the table
        assert not chk.is_valid(q, scene.initial_state)
        ros.wait_publishers("/joint_states", 1)
        with ros.side_publisher(JointState, "/joint_states") as pub:  # a node of the test's own
            ros.wait_for(
                lambda: mon.poll() is None and ros.node.count_subscribers("/joint_states") >= 2, 30, "the monitor"
            )
            # the monitor has judged the executor's idle states (its running summary counts them)
            # before the second source starts: else the second one's first state is all it has
            # heard, one source, and judged as the robot's
            ros.wait_for(
                lambda: any(c.op_index == -1 and c.states_checked > 0 for c in ros.rec.checks),
                45,
                "the monitor's summary of the executor's idle states",
            )
            ros.clear()
            # a burst shorter than the monitor's 1 s window: the conflict lasts while both are heard,
            # and ends (the second source judged alone) once the executor is silent for the window,
            # which a loaded machine can make it while a longer stream goes on
            m = JointState(name=list(scene.joint_names), position=[float(x) for x in q])
            for _ in range(10):
                m.header.stamp = ros.node.get_clock().now().to_msg()
                pub.publish(m)
                time.sleep(0.02)
            ros.wait_for(
                lambda: any("publishers on /joint_states" in " ".join(c.violations) for c in ros.rec.checks),
                30,
                "the monitor's report of two sources",
            )
            reports = [v for c in ros.rec.checks for v in c.violations]
            two = [v for v in reports if "publishers on /joint_states" in v]
            assert two and "/tmkit_executor" in two[0] and "/tmkit_test_setup" in two[0], reports
            assert not any("collision" in v for v in reports), reports

        # replay refuses to become a second source while the executor runs
        r = subprocess.run(
            [TMKIT, "replay", str(DATA / "panda_unstack_c.tmp"), "--scene", "panda_blocks"],
            capture_output=True,
            text=True,
            timeout=120,
            env=proc_env(),
        )
        # before streaming, or within a moment when DDS discovery of the executor came late
        assert r.returncode == 3 and "another publisher" in r.stderr, r.stderr
    finally:
        err = stop_proc(ex)
        stop_proc(mon)
    assert "rate 250 Hz" in err


def test_planner_start_parameters_are_read_only(ros):
    p = start_tmkit("node", "planner", "--ros-args", "-p", "timeout:=30", stdout=subprocess.DEVNULL)
    try:
        for name, value in [("scene", "ur5_blocks"), ("semantics", "x.py"), ("output_dir", "/tmp")]:
            ok, reason = _set(ros, "tmkit_planner", name, value)
            assert not ok and "read-only" in reason.lower(), (name, reason)
        assert _set(ros, "tmkit_planner", "timeout", 45) == (True, "")
    finally:
        stop_proc(p)


def test_monitor_applies_a_late_reparent_at_the_configuration_of_its_stamp():
    from tmkit_executor.ros.monitor_node import MonitorNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = MonitorNode("tmkit_test_monitor_inproc", context=ctx)
    try:
        scene = node.scene
        q_a = scene.start_q.copy()
        q_b = q_a.copy()
        q_b[0] += 0.6

        def js(q, t_ns):
            m = JointState(name=list(scene.joint_names), position=[float(x) for x in q])
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
            node._on_joint_state(m, None)

        js(q_a, 1_000_000_000)
        js(q_b, 2_000_000_000)
        r = Reparent(frame="block_c", new_parent=scene.end_effector)  # identity pose: a pose like any other
        r.header.stamp.sec, r.header.stamp.nanosec = 1, 500_000_000  # between the two states, arriving late
        node._on_reparent(r)
        node.finish()  # the states are checked on the monitor's own thread: work through them now
        expected = Checker(scene).reparent(scene.initial_state, q_a, "block_c", scene.end_effector).pose("block_c")
        got = node.state.pose("block_c")
        assert node.state.parent("block_c") == scene.end_effector
        assert np.allclose(got.translation, expected.translation, atol=1e-9)
        wrong = Checker(scene).reparent(scene.initial_state, q_b, "block_c", scene.end_effector).pose("block_c")
        assert not np.allclose(got.translation, wrong.translation, atol=1e-3)
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
