"""System test: ``tmkit replay`` streams a plan file; a recorder and the monitor (separate
process) watch it: waypoints on their ticks, stable joint names, events between the right
motions, no violations."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest
from sysproc import Ros

from tmkit_msgs.msg import ActionEvent
from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.planfile import MotionPlan, Reparent
from tmkit_planner.scene import load_scene
from tmkit_planner.trajectory.limits import joint_limits
from tmkit_planner.trajectory.timing import time_waypoints

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[1]
PLAN = ROOT / "tmkit_planner" / "test" / "data" / "panda_unstack_c.tmp"
RATE = 500.0


@pytest.fixture
def ros():
    r = Ros("tmkit_test_replay")
    yield r
    r.close()


def test_replayed_plan_streams_every_waypoint_at_its_time(ros, spawn):
    scene = load_scene("panda_blocks")
    plan = planfile.parse_file(PLAN)
    mon = spawn(
        "mon_node",
        "--ros-args",
        "-p",
        "scene:=panda_blocks",
        "-p",
        "summary_period:=0.5",
        "-p",
        "world_source:=/tmkit_replay",  # the replay's stream and world, no executor's
    )
    ros.wait_publishers("/tmkit/check")  # the monitor is up
    rep = spawn(
        "exec_replay",
        str(PLAN),
        "--scene",
        "panda_blocks",
        "--rate",
        str(RATE),
        "--wait-subscribers",
        "2",
        "--wait-timeout",
        "20",
    )
    out, err = rep.communicate(timeout=60)
    assert rep.returncode == 0, err
    assert "states streamed" in out and "no violation" in out

    # expected: one tick per 1/RATE; each motion starts on the tick after the previous one,
    # its ticks the controller-rule interpolation of its waypoints timed under the URDF limits
    expected: list[tuple[int, int, np.ndarray, np.ndarray]] = []  # (op, tick, idx, values)
    tick = 0
    bounds: dict[int, tuple[int, int]] = {}
    for i, op in enumerate(plan.ops):
        if isinstance(op, MotionPlan):
            idx = scene.variable_indices(op.variables)
            it = time_waypoints(op.waypoints, joint_limits(scene, op.variables)).interpolation()
            m = int(np.ceil(it.duration * RATE - 1e-9)) + 1
            for k in range(m):
                expected.append((i, tick + k, idx, it.sample(min(k / RATE, it.duration))[0]))
            bounds[i] = (tick, tick + m - 1)
            tick += m
    n_ticks = tick
    ros.wait_for(lambda: len(ros.rec.joint_states) >= n_ticks and len(ros.rec.actions) >= 2, 10, "the whole stream")

    js = ros.rec.joint_states
    assert len(js) == n_ticks, "exactly one JointState per tick (replay publishes no idle states)"
    assert {names for _, names, _ in js} == {scene.joint_names}
    t0 = js[0][0]
    ticks = [round((s - t0) * RATE / 1e9) for s, _, _ in js]
    assert ticks == list(range(n_ticks)), "stamps are k / rate after the first, in order, none lost"
    assert all(abs((s - t0) - k * 1e9 / RATE) <= 1 for (s, _, _), k in zip(js, ticks, strict=True))
    pos = np.array([p for _, _, p in js])
    for op, k, idx, w in expected:
        assert np.allclose(pos[k, idx], w, atol=1e-12), f"op {op}: tick {k} is not the interpolation"
    for i, (a, b) in bounds.items():  # each motion starts and ends exactly at its waypoints
        idx = scene.variable_indices(plan.ops[i].variables)
        assert np.array_equal(pos[a, idx], plan.ops[i].waypoints[0])
        assert np.array_equal(pos[b, idx], plan.ops[i].waypoints[-1])

    # reparents between the right motions, with the scene graph's pose
    stamp = lambda k: t0 + round(k * 1e9 / RATE)  # noqa: E731
    reps = ros.rec.reparents
    assert [(r.op_index, r.frame, r.new_parent) for r in reps] == [
        (i, op.frame, op.new_parent) for i, op in enumerate(plan.ops) if isinstance(op, Reparent)
    ]
    ck = Checker(scene)
    st = scene.initial_state
    for r in reps:
        before, after = bounds[r.op_index - 1], bounds[r.op_index + 1]
        t = r.header.stamp.sec * 1_000_000_000 + r.header.stamp.nanosec
        assert stamp(before[1]) <= t < stamp(after[0])
        st = ck.reparent(st, pos[before[1]], r.frame, r.new_parent)
        want = st.poses[st.index(r.frame)]
        got = (
            r.pose.position.x,
            r.pose.position.y,
            r.pose.position.z,
            r.pose.orientation.x,
            r.pose.orientation.y,
            r.pose.orientation.z,
            r.pose.orientation.w,
        )
        assert np.allclose(got, want, atol=1e-9)
    acts = ros.rec.actions
    assert [(a.op_index, a.status) for a in acts] == [(0, ActionEvent.STARTED), (0, ActionEvent.FINISHED)]
    assert acts[0].action == "unstack block_c block_a"
    ns_ = lambda s: s.sec * 1_000_000_000 + s.nanosec  # noqa: E731
    assert ns_(acts[0].header.stamp) <= t0 and ns_(acts[1].header.stamp) >= js[-1][0]

    # the monitor checked the whole stream and found nothing
    ros.wait_for(
        lambda: any(
            c.states_checked + c.states_skipped >= n_ticks and c.op_index == -1 and c.ok for c in ros.rec.checks
        ),
        10,
        "the monitor's summary",
    )
    assert all(c.ok for c in ros.rec.checks), [c.violations for c in ros.rec.checks if not c.ok]
    mon.send_signal(signal.SIGINT)
    _, merr = mon.communicate(timeout=15)
    # every state judged: checked, or skipped inside a span certified while behind
    assert f" 0 violations (0 invalid states) of {n_ticks} received" in merr, merr
    assert " 0 not checked, 0 left at stop, 0 lost before arrival" in merr, merr
