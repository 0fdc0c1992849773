"""Unit tests of bagio: definitions, hashes, writing and reading both storages, crash recovery.

No DDS here: messages are serialized with ``rclpy.serialization`` (the same CDR bytes a
raw subscription hands over) and bags are read back with ``rosbags``.
"""

from __future__ import annotations

import functools
import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest
from ament_index_python import get_package_share_directory
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import JointState

from tmkit_executor import bag as bagio
from tmkit_executor.bag.reader import _typestore, decode_cdr
from tmkit_msgs.msg import ActionEvent, PlanOp, TaskMotionPlan

T0 = 1_700_000_000_000_000_000
LATCHED = bagio.make_qos(history=1, depth=1, reliability=1, durability=1)
VOLATILE = bagio.make_qos(reliability=2, durability=2)


@functools.cache
def js(i: int) -> bytes:
    """A serialized JointState; cached because Fast CDR leaves padding bytes uninitialized."""
    return serialize_message(JointState(name=["a", "b"], position=[i * 0.001, -1.0]))


@pytest.fixture(scope="module")
def defs() -> bagio.MessageDefinitions:
    return bagio.MessageDefinitions()


def test_definition_is_rosbag2_ros2msg_with_dependencies(defs):
    text = defs.definition("tmkit_msgs/msg/TaskMotionPlan")
    own = (Path(get_package_share_directory("tmkit_msgs")) / "msg" / "TaskMotionPlan.msg").read_text()
    assert text.startswith(own.rstrip("\n") + "\n" + "=" * 80 + "\nMSG: ")
    blocks = text.split("=" * 80 + "\n")[1:]
    names = [b.splitlines()[0] for b in blocks]
    assert names == [f"MSG: {t}" for t in defs.dependencies("tmkit_msgs/msg/TaskMotionPlan")]
    assert set(names) == {
        "MSG: std_msgs/msg/Header",
        "MSG: builtin_interfaces/msg/Time",
        "MSG: tmkit_msgs/msg/PlanOp",
        "MSG: trajectory_msgs/msg/JointTrajectory",
        "MSG: trajectory_msgs/msg/JointTrajectoryPoint",
        "MSG: builtin_interfaces/msg/Duration",
        # world_poses: the world the plan was made for
        "MSG: geometry_msgs/msg/Pose",
        "MSG: geometry_msgs/msg/Point",
        "MSG: geometry_msgs/msg/Quaternion",
    }
    # a reader that only has the bag (rosbags) can build the type from it
    store = get_typestore(Stores.EMPTY)
    types = {}
    for block in [f"MSG: tmkit_msgs/msg/TaskMotionPlan\n{own}", *blocks]:
        head, body = block.split("\n", 1)
        types.update(get_types_from_msg(body, head[5:]))
    store.register(types)
    assert "tmkit_msgs/msg/PlanOp" in store.fielddefs


@pytest.mark.parametrize(
    "msgtype",
    [
        "sensor_msgs/msg/JointState",
        "tmkit_msgs/msg/Reparent",
        "tmkit_msgs/msg/TaskMotionPlan",
        "visualization_msgs/msg/MarkerArray",
    ],
)
def test_type_hash_matches_rosidl(defs, msgtype):
    pkg, _, name = msgtype.split("/")
    js_file = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.json"
    expected = json.loads(js_file.read_text())["type_hashes"][0]["hash_string"]
    assert defs.type_hash(msgtype) == expected
    defs.register(msgtype)
    assert defs.typestore().hash_rihs01(msgtype) == expected


