"""System tests of the recorder: a plan execution published by one process, recorded by
another over real DDS, read back with rosbags and rebuilt into a plan with bag2plan."""

from __future__ import annotations

import itertools
import json
import re
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from ament_index_python import get_package_share_directory
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from sysproc import bag_joint_states as joint_states
from sysproc import expect_line, finish, proc_cmd, proc_env, published, start

from tmkit_executor import bag as bags
from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent, TaskMotionPlan
from tmkit_planner import planfile as pf
from tmkit_planner.planfile.start import start_header
from tmkit_ros import planmsg

pytestmark = pytest.mark.system

TOPICS = ["/joint_states", "/tmkit/action", "/tmkit/reparent", "/tmkit/plan", "/tmkit/check"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One recorded execution (MCAP, recorder node process, plan latched before it started)."""
    tmp = tmp_path_factory.mktemp("rec")
    dump, bag = tmp / "published", tmp / "bag"
    pub = start(proc_cmd("rec_publisher", dump, "--rate", 500))
    expect_line(pub, "ready")  # the latched plan is out before the recorder exists
    rec = start(proc_cmd("rec_recorder", "--ros-args", "-p", f"output:={bag}", "-p", "discovery_period:=0.2"))
    try:
        # the publisher ends once the recorder acknowledged every sample; SIGINT drains them to the bag
        rc, err = finish(pub, None, timeout=60)
        assert rc == 0, err
        rc, log = finish(rec)
        assert rc == 0, log
    finally:
        for p in (pub, rec):
            if p.poll() is None:
                p.kill()
    return dump, bag, log


def test_every_published_message_is_recorded(run):
    dump, bag, log = run
    counts = published(dump)
    assert counts["/joint_states"] > 1000 and counts["/tmkit/check"] > 0
    info = bags.bag_info(bag)
    assert info.complete and info.storage == "mcap"
    assert info.counts() == counts
    assert "/joint_states" in log and "total" in log  # per-topic counts logged at shutdown


def test_joint_states_are_the_published_values(run):
    dump, bag, _ = run
    pos, stamps = joint_states(bag)
    np.testing.assert_array_equal(pos, np.load(dump / "positions.npy"))
    np.testing.assert_array_equal(stamps, np.load(dump / "stamps.npy"))


def test_custom_messages_decode_to_the_published_values(run):
    dump, bag, _ = run
    plan = pf.parse_file(dump / "plan.tmp")
    msgs: dict[str, list] = {t: [] for t in TOPICS[1:]}
    types = {
        "/tmkit/action": ActionEvent,
        "/tmkit/reparent": Reparent,
        "/tmkit/plan": TaskMotionPlan,
        "/tmkit/check": CheckReport,
    }
    for m in bags.read_messages(bag, msgs):
        msgs[m.topic].append(deserialize_message(m.data, types[m.topic]))
    # the transient-local plan, published before the recorder started, is in the bag
    (plan_msg,) = msgs["/tmkit/plan"]
    assert planmsg.msg_to_plan(plan_msg) == plan
    assert [(e.op_index, e.action, e.status) for e in msgs["/tmkit/action"]] == [
        (0, "PICK-UP block_a", ActionEvent.STARTED),
        (0, "PICK-UP block_a", ActionEvent.FINISHED),
        (4, "STACK block_a block_b", ActionEvent.STARTED),
        (4, "STACK block_a block_b", ActionEvent.FINISHED),
    ]
    assert [(r.op_index, r.frame, r.new_parent) for r in msgs["/tmkit/reparent"]] == [
        (2, "block_a", "panda_hand_tcp"),
        (6, "block_a", "block_b"),
    ]
    assert all(c.ok and c.min_distance == 0.05 for c in msgs["/tmkit/check"])


def test_bag_carries_definitions_hashes_and_qos(run):
    _, bag, _ = run
    with Reader(bag) as r:
        conns = {c.topic: c for c in r.connections}
        assert set(conns) == set(TOPICS)
        for c in conns.values():
            pkg, _, name = c.msgtype.split("/")
            rosidl = json.loads((Path(get_package_share_directory(pkg)) / "msg" / f"{name}.json").read_text())
            assert c.digest == rosidl["type_hashes"][0]["hash_string"]
            assert c.msgdef.data.startswith(
                (Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg").read_text().rstrip("\n")
            )
        assert conns["/tmkit/plan"].ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
        assert conns["/joint_states"].ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
    with AnyReader([bag]) as r:  # types from the bag alone
        conn = next(c for c in r.connections if c.topic == "/tmkit/reparent")
        first = r.deserialize(next(r.messages(connections=[conn]))[2], conn.msgtype)
        assert first.frame == "block_a"


def test_bag2plan_gives_back_the_executed_plan(run, tmp_path):
    dump, bag, _ = run
    sent = pf.parse_file(dump / "plan.tmp")
    out = tmp_path / "rebuilt.tmp"
    cp = subprocess.run(
        ["tmkit", "bag2plan", str(bag), "-o", str(out)], env=proc_env(), capture_output=True, text=True, timeout=60
    )
    assert cp.returncode == 0, cp.stderr
    headed = pf.parse_file(out)
    pos, _ = joint_states(bag)
    # a start header over every recorded joint (the finger too) at the first recorded state
    header = start_header(headed)
    assert header is not None and list(header.values()) == pos[0].tolist()
    got = pf.Plan(headed.ops[1:])
    assert got.summary() == sent.summary() and headed.summary().ops == sent.summary().ops  # the header: no op
    assert [op for op in got if not isinstance(op, pf.MotionPlan)] == [
        op for op in sent if not isinstance(op, pf.MotionPlan)
    ]
    assert [type(op) for op in got] == [type(op) for op in sent]
    for g, s in zip(got, sent, strict=True):
        if isinstance(g, pf.MotionPlan):
            assert g.variables == s.variables  # the finger never moved, so it is left out
            assert g.waypoints.shape == s.waypoints.shape
            np.testing.assert_allclose(g.waypoints, s.waypoints, atol=1e-4)
    # every recorded state lies within the tolerance of the rebuilt path
    motions = np.vstack([m.waypoints for m in got.motion_plans])
    arm = pos[:, :7]
    dev = np.min([bags.segment_deviation(arm, a, b) for a, b in itertools.pairwise(motions)], axis=0)
    assert dev.max() <= 1e-4 + 1e-12


def test_bag_info_command(run):
    dump, bag, _ = run
    cp = subprocess.run(
        ["tmkit", "bag", "info", "--json", str(bag)], env=proc_env(), capture_output=True, text=True, timeout=60
    )
    assert cp.returncode == 0, cp.stderr
    info = json.loads(cp.stdout)
    assert {t["name"]: t["count"] for t in info["topics"]} == published(dump)
    # the duration is the span of the receive times (how fast they arrived depends on the machine's load)
    recv = [m.timestamp_ns for m in bags.read_messages(bag)]
    assert info["duration_s"] == pytest.approx((max(recv) - min(recv)) / 1e9, abs=1e-9) and info["duration_s"] > 0
    assert info["storage"] == "mcap" and info["size_bytes"] > 0
    text = subprocess.run(
        ["tmkit", "bag", "info", str(bag)], env=proc_env(), capture_output=True, text=True, timeout=60
    ).stdout
    assert "tmkit_msgs/msg/TaskMotionPlan" in text and "reliable/transient_local" in text


def test_messages_a_publisher_overwrote_are_counted_as_lost(tmp_path):
    """A keep-last publisher overwrites what a recorder starved of CPU has not acknowledged: the
    recorder cannot have those, but it says how many it never got (gaps in the publisher's sequence
    numbers), and what it recorded plus what it reports lost is what was published."""
    dump, bag = tmp_path / "published", tmp_path / "bag"
    pub = start(proc_cmd("rec_publisher", dump, "--rate", 500, "--depth", 5))
    rec = None
    try:
        expect_line(pub, "ready")
        rec = start(proc_cmd("rec_recorder", "--ros-args", "-p", f"output:={bag}", "-p", "discovery_period:=0.2"))
        expect_line(pub, "published 250", timeout=60)  # the recorder is subscribed and taking
        rec.send_signal(signal.SIGSTOP)  # a recorder that gets no CPU at all
        try:
            expect_line(pub, "published 1000", timeout=60)  # 1.5 s of states, 5 kept
        finally:
            rec.send_signal(signal.SIGCONT)
        rc, err = finish(pub, None, timeout=60)
        assert rc == 0, err
        rc, log = finish(rec)
        assert rc == 0, log
    finally:
        for p in (pub, rec):
            if p is not None and p.poll() is None:
                p.kill()
    sent = published(dump)["/joint_states"]
    info = bags.bag_info(bag)
    recorded = info.counts()["/joint_states"]
    lost = [int(n) for n in re.findall(r"/joint_states: (\d+) messages of \S+ never reached the recorder", log)]
    assert len(lost) == 1, log
    # (DDS buffers part of what was sent meanwhile in the transport, so fewer than 745 are lost)
    assert lost[0] > 0 and recorded + lost[0] == sent, (recorded, lost, sent)
    # the bag says so too (its publishers record, shown by `tmkit bag info`)
    (states,) = [t for t in info.topics if t.name == "/joint_states"]
    assert [(p.messages, p.lost) for p in states.publishers] == [(recorded, lost[0])]
