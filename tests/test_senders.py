"""System tests of the sender rule outside the planner and the monitor: ``tmkit world``, the
recorder and ``bag2plan`` next to real forging nodes (rclpy, over DDS), and no event lost
to discovery (a recorder up before the events are sent records the first one)."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from sysproc import expect_line, finish, proc_cmd, published, start, start_exec_node, stop_proc, tmkit_cmd

from tmkit_executor import bag as bags
from tmkit_executor.ros.recorder import Recorder
from tmkit_msgs.msg import ActionEvent, Reparent
from tmkit_planner import planfile
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldState
from tmkit_ros.interfaces import EVENT_QOS, EVENT_WRITER_QOS, WORLD_QOS
from tmkit_ros.worldmsg import WorldStateMsg, world_to_msg

pytestmark = pytest.mark.system


def _run(*args: object, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(tmkit_cmd(*args), capture_output=True, text=True, timeout=timeout)


# --------------------------------------------------------------------------- tmkit world
def _latched_world(ctx, name: str, world: WorldState):
    """A node ``name`` that published ``world`` once on /tmkit/world, latched as the executor does."""
    node = rclpy.create_node(name, context=ctx)
    node.create_publisher(WorldStateMsg, "/tmkit/world", WORLD_QOS).publish(world_to_msg(world))
    return node


def test_tmkit_world_takes_the_world_only_from_its_source_and_validates_it():
    scene = load_scene("panda_blocks")
    w0 = WorldState.initial(scene)
    # a forger: a newer, well-formed world with block_b lifted by 0.3 m; a world with a NaN joint
    i_b = w0.frames.index("block_b")
    poses = list(w0.poses)
    poses[i_b] = (*poses[i_b][:2], poses[i_b][2] + 0.3, *poses[i_b][3:])
    forged = dataclasses.replace(w0, version=10**15, poses=tuple(poses))
    positions = list(w0.positions)
    positions[2] = math.nan
    nan_world = dataclasses.replace(w0, version=2, positions=tuple(positions))
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    nodes = [_latched_world(ctx, "tmkit_world_forger", forged), _latched_world(ctx, "tmkit_test_nan_world", nan_world)]
    ex = None
    try:
        # no executor: the others' worlds are not taken, and they are named (the wait is the
        # command's deadline, long enough for discovery on a loaded machine)
        r = _run("world", "--json", "--wait", "20")
        assert r.returncode == 2 and not r.stdout, r.stdout + r.stderr
        assert "no world from /tmkit_executor" in r.stderr and "/tmkit_world_forger" in r.stderr, r.stderr
        # told to follow the node of the NaN world: refused, with the reason
        r = _run("world", "--json", "--world-source", "tmkit_test_nan_world", "--wait", "60")
        assert r.returncode == 2 and not r.stdout, r.stdout + r.stderr
        assert "refused the world (version 2) of /tmkit_test_nan_world: joint panda_joint3 is not finite" in r.stderr
        # the executor's world is printed, not the forger's newer one
        ex = start_exec_node("-p", "scene:=panda_blocks", "-p", "idle_rate:=0.0", "-p", "marker_rate:=0.0")
        r = _run("world", "--json", "--wait", "60")
        assert r.returncode == 0, r.stderr
        w = json.loads(r.stdout)
        assert w["version"] == 1 and w["scene"] == "panda_blocks"
        expected = w0.to_dict()["frames"]
        assert w["frames"]["block_b"]["pose"] == pytest.approx(expected["block_b"]["pose"], abs=1e-9)
        for line in r.stderr.splitlines():  # what it heard of others, if anything, names them
            if "ignored" in line:
                assert "/tmkit_world_forger" in line and "not /tmkit_executor" in line, line
    finally:
        if ex is not None:
            stop_proc(ex)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


# --------------------------------------------------------------------------- bags
class _Forger:
    """A node ``tmkit_test_forger`` publishing a joint state on /joint_states every 20 ms."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("tmkit_test_forger", context=self.context)
        self.pub = self.node.create_publisher(JointState, "/joint_states", 10)
        names = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1"]
        self.msg = JointState(name=names, position=[0.3] * len(names))
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self.stop.is_set():
            self.pub.publish(self.msg)
            self.stop.wait(0.02)

    def delivered(self, timeout: float = 60) -> None:
        """Once the recorder is matched, one more state published and acknowledged (so it is recorded)."""
        deadline = time.monotonic() + timeout
        while self.pub.get_subscription_count() < 1:
            assert time.monotonic() < deadline, "the recorder never subscribed to the forger's /joint_states"
            time.sleep(0.02)
        self.pub.publish(self.msg)
        assert self.pub.wait_for_all_acked(rclpy.duration.Duration(seconds=timeout))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _record_with_forger(tmp, name: str, *record_args: str):
    """Record rec_publisher's execution while the forger publishes /joint_states; (dump, bag)."""
    dump, bag = tmp / f"{name}_published", tmp / f"{name}_bag"
    forger = _Forger()
    pub = start(proc_cmd("rec_publisher", dump, "--rate", 500))
    rec = None
    try:
        expect_line(pub, "ready")
        rec = start(tmkit_cmd("record", "-o", bag, *record_args))
        expect_line(rec, "recording", contains=True)
        forger.delivered()
        rc, err = finish(pub, None, timeout=120)  # ends once the recorder acknowledged every sample
        assert rc == 0, err
        rc, err = finish(rec)
        assert rc == 0, err
    finally:
        forger.close()
        for p in (pub, rec):
            if p is not None and p.poll() is None:
                p.kill()
    return dump, bag