def test_unknown_type_is_a_clear_error(defs):
    with pytest.raises(bagio.BagError, match=r"no_such_pkg/msg/Nope\.msg"):
        defs.definition("no_such_pkg/msg/Nope")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_write_and_read_back(tmp_path, storage):
    path = tmp_path / "bag"
    with bagio.BagWriter(path, storage) as bag:
        a = bag.add_topic(bagio.TopicSpec("/joint_states", "sensor_msgs/msg/JointState", (VOLATILE,)))
        p = bag.add_topic(bagio.TopicSpec("/tmkit/plan", "tmkit_msgs/msg/TaskMotionPlan", (LATCHED,)))
        bag.add_topic(bagio.TopicSpec("/tmkit/check", "tmkit_msgs/msg/CheckReport"))
        for i in range(500):
            bag.write(a, T0 + i * 1_000_000, js(i))
        plan = TaskMotionPlan(ops=[PlanOp(type=PlanOp.ACTION, action="PICK-UP a")])
        bag.write(p, T0 + 5, serialize_message(plan))
    info = bagio.bag_info(path)
    assert info.complete and info.storage == storage and info.version == 9
    assert info.counts() == {"/joint_states": 500, "/tmkit/plan": 1, "/tmkit/check": 0}
    assert info.duration_s == pytest.approx(0.499)
    assert all(t.has_definition for t in info.topics)
    assert {t.name: t.qos for t in info.topics}["/tmkit/plan"] == "reliable/transient_local"
    msgs = list(bagio.read_messages(path, ["/joint_states"]))
    assert [m.timestamp_ns for m in msgs] == [T0 + i * 1_000_000 for i in range(500)]
    assert all(m.data == js(i) for i, m in enumerate(msgs))  # stored as given, byte for byte
    assert list(deserialize_message(msgs[7].data, JointState).position) == [0.007, -1.0]
    # rosbags alone (types from the bag's own definitions) reads the custom message
    with AnyReader([path]) as r:
        conn = next(c for c in r.connections if c.topic == "/tmkit/plan")
        ((_, _, raw),) = list(r.messages(connections=[conn]))
        assert r.deserialize(raw, conn.msgtype).ops[0].action == "PICK-UP a"
        assert conn.digest.startswith("RIHS01_")
        assert conn.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_read_decoded_matches_rclpy_without_ros(tmp_path, storage):
    """Decoding with the bag's own definitions (rosbags) gives the fields rclpy gives,
    padded Fast CDR buffers (empty velocity/effort) included."""
    path = tmp_path / "bag"
    state = serialize_message(JointState(name=["a", "b", "c"], position=[0.5, -1.0, 2.0]))
    plan = TaskMotionPlan(ops=[PlanOp(type=PlanOp.ACTION, action="PICK-UP a")])
    plan.header.stamp.sec, plan.header.stamp.nanosec = 7, 11
    with bagio.BagWriter(path, storage) as bag:
        a = bag.add_topic(bagio.TopicSpec("/joint_states", "sensor_msgs/msg/JointState"))
        p = bag.add_topic(bagio.TopicSpec("/tmkit/plan", "tmkit_msgs/msg/TaskMotionPlan"))
        bag.write(a, T0, state)
        bag.write(p, T0 + 1, serialize_message(plan))
    got = list(bagio.read_decoded(path))
    assert [m.topic for m, _ in got] == ["/joint_states", "/tmkit/plan"]
    (m0, j), (_, pl) = got
    ref = deserialize_message(m0.data, JointState)
    assert list(j.name) == list(ref.name) == ["a", "b", "c"]
    assert j.position.tolist() == list(ref.position) == [0.5, -1.0, 2.0]
    assert len(j.velocity) == len(j.effort) == 0
    assert pl.ops[0].action == "PICK-UP a" and pl.ops[0].type == PlanOp.ACTION
    assert (pl.header.stamp.sec, pl.header.stamp.nanosec) == (7, 11)
    assert list(bagio.read_decoded(path, ["/nothing"])) == []


def test_topic_stored_without_definition_is_decoded_from_installed_msg_files():
    conn = SimpleNamespace(topic="/tmkit/action", msgtype="tmkit_msgs/msg/ActionEvent", msgdef=None)
    store = _typestore([conn], bagio.MessageDefinitions())
    ev = ActionEvent(op_index=3, action="PUT a", status=ActionEvent.FINISHED)
    got = decode_cdr(store, serialize_message(ev), "tmkit_msgs/msg/ActionEvent")
    assert (got.op_index, got.action, got.status) == (3, "PUT a", ActionEvent.FINISHED)
    missing = SimpleNamespace(topic="/x", msgtype="no_such_pkg/msg/Nope", msgdef=None)
    with pytest.raises(bagio.BagError, match=r"no_such_pkg/msg/Nope\.msg"):
        _typestore([missing], bagio.MessageDefinitions())


def test_decode_rejects_bytes_that_are_not_cdr():
    store = get_typestore(Stores.ROS2_JAZZY)
    with pytest.raises(bagio.BagError, match="not a CDR message"):
        decode_cdr(store, b"\x07\x07\x00\x00", "sensor_msgs/msg/JointState")
    with pytest.raises(bagio.BagError, match="cannot decode"):
        decode_cdr(store, js(3)[:20], "sensor_msgs/msg/JointState")


def test_existing_output_needs_overwrite(tmp_path):
    bagio.BagWriter(tmp_path / "bag").close()
    with pytest.raises(bagio.BagError, match=r"exists already.*--overwrite"):
        bagio.BagWriter(tmp_path / "bag")
    bagio.BagWriter(tmp_path / "bag", overwrite=True).close()
    (tmp_path / "notabag").mkdir()
    (tmp_path / "notabag" / "precious.txt").write_text("x")
    with pytest.raises(bagio.BagError, match="not a rosbag2 directory"):
        bagio.BagWriter(tmp_path / "notabag", overwrite=True)
    with pytest.raises(bagio.BagError, match="unknown storage"):
        bagio.BagWriter(tmp_path / "other", "rosbag1")


