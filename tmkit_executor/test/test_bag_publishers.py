"""The publishers a bag names (``tmkit.publishers``): bag_info lists them, a kill and a
recovery keep them, and readers of an execution refuse a topic several nodes published on."""

from __future__ import annotations

import json

import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from tmkit_executor import bag as bags
from tmkit_executor.bag import PUBLISHERS_KEY, BagError, BagWriter, TopicSpec


def _bag(path, publishers: dict | None, storage: str = "mcap", close: bool = True):
    w = BagWriter(path, storage)
    js = w.add_topic(TopicSpec("/joint_states", "sensor_msgs/msg/JointState"))
    t = 1_700_000_000_000_000_000
    for k in range(5):
        m = JointState(name=["a"], position=[0.1 * k])
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t + k * 1000, 1_000_000_000)
        w.write(js, t + k * 1000, serialize_message(m))
    if publishers is not None:
        w.set_custom(PUBLISHERS_KEY, json.dumps(publishers))
    if close:
        w.close()
    else:
        w.flush(metadata=True)
        w.abort()


def _pub(node: str, n: int, ignored: int = 0) -> dict:
    return {"node": node, "gid": "01.02", "messages": n, "ignored": ignored}


def test_bag_info_lists_the_publishers_of_each_topic(tmp_path):
    _bag(tmp_path / "b", {"/joint_states": [_pub("/tmkit_executor", 3), _pub("/forger", 2)]})
    info = bags.bag_info(tmp_path / "b")
    (t,) = info.topics
    assert [(p.node, p.messages) for p in t.senders()] == [("/tmkit_executor", 3), ("/forger", 2)]
    text = info.format()
    assert "from /tmkit_executor (3 msgs), /forger (2 msgs)  SEVERAL PUBLISHERS" in text
    assert info.to_dict()["topics"][0]["publishers"][1]["node"] == "/forger"
    with pytest.raises(BagError, match=r"/joint_states holds the messages of 2 publishers: /tmkit_executor \(3"):
        bags.read_execution(tmp_path / "b")
    with pytest.raises(BagError, match="tmkit record --stream-source NODE"):
        bags.bag_to_plan(tmp_path / "b")


def test_one_publisher_and_ignored_ones_are_no_mix(tmp_path):
    _bag(tmp_path / "b", {"/joint_states": [_pub("/tmkit_executor", 5), _pub("/forger", 0, ignored=7)]})
    (t,) = bags.bag_info(tmp_path / "b").topics
    assert [p.node for p in t.senders()] == ["/tmkit_executor"]
    assert "/forger (0 msgs, 7 ignored)" in bags.bag_info(tmp_path / "b").format()
    assert len(bags.read_execution(tmp_path / "b").samples.times) == 5


def test_a_bag_that_does_not_say_is_read_as_before(tmp_path):
    _bag(tmp_path / "b", None)
    info = bags.bag_info(tmp_path / "b")
    assert info.topics[0].publishers is None and "Publishers:        not recorded in this bag" in info.format()
    assert len(bags.read_execution(tmp_path / "b").samples.times) == 5


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_killed_recording_keeps_its_publishers_through_recovery(tmp_path, storage):
    _bag(tmp_path / "b", {"/joint_states": [_pub("/a", 3), _pub("/b", 2)]}, storage, close=False)
    assert bags.is_incomplete(tmp_path / "b")
    bags.recover_bag(tmp_path / "b")
    assert not bags.is_incomplete(tmp_path / "b")
    with pytest.raises(BagError, match="2 publishers"):
        bags.read_execution(tmp_path / "b")
