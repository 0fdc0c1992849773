"""System tests of the recorder's other faces and endings: the in-process Recorder with
sqlite3, `tmkit record` stopped by SIGINT mid-run, and a recorder killed with SIGKILL."""

from __future__ import annotations

import signal
import subprocess
import time

import numpy as np
import pytest
from sysproc import bag_joint_states as joint_states
from sysproc import expect_line, finish, proc_cmd, proc_env, published, start

from tmkit_executor import bag as bags
from tmkit_executor.ros.recorder_node import Recorder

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
    pub = start(proc_cmd("rec_publisher", dump, "--rate", RATE, "--repeat", 20))
    rec = start(["tmkit", "record", "-o", str(bag), "--discovery-period", "0.2"])
    try:
        expect_line(pub, "subscribed")
        expect_line(pub, f"published {int(1.5 * RATE)}")  # 1.5 s of states at 500 Hz are out
        rc, err = finish(rec, signal.SIGINT)
        assert rc == 0, err
        assert "/joint_states" in err and "total" in err
    finally:
        finish(pub, signal.SIGTERM)
    info = bags.bag_info(bag)
    assert info.complete and info.counts()["/tmkit/plan"] == 1
    n = _recorded_prefix(bag, dump)
    assert n > 300  # about 1.5 s at 500 Hz
    # a second recording into the same directory is refused unless --overwrite
    cp = subprocess.run(
        ["tmkit", "record", "-o", str(bag), "-d", "0.1"], env=proc_env(), capture_output=True, text=True, timeout=60
    )
    assert cp.returncode == 2 and "exists already" in cp.stderr and "--overwrite" in cp.stderr


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_sigkill_leaves_a_bag_that_opens_as_is(tmp_path, storage):
    dump, bag = tmp_path / "published", tmp_path / "bag"
    pub = start(proc_cmd("rec_publisher", dump, "--rate", RATE, "--repeat", 20))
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
        expect_line(pub, f"published {2 * RATE}")  # 2 s of states at 500 Hz are out
        rec.kill()
        rec.wait(timeout=10)
    finally:
        finish(pub, signal.SIGTERM)
    assert bags.is_incomplete(bag)
    from rosbags.rosbag2 import Reader

    with Reader(bag) as r:  # plain rosbags, the bag exactly as the kill left it
        as_is = sum(1 for c, _, _ in r.messages() if c.topic == "/joint_states")
    assert _recorded_prefix(bag, dump) == as_is > 500
    cp = subprocess.run(
        ["tmkit", "bag", "recover", str(bag)], env=proc_env(), capture_output=True, text=True, timeout=60
    )
    assert cp.returncode == 0, cp.stderr
    assert "was incomplete" in cp.stdout
    info = bags.bag_info(bag)
    assert info.complete and info.counts()["/tmkit/plan"] == 1
    n = _recorded_prefix(bag, dump)
    assert n > 500  # 2 s at 500 Hz, less at most the last flush period and start-up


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
