"""System tests of the recorder's other faces and endings: the in-process Recorder with
sqlite3, `tmkit record` stopped by SIGINT mid-run, and a recorder killed with SIGKILL."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest
from sysproc import bag_joint_states as joint_states
from sysproc import expect_line, finish, proc_cmd, proc_env, published, start

from tmkit_executor import bag as bags
from tmkit_executor.ros.recorder import Recorder

pytestmark = pytest.mark.system

RATE = 500


def test_in_process_recorder_with_sqlite3(tmp_path):
    dump, bag = tmp_path / "published", tmp_path / "bag"
    pub = start(proc_cmd("rec_publisher", dump, "--rate", RATE, "--segment-steps", 60))
    try:
        expect_line(pub, "ready")
        with Recorder(bag, storage="sqlite3") as rec:
            assert rec.wait_for_topics(["/joint_states", "/tmkit/plan", "/tmkit/action"], timeout=20)
            rc, err = finish(pub, None, timeout=60)
            assert rc == 0, err
            # every sample was acknowledged before the publisher ended: wait until the recorder took them all
            want = published(dump)
            deadline = time.monotonic() + 20
            while rec.counts() != want and time.monotonic() < deadline:
                time.sleep(0.02)
        assert rec.summary is not None and rec.summary.counts == published(dump)
    finally:
        if pub.poll() is None:
            pub.kill()
    info = bags.bag_info(bag)
    assert info.storage == "sqlite3" and info.complete and info.counts() == published(dump)
    assert (bag / "bag.db3").is_file()
    pos, _ = joint_states(bag)
    np.testing.assert_array_equal(pos, np.load(dump / "positions.npy"))


def _recorded_prefix(bag, dump) -> int:
    """The recorded JointStates are exactly the first n published ones; returns n."""
    pos, _ = joint_states(bag)
    sent = np.load(dump / "positions.npy")
    assert 0 < len(pos) <= len(sent)
    np.testing.assert_array_equal(pos, sent[: len(pos)])
    return len(pos)


def test_sigint_mid_run_leaves_a_complete_bag(tmp_path):
    dump, bag = tmp_path / "published", tmp_path / "bag"
    pub = start(proc_cmd("rec_publisher", dump, "--rate", RATE, "--repeat", 20, "--ack-every", 250))
    rec = start(["tmkit", "record", "-o", str(bag), "--discovery-period", "0.2"])
    try:
        expect_line(pub, "subscribed")
        expect_line(pub, "acked 750", timeout=120)  # the recorder has received 750 states (1.5 s at 500 Hz)
        rc, err = finish(rec, signal.SIGINT)
        assert rc == 0, err
        assert "/joint_states" in err and "total" in err
    finally:
        finish(pub, signal.SIGTERM)
    info = bags.bag_info(bag)
    assert info.complete and info.counts()["/tmkit/plan"] == 1
    n = _recorded_prefix(bag, dump)
    assert n >= 750  # every state it had acknowledged before the signal
    # a second recording into the same directory is refused unless --overwrite
    cp = subprocess.run(
        ["tmkit", "record", "-o", str(bag), "-d", "0.1"], env=proc_env(), capture_output=True, text=True, timeout=60
    )
    assert cp.returncode == 2 and "exists already" in cp.stderr and "--overwrite" in cp.stderr


def _on_disk(bag, scratch) -> int:
    """JointStates a recorder has made crash-safe so far: a copy of the bag as it is on disk
    now, recovered (only what was flushed survives), counted."""
    copy = scratch / f"copy{len(list(scratch.iterdir()))}"
    shutil.copytree(bag, copy)
    bags.recover_bag(copy)
    return bags.bag_info(copy).counts().get("/joint_states", 0)


#: JointStates acknowledged by the recorder and flushed to disk before it is killed
BEFORE_KILL = 500


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_sigkill_leaves_a_bag_that_opens_as_is(tmp_path, storage):
    """Checked against what was published and acknowledged before the kill, however fast the
    machine: the kill comes only once the recorder acknowledged BEFORE_KILL states and they
    are on disk (events, not a time)."""
    dump, bag, scratch = tmp_path / "published", tmp_path / "bag", tmp_path / "scratch"
    scratch.mkdir()
    pub = start(proc_cmd("rec_publisher", dump, "--rate", RATE, "--repeat", 20, "--ack-every", BEFORE_KILL))
    rec = start(
        proc_cmd(
            "rec_recorder",
            "--ros-args",
            "-p",
            f"output:={bag}",
            "-p",
            f"storage:={storage}",
            "-p",
            "flush_period:=0.25",
            "-p",
            "discovery_period:=0.2",
        )
    )
    try:
        expect_line(pub, "subscribed")
        expect_line(pub, f"acked {BEFORE_KILL}", timeout=120)  # the recorder has them
        deadline = time.monotonic() + 120
        flushed = 0
        while flushed < BEFORE_KILL:  # and has flushed them (its flush period, however slow)
            assert time.monotonic() < deadline, f"the recorder flushed {flushed} of {BEFORE_KILL} acknowledged states"
            time.sleep(0.1)
            flushed = _on_disk(bag, scratch)
        rec.kill()
        rec.wait(timeout=10)
    finally:
        finish(pub, signal.SIGTERM)
    sent = published(dump)["/joint_states"]
    acked = [n for n, _t in json.loads((dump / "acked.json").read_text())]
    assert acked and acked[0] == BEFORE_KILL
    assert bags.is_incomplete(bag)
    from rosbags.rosbag2 import Reader

    with Reader(bag) as r:  # plain rosbags, the bag exactly as the kill left it
        as_is = sum(1 for c, _, _ in r.messages() if c.topic == "/joint_states")
    # what was flushed before the kill survives it, in order, and nothing else is in it
    assert flushed <= as_is == _recorded_prefix(bag, dump) <= sent
    cp = subprocess.run(
        ["tmkit", "bag", "recover", str(bag)], env=proc_env(), capture_output=True, text=True, timeout=60
    )
    assert cp.returncode == 0, cp.stderr
    assert "was incomplete" in cp.stdout
    info = bags.bag_info(bag)
    assert info.complete and info.counts()["/tmkit/plan"] == 1
    assert flushed <= as_is <= _recorded_prefix(bag, dump) <= sent


def test_record_says_when_it_records_and_picks_up_later_topics(tmp_path):
    dump, bag, ready = tmp_path / "published", tmp_path / "bag", tmp_path / "ready"
    rec = start(["tmkit", "record", "-o", str(bag), "--ready-file", str(ready)])
    try:
        line = rec.stdout.readline()
        assert line.startswith(f"recording {bag} (mcap): /joint_states /tmkit/*"), line + rec.stderr.read()
        assert ready.is_file()
        # the publisher starts only now; it waits until the recorder has subscribed
        pub = start(proc_cmd("rec_publisher", dump, "--rate", RATE, "--segment-steps", 30))
        # the publisher ends once every sample was acknowledged; SIGINT drains them to the bag
        rc, err = finish(pub, None, timeout=120)
        assert rc == 0, err
        rc, err = finish(rec, signal.SIGINT)
        assert rc == 0, err
    finally:
        if rec.poll() is None:
            rec.kill()
    info = bags.bag_info(bag)
    assert info.complete and info.counts() == published(dump)