def _crashed_recording(path: Path, storage: str, flushed: int, unflushed: int) -> None:
    """A recorder that flushed after ``flushed`` messages and then died."""
    rec = bagio.BagRecorder(path, storage, flush_period=3600)
    tid = rec.add_topic(bagio.TopicSpec("/joint_states", "sensor_msgs/msg/JointState"))
    for i in range(flushed):
        rec.put(tid, T0 + i, js(i))
    assert rec.flush()  # what the periodic flush does
    snapshot = path.parent / (path.name + ".at_flush")
    shutil.copytree(path, snapshot)  # the files as a SIGKILL right now would leave them
    for i in range(flushed, flushed + unflushed):
        rec.put(tid, T0 + i, js(i))
    rec.abort()
    shutil.rmtree(path)
    snapshot.rename(path)


def test_killed_mcap_opens_as_is_and_recovery_keeps_flushed_messages(tmp_path):
    path = tmp_path / "bag"
    _crashed_recording(path, "mcap", 3000, 100)
    assert bagio.is_incomplete(path)
    with Reader(path) as r:  # plain rosbags, as the kill left it
        assert sum(1 for _ in r.messages()) == 3000
    assert [m.data for m in bagio.read_messages(path)] == [js(i) for i in range(3000)]
    report = bagio.recover_bag(path)
    assert report.was_incomplete and report.counts == {"/joint_states": 3000}
    info = bagio.bag_info(path)
    assert info.complete and info.counts() == {"/joint_states": 3000}
    msgs = list(bagio.read_messages(path))
    assert all(m.data == js(i) for i, m in enumerate(msgs))
    with Reader(path) as r:  # plain rosbags
        assert r.message_count == 3000
    assert not bagio.recover_bag(path).was_incomplete  # idempotent


def test_mcap_cut_inside_a_chunk_keeps_the_complete_chunks(tmp_path):
    path = tmp_path / "bag"
    rec = bagio.BagRecorder(path, "mcap", flush_period=3600)
    tid = rec.add_topic(bagio.TopicSpec("/joint_states", "sensor_msgs/msg/JointState"))
    for chunk in range(3):
        for i in range(chunk * 1000, chunk * 1000 + 1000):
            rec.put(tid, T0 + i, js(i))
        assert rec.flush()
    rec.abort()
    mcap = path / "bag.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) - 20_000])  # a torn write in the last chunk
    report = bagio.recover_bag(path)
    assert report.counts == {"/joint_states": 2000} and report.dropped_bytes > 0
    assert [m.data for m in bagio.read_messages(path)] == [js(i) for i in range(2000)]


def test_killed_sqlite3_is_readable_and_recovery_rebuilds_metadata(tmp_path):
    path = tmp_path / "bag"
    _crashed_recording(path, "sqlite3", 2000, 50)
    assert bagio.is_incomplete(path)
    with Reader(path) as r:  # readable as it is, up to the last commit
        assert sum(1 for _ in r.messages()) == 2000
    report = bagio.recover_bag(path)
    assert report.counts == {"/joint_states": 2000}
    info = bagio.bag_info(path)
    assert info.complete and info.message_count == 2000 and info.duration_s == pytest.approx(1999e-9)


def test_recorder_thread_writes_in_order_and_summarizes(tmp_path):
    rec = bagio.BagRecorder(tmp_path / "bag", flush_period=0.05)
    a = rec.add_topic(bagio.TopicSpec("/joint_states", "sensor_msgs/msg/JointState"))
    b = rec.add_topic(bagio.TopicSpec("/tmkit/action", "tmkit_msgs/msg/ActionEvent"))
    for i in range(2000):
        rec.put_item((a, T0 + i, js(i)))
        if i % 100 == 0:
            rec.put(b, T0 + i, serialize_message(ActionEvent(op_index=i)))
    summary = rec.close()
    assert summary.counts == {"/joint_states": 2000, "/tmkit/action": 20}
    assert summary.total == 2020 and summary.bytes > 0
    assert "total" in summary.lines()[-1]
    events = [
        deserialize_message(m.data, ActionEvent).op_index
        for m in bagio.read_messages(tmp_path / "bag", ["/tmkit/action"])
    ]
    assert events == list(range(0, 2000, 100))


def test_rclpy_reads_padded_empty_arrays():
    # the reason bag2plan decodes with rclpy: Fast CDR pads empty velocity/effort arrays
    raw = serialize_message(JointState(name=["a"], position=[1.0]))
    assert list(deserialize_message(raw, JointState).position) == [1.0]
