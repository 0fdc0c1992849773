"""The one home of names, QoS, stamps and the CheckReport builder."""

from __future__ import annotations

import math

import pytest
from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from tmkit_ros import interfaces as ifc


def test_names_are_relative_so_a_namespace_gives_a_separate_stack():
    names = [getattr(ifc, n) for n in ifc.__all__ if n.endswith(("_TOPIC", "_SERVICE", "_ACTION"))]
    assert len(names) == len(set(names)) >= 10
    assert all(n and not n.startswith("/") for n in names), names


def test_latched_topics_are_transient_local_and_streams_reliable():
    for qos in (ifc.PLAN_QOS, ifc.WORLD_QOS, ifc.LATCHED_QOS):
        assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL and qos.depth == 1
        assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert ifc.EVENT_QOS.reliability == ReliabilityPolicy.RELIABLE and ifc.EVENT_QOS.depth == 1000
    assert ifc.JOINT_STATE_QOS.reliability == ReliabilityPolicy.RELIABLE and ifc.JOINT_STATE_QOS.depth == 100
    assert ifc.EVENT_QOS.durability != DurabilityPolicy.TRANSIENT_LOCAL


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 1_797_196_359_396_647_669])
def test_stamps_round_trip_in_whole_nanoseconds(ns):
    t = ifc.ns_to_stamp(ns)
    assert 0 <= t.nanosec < 1_000_000_000
    assert ifc.stamp_to_ns(t) == ns


def test_check_report_fills_missing_indices_and_distances():
    r = ifc.check_report(False, ["a", 3], stamp_ns=2_500_000_000)
    assert (r.ok, r.op_index, r.waypoint_index) == (False, -1, -1)
    assert r.violations == ["a", "3"] and math.isnan(r.min_distance)
    assert (r.header.stamp.sec, r.header.stamp.nanosec, r.header.frame_id) == (2, 500_000_000, "world")
    r = ifc.check_report(
        True,
        stamp=Time(sec=7),
        frame_id="",
        op_index=2,
        waypoint_index=0,
        time=1.5,
        min_distance=0.01,
        states_checked=9,
    )
    assert (r.op_index, r.waypoint_index, r.time, r.states_checked) == (2, 0, 1.5, 9)
    assert r.min_distance == pytest.approx(0.01) and r.header.stamp.sec == 7 and r.header.frame_id == ""
    assert math.isnan(ifc.check_report(True, min_distance=math.inf).min_distance)