def test_a_bag_names_its_publishers_and_bag2plan_refuses_a_mix(tmp_path):
    dump, bag = _record_with_forger(tmp_path, "all")
    info = bags.bag_info(bag)
    js = next(t for t in info.topics if t.name == "/joint_states")
    senders = {p.node: p.messages for p in js.senders()}
    assert set(senders) == {"/rec_test_publisher", "/tmkit_test_forger"}, js.publishers
    assert senders["/rec_test_publisher"] == published(dump)["/joint_states"] and senders["/tmkit_test_forger"] > 0
    assert js.count == sum(senders.values())
    r = _run("bag", "info", bag)
    assert r.returncode == 0 and "SEVERAL PUBLISHERS" in r.stdout and "/tmkit_test_forger" in r.stdout, r.stdout
    assert json.loads(_run("bag", "info", "--json", bag).stdout)["topics"][0]["publishers"] is not None
    r = _run("bag2plan", bag, "-o", tmp_path / "mixed.tmp")
    assert r.returncode == 1 and not (tmp_path / "mixed.tmp").exists()
    assert "/joint_states holds the messages of 2 publishers" in r.stderr, r.stderr
    assert "/rec_test_publisher" in r.stderr and "/tmkit_test_forger" in r.stderr

    # told which source: the forger's states are counted as ignored, and the plan comes back
    dump, bag = _record_with_forger(tmp_path, "kept", "--world-source", "/rec_test_publisher")
    js = next(t for t in bags.bag_info(bag).topics if t.name == "/joint_states")
    assert [p.node for p in js.senders()] == ["/rec_test_publisher"]
    assert js.count == published(dump)["/joint_states"]
    assert any(p.node == "/tmkit_test_forger" and p.ignored > 0 and p.messages == 0 for p in js.publishers)
    out = tmp_path / "back.tmp"
    r = _run("bag2plan", bag, "-o", out)
    assert r.returncode == 0, r.stderr
    want = planfile.parse_file(dump / "plan.tmp")
    assert [a.text for a in planfile.parse_file(out).actions] == [a.text for a in want.actions]


# --------------------------------------------------------------------------- no event lost to discovery
def test_events_sent_before_the_recorder_matched_are_recorded_and_older_ones_are_not(tmp_path):
    """A publisher that appears after the recorder started sends its first event at once (the
    recorder cannot have subscribed yet): it is recorded.  Events sent before the recorder
    started are not, though the writer keeps them for late joiners."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("tmkit_test_events", context=ctx)
    spin = SingleThreadedExecutor(context=ctx)
    spin.add_node(node)
    bag = tmp_path / "bag"
    try:
        reparent = node.create_publisher(Reparent, "/tmkit/reparent", EVENT_WRITER_QOS)
        reparent.publish(Reparent(frame="before", new_parent="x", op_index=0))
        with Recorder(bag, topics=["/tmkit/reparent", "/tmkit/action"]) as rec:
            action = node.create_publisher(ActionEvent, "/tmkit/action", EVENT_WRITER_QOS)
            action.publish(ActionEvent(action="MOVE turn", op_index=0))  # before any match
            reparent.publish(Reparent(frame="after", new_parent="x", op_index=1))
            deadline = time.monotonic() + 60
            while rec.counts().get("/tmkit/action", 0) < 1 or rec.counts().get("/tmkit/reparent", 0) < 1:
                assert time.monotonic() < deadline, rec.counts()
                time.sleep(0.02)
            # a volatile reader (EVENT_QOS: the monitor's) matches the transient-local writer and gets no past event
            late: list = []
            node.create_subscription(ActionEvent, "/tmkit/action", late.append, EVENT_QOS)
            while action.get_subscription_count() < 2:
                assert time.monotonic() < deadline
                spin.spin_once(timeout_sec=0.02)
            action.publish(ActionEvent(action="PAUSE", op_index=1))
            while not late:
                assert time.monotonic() < deadline
                spin.spin_once(timeout_sec=0.02)
            assert [m.action for m in late] == ["PAUSE"]
            while rec.counts().get("/tmkit/action", 0) < 2:
                assert time.monotonic() < deadline
                time.sleep(0.02)
    finally:
        spin.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    actions = [deserialize_message(m.data, ActionEvent).action for m in bags.read_messages(bag, ["/tmkit/action"])]
    frames = [deserialize_message(m.data, Reparent).frame for m in bags.read_messages(bag, ["/tmkit/reparent"])]
    assert actions == ["MOVE turn", "PAUSE"]
    assert frames == ["after"]


PLAN = """a MOVE turn
m panda_joint1 panda_joint2 panda_joint3 panda_joint4 panda_joint5 panda_joint6 panda_joint7
p 0.0 -0.785 0.0 -2.356 0.0 1.571 0.785
p 0.1 -0.6 0.0 -2.2 0.0 1.6 0.785
a PAUSE
"""


def test_a_recorder_up_before_a_replay_records_its_first_action(tmp_path):
    plan, bag, back = tmp_path / "p.tmp", tmp_path / "bag", tmp_path / "back.tmp"
    plan.write_text(PLAN)
    rec = start(tmkit_cmd("record", "-o", bag))
    try:
        expect_line(rec, "recording", contains=True)
        r = _run("replay", plan, "--scene", "panda_blocks", "--rate", "500", timeout=180)
        assert r.returncode == 0, r.stdout + r.stderr
        rc, err = finish(rec)
        assert rc == 0, err
    finally:
        if rec.poll() is None:
            rec.kill()
    actions = [deserialize_message(m.data, ActionEvent) for m in bags.read_messages(bag, ["/tmkit/action"])]
    assert [(a.action, a.status) for a in actions][:1] == [("MOVE turn", ActionEvent.STARTED)], actions
    r = _run("bag2plan", bag, "-o", back)
    assert r.returncode == 0, r.stderr
    assert [a.text for a in planfile.parse_file(back).actions] == ["MOVE turn", "PAUSE"]
