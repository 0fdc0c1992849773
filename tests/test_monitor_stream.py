"""System test: the monitor (a separate process) catches a collision in a stream that a
test publisher (another process) produces, at the right state, with the held object
tracked through the reparent it receives; unknown joint names are reported once."""

from __future__ import annotations

import importlib.util
import json
import signal
from pathlib import Path

import pytest
from sysproc import Ros, expect_line, ns

from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system

DATA = Path(__file__).resolve().parents[1] / "tmkit_planner" / "test" / "data"
PROCS = Path(__file__).resolve().parent / "procs"
RATE = 500.0
#: the stream these tests judge is the test publisher's (no executor runs)
SOURCE = ("-p", "stream_source:=/test_stream_publisher")


def _counts(err: str) -> dict:
    """The counts the monitor logged as it stopped."""
    line = next(x for x in reversed(err.splitlines()) if x.startswith("monitor counts: "))
    return json.loads(line.removeprefix("monitor counts: "))


def _publisher_module():
    spec = importlib.util.spec_from_file_location("mon_stream_publisher", PROCS / "mon_stream_publisher.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def ros():
    r = Ros("tmkit_test_monitor")
    yield r
    r.close()


def test_monitor_catches_a_carried_block_hitting_the_table(ros, spawn):
    plan_path = DATA / "panda_carry_into_table.tmp"
    scene = load_scene("panda_blocks")
    qs, reparents = _publisher_module().states(scene, planfile.parse_file(plan_path))
    # where the first invalid state is, with the block attached after the reparent
    ck = Checker(scene)
    st = scene.initial_state
    first_bad = None
    for k, q in enumerate(qs):
        if not ck.is_valid(q, st):
            first_bad = k
            break
        if k in reparents:
            st = ck.reparent(st, q, *reparents[k])
    assert first_bad is not None and first_bad > min(reparents)

    mon = spawn("mon_node", "--ros-args", *SOURCE, "-p", "scene:=panda_blocks", "-p", "summary_period:=0.5")
    ros.wait_publishers("/tmkit/check")
    pub = spawn("mon_stream_publisher", plan_path, RATE, 2)  # the monitor and this test's recorder
    base = int(expect_line(pub, "base ", prefix=True).split()[1])
    expect_line(pub, "done", 120, prefix=True)  # after the whole stream
    assert pub.wait(timeout=20) == 0
    ros.wait_for(
        lambda: any(
            not c.ok and c.states_checked <= len(qs) + 2 and "collision" in " ".join(c.violations)
            for c in ros.rec.checks
        ),
        10,
        "the monitor's violation report",
    )
    bad = [c for c in ros.rec.checks if not c.ok]
    first = bad[0]
    assert ns(first.header.stamp) == base + first_bad * int(1e9 / RATE), "reported at the first colliding state"
    assert first.violations == ["collision table <-> block_c"]
    assert abs(first.time - first_bad / RATE) < 1e-6
    ros.wait_for(
        lambda: any(
            c.states_checked + c.states_skipped >= len(qs) + 2 and not c.ok and c.violations == first.violations
            for c in ros.rec.checks
        ),
        5,
        "a summary counting every state",
    )
    mon.send_signal(signal.SIGINT)
    _, err = mon.communicate(timeout=15)
    assert err.count("bogus_joint") == 1, err  # two messages named it: reported once
    assert "reparent: block_c now under panda_hand_tcp" in err
    counts = _counts(err)  # every state judged: checked, or skipped inside a certified span
    assert counts["received"] == counts["checked"] + counts["skipped"] == len(qs) + 2 and counts["violations"] == 1


def test_a_robot_stream_with_the_executors_reparents_tracks_the_held_block(ros, spawn):
    """Controller mode: the robot streams joint_states (stream_source), the executor
    announces the plan's reparents (world_source); the monitor takes both."""
    plan_path = DATA / "panda_carry_into_table.tmp"
    mon = spawn(
        "mon_node",
        "--ros-args",
        *SOURCE,
        "-p",
        "world_source:=/test_plan_events",
        "-p",
        "scene:=panda_blocks",
        "-p",
        "summary_period:=0.5",
    )
    ros.wait_publishers("/tmkit/check")
    pub = spawn("mon_stream_publisher", plan_path, RATE, 2, 0.004, "test_plan_events")
    expect_line(pub, "base ", prefix=True)
    expect_line(pub, "done", 120, prefix=True)  # after the whole stream
    assert pub.wait(timeout=20) == 0
    # only with the block carried does it hit the table (left on the table, nothing collides)
    ros.wait_for(
        lambda: any(not c.ok and c.violations == ["collision table <-> block_c"] for c in ros.rec.checks),
        10,
        "the carried block's collision",
    )
    mon.send_signal(signal.SIGINT)
    _, err = mon.communicate(timeout=15)
    assert "reparent: block_c now under panda_hand_tcp" in err
    assert "ignoring /tmkit/reparent" not in err and "ignoring tmkit/reparent" not in err, err


def test_monitor_reports_no_violation_for_a_valid_stream(ros, spawn):
    plan_path = DATA / "panda_unstack_c.tmp"
    scene = load_scene("panda_blocks")
    qs, _ = _publisher_module().states(scene, planfile.parse_file(plan_path))
    mon = spawn(
        "mon_node",
        "--ros-args",
        *SOURCE,
        "-p",
        "scene:=panda_blocks",
        "-p",
        "summary_period:=0.3",
        "-p",
        "clearance_rate:=50.0",
    )
    ros.wait_publishers("/tmkit/check")
    pub = spawn("mon_stream_publisher", plan_path, RATE, 2)  # 1 rad/s: within the URDF limits
    assert pub.wait(timeout=30) == 0, pub.stderr.read()
    n = len(qs) + 2
    judged = lambda: any(c.states_checked + c.states_skipped >= n for c in ros.rec.checks)  # noqa: E731
    ros.wait_for(judged, 10, "the monitor's summary")
    assert all(c.ok and not c.violations for c in ros.rec.checks), [c.violations for c in ros.rec.checks if not c.ok]
    last = max(ros.rec.checks, key=lambda c: c.states_checked)
    assert 0 < last.min_distance < 0.2  # the clearance was computed along the way
    mon.send_signal(signal.SIGINT)
    _, err = mon.communicate(timeout=15)
    counts = _counts(err)
    assert counts["received"] == counts["checked"] + counts["skipped"] == n and counts["violations"] == 0, counts
    assert counts["reparents"] == 2 and counts["left"] == counts["lost"] == 0


def test_monitor_catches_a_stream_faster_than_the_robot(ros, spawn):
    plan_path = DATA / "panda_unstack_c.tmp"
    mon = spawn("mon_node", "--ros-args", *SOURCE, "-p", "scene:=panda_blocks", "-p", "summary_period:=0.3")
    ros.wait_publishers("/tmkit/check")
    # 0.02 rad per state at 500 Hz: up to 10 rad/s, above every arm joint's URDF limit
    pub = spawn("mon_stream_publisher", plan_path, RATE, 2, 0.02)
    assert pub.wait(timeout=30) == 0, pub.stderr.read()
    ros.wait_for(
        lambda: any(not c.ok and any(v.startswith("velocity: ") for v in c.violations) for c in ros.rec.checks),
        10,
        "the monitor's velocity violation",
    )
    first = next(c for c in ros.rec.checks if not c.ok)
    assert first.violations[0].startswith("velocity: panda_joint") and "above its limit" in first.violations[0]
    mon.send_signal(signal.SIGINT)
    mon.communicate(timeout=15)
