"""The bag round trip without DDS: a plan streamed as the executor streams it, written with
rosbags, rebuilt by bag2plan, checked, streamed again and rebuilt again.

The states and events are the executor's own schedule (:func:`build_schedule`), stamped as
the stream loop stamps them (tick offsets and event times rounded to whole nanoseconds
separately); rosbags writes them, so the reading side sees what a recorder stores.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer

from tmkit_executor import bag as b2p
from tmkit_executor.bag.definitions import MessageDefinitions
from tmkit_executor.stream import EventKind, build_schedule, tick_offset_ns
from tmkit_planner import planfile as pf
from tmkit_planner.checker import Checker, check_plan_with
from tmkit_planner.planfile.start import start_header, with_start_header
from tmkit_planner.scene import load_scene

DATA = Path(__file__).resolve().parents[2] / "tmkit_planner" / "test" / "data"
BASE_NS = 1_797_000_000_123_456_789  # an arbitrary wall-clock start, not a multiple of the period
RATE = 250.0
ACTION_STATUS = {EventKind.ACTION_STARTED: 0, EventKind.ACTION_FINISHED: 1}


@pytest.fixture(scope="module")
def scene():
    return load_scene("panda_blocks")


@pytest.fixture(scope="module")
def checker(scene):
    return Checker(scene)


def _stamp(store, ns: int):
    Time = store.types["builtin_interfaces/msg/Time"]
    Header = store.types["std_msgs/msg/Header"]
    return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="world")


def write_stream(scene, plan: pf.Plan, path: Path, storage: StoragePlugin, checker) -> int:
    """Write the states and events of ``plan``'s schedule as an executor streams them; the state count."""
    sch = build_schedule(scene, plan, rate=RATE, start_q=scene.start_q, checker=checker)
    defs = MessageDefinitions()
    for t in ("tmkit_msgs/msg/ActionEvent", "tmkit_msgs/msg/Reparent"):
        defs.register(t)
    store = defs.typestore()
    JointState = store.types["sensor_msgs/msg/JointState"]
    ActionEvent = store.types["tmkit_msgs/msg/ActionEvent"]
    ReparentMsg = store.types["tmkit_msgs/msg/Reparent"]
    Pose = store.types["geometry_msgs/msg/Pose"]
    Point = store.types["geometry_msgs/msg/Point"]
    Quat = store.types["geometry_msgs/msg/Quaternion"]
    with Writer(path, version=9, storage_plugin=storage) as w:
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        act = w.add_connection("/tmkit/action", "tmkit_msgs/msg/ActionEvent", typestore=store)
        rep = w.add_connection("/tmkit/reparent", "tmkit_msgs/msg/Reparent", typestore=store)
        evs = list(sch.events)
        e = 0

        def emit_events(upto: int) -> None:
            nonlocal e
            while e < len(evs) and evs[e].tick <= upto:
                ev = evs[e]
                ns = BASE_NS + int(round(ev.time * 1e9))  # as the stream loop times events
                if ev.kind is EventKind.REPARENT:
                    x, y, z, qx, qy, qz, qw = ev.pose
                    msg = ReparentMsg(
                        header=_stamp(store, ns),
                        op_index=ev.op_index,
                        frame=ev.frame,
                        new_parent=ev.new_parent,
                        pose=Pose(position=Point(x=x, y=y, z=z), orientation=Quat(x=qx, y=qy, z=qz, w=qw)),
                    )
                    w.write(rep, ns, store.serialize_cdr(msg, "tmkit_msgs/msg/Reparent"))
                else:
                    msg = ActionEvent(
                        header=_stamp(store, ns),
                        op_index=ev.op_index,
                        action=ev.action,
                        status=ACTION_STATUS[ev.kind],
                        message="",
                    )
                    w.write(act, ns, store.serialize_cdr(msg, "tmkit_msgs/msg/ActionEvent"))
                e += 1

        names = list(sch.joint_names)
        for k in range(len(sch)):
            emit_events(k)
            ns = BASE_NS + tick_offset_ns(k, RATE)
            msg = JointState(
                header=_stamp(store, ns),
                name=names,
                position=np.asarray(sch.positions[k], dtype=np.float64),
                velocity=np.asarray(sch.velocities[k], dtype=np.float64),
                effort=np.zeros(0, dtype=np.float64),
            )
            w.write(js, ns, store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
        emit_events(len(sch))
    return len(sch)


def _ops(plan: pf.Plan) -> list:
    """The ops without geometry: kinds, texts and frames, motions by their variables."""
    return [op.variables if isinstance(op, pf.MotionPlan) else op for op in plan]


def _check(checker, plan: pf.Plan):
    return check_plan_with(checker, plan, start=start_header(plan))


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3], ids=["mcap", "sqlite3"])
def test_rebuilt_plan_joins_where_the_recording_joined_and_round_trips(tmp_path, scene, checker, storage):
    original = pf.parse_file(DATA / "panda_unstack_c.tmp")
    original = with_start_header(original, scene.joint_names, scene.start_q)
    assert _check(checker, original).ok
    n = write_stream(scene, original, tmp_path / "bag1", storage, checker)
    a = b2p.bag_to_plan(tmp_path / "bag1")

    # a start header over every streamed joint, at the first state; then the plan's own ops
    assert start_header(a) == dict(zip(scene.joint_names, scene.start_q.tolist(), strict=True))
    assert a.summary() == original.summary()
    assert [type(op) for op in a] == [type(op) for op in original]
    assert [op for op in a if not isinstance(op, pf.MotionPlan)] == [
        op for op in original if not isinstance(op, pf.MotionPlan)
    ]
    # each motion ends exactly where the streamed one ended (the last tick is the last point),
    # and the next motion starts from that very state
    moved = [m for m in original.motion_plans[1:]]
    rebuilt = a.motion_plans[1:]
    for m, r in zip(moved, rebuilt, strict=True):
        cols = [m.variables.index(v) for v in r.variables]
        np.testing.assert_array_equal(r.waypoints[-1], m.waypoints[-1, cols])
    for r0, r1 in itertools.pairwise(rebuilt):
        np.testing.assert_array_equal(r1.waypoints[0], r0.waypoints[-1])
    report = _check(checker, a)
    assert report.ok, report.summary()  # at the checker's own jump tolerance
    text = pf.dumps(a)
    assert pf.parse_string(text) == a.geometry()  # the file holds exactly these waypoints

    # stream the rebuilt plan file again and rebuild it: the same plan
    again = pf.parse_string(text)
    n2 = write_stream(scene, again, tmp_path / "bag2", storage, checker)
    b = b2p.bag_to_plan(tmp_path / "bag2")
    assert n2 > 1 and n > 1
    assert _ops(b) == _ops(a) and b.summary() == a.summary()
    for ma, mb in zip(a.motion_plans, b.motion_plans, strict=True):
        # equal to what a 250 Hz recording can resolve, far inside bag2plan's tolerance
        np.testing.assert_allclose(mb.waypoints, ma.waypoints, rtol=0, atol=b2p.DEFAULT_TOLERANCE)
    assert _check(checker, b).ok
