"""System test: the executor's own stream keeps the clock it is given (use_sim_time).

A /clock at a quarter of real time, published by the test (no sim), paces the stream; the
states are stamped a period of that clock apart, and the plan's seconds take four times as
long on the wall."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from rosgraph_msgs.msg import Clock
from sysproc import Ros, start_exec_node, stop_proc

from tmkit_msgs.action import ExecutePlan
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system


@pytest.fixture
def ros():
    r = Ros("tmkit_test_stream_clock")
    yield r
    r.close()


def test_the_executor_streams_at_the_pace_of_the_clock_it_is_given(ros):
    """Its own mode under use_sim_time: a /clock at a quarter of real time (published here)
    paces the stream; the states are stamped a period of that clock apart."""
    stop = threading.Event()
    pub = ros.node.create_publisher(Clock, "/clock", 10)
    t0 = time.time_ns()

    def tick() -> None:
        sim = t0
        while not stop.is_set():
            sim += 1_000_000  # 1 ms of its time every 4 ms of the wall's
            m = Clock()
            m.clock.sec, m.clock.nanosec = divmod(sim, 10**9)
            pub.publish(m)
            stop.wait(0.004)

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    ex = start_exec_node(
        "-p",
        "scene:=panda_blocks",
        "-p",
        "use_sim_time:=true",
        "-p",
        "rate:=100.0",
        "-p",
        "idle_rate:=0.0",
        "-p",
        "marker_rate:=0.0",
        "-p",
        "publish_tf:=false",
    )
    try:
        scene = load_scene("panda_blocks")
        here = scene.group_values(scene.start_q)
        there = here.copy()
        there[0] += 0.05
        text = (
            "m "
            + " ".join(scene.group)
            + "\n"
            + "\n".join("p " + " ".join(repr(float(x)) for x in q) for q in (here, there))
        )
        ros.clear()
        w0 = time.monotonic()
        res = ros.result(ros.send_goal(ExecutePlan.Goal(plan_file=text), timeout=30), timeout=240)
        wall = time.monotonic() - w0
        assert res.status == GoalStatus.STATUS_SUCCEEDED, res.result.message
        stamps = sorted(s for s, _, _ in ros.rec.joint_states)
        assert len(stamps) >= 3 and set(np.diff(stamps).tolist()) == {10_000_000}  # 100 Hz of its clock
        # the plan's seconds are the clock's: at a quarter of real time they take four times as long
        assert wall >= 3.5 * float(res.result.report.time)
    finally:
        stop_proc(ex)
        stop.set()
        thread.join(timeout=5)
