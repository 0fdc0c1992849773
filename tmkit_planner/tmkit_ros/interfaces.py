"""The one home of what every tmkit node and client shares on the ROS graph.

Topic, service and action names (relative, so that a namespace such as ``/r1``
gives a whole separate stack), their QoS profiles, stamp <-> nanosecond
conversion and the ``tmkit_msgs/CheckReport`` builder.  Nodes, the CLI, the
browser view, the benchmarks and the tests import these instead of writing
their own.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    "ACTION_TOPIC",
    "CHECK_PLAN_SERVICE",
    "CHECK_TOPIC",
    "EVENT_QOS",
    "EVENT_WRITER_QOS",
    "EXECUTE_PLAN_ACTION",
    "JOINT_STATES_TOPIC",
    "JOINT_STATE_QOS",
    "LATCHED_QOS",
    "NS_PER_S",
    "PLAN_QOS",
    "PLAN_TASK_MOTION_SERVICE",
    "PLAN_TASK_SERVICE",
    "PLAN_TOPIC",
    "REPARENT_TOPIC",
    "ROBOT_DESCRIPTION_TOPIC",
    "SCENE_MARKERS_TOPIC",
    "WORLD_QOS",
    "WORLD_READER_QOS",
    "WORLD_TOPIC",
    "check_report",
    "ns_to_stamp",
    "stamp_to_ns",
]

#: Nanoseconds per second (stamps and durations are whole nanoseconds).
NS_PER_S = 1_000_000_000

# --------------------------------------------------------------------------- names (relative)
#: ``sensor_msgs/JointState`` streamed by the executor.
JOINT_STATES_TOPIC = "joint_states"
#: ``tmkit_msgs/Reparent`` events.
REPARENT_TOPIC = "tmkit/reparent"
#: ``tmkit_msgs/ActionEvent`` events.
ACTION_TOPIC = "tmkit/action"
#: ``tmkit_msgs/CheckReport`` from the executor, the monitor and the planner.
CHECK_TOPIC = "tmkit/check"
#: ``tmkit_msgs/TaskMotionPlan``: the latest plan (transient local).
PLAN_TOPIC = "tmkit/plan"
#: ``tmkit_msgs/WorldState``: the latest world (transient local).
WORLD_TOPIC = "tmkit/world"
#: ``visualization_msgs/MarkerArray`` of the scene's objects.
SCENE_MARKERS_TOPIC = "tmkit/scene_markers"
#: ``std_msgs/String``: the URDF (transient local).
ROBOT_DESCRIPTION_TOPIC = "robot_description"
#: ``tmkit_msgs/srv/PlanTask``.
PLAN_TASK_SERVICE = "tmkit/plan_task"
#: ``tmkit_msgs/srv/PlanTaskMotion``.
PLAN_TASK_MOTION_SERVICE = "tmkit/plan_task_motion"
#: ``tmkit_msgs/srv/CheckPlan``.
CHECK_PLAN_SERVICE = "tmkit/check_plan"
#: ``tmkit_msgs/action/ExecutePlan``.
EXECUTE_PLAN_ACTION = "tmkit/execute_plan"

# --------------------------------------------------------------------------- QoS
#: ``joint_states`` from the executor: reliable, keep last 100 (a reliable writer also
#: serves best-effort readers).
JOINT_STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: Events and reports: reliable, keep last 1000 (a plan's events are never dropped).  What
#: readers of events request (volatile: a reader that joins late gets no past events), and
#: what the writers of reports use.
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: The executor's ``tmkit/reparent`` and ``tmkit/action`` writers: as :data:`EVENT_QOS`, and
#: transient local, so that no event is lost to discovery: a reader that asks for transient
#: local (the recorder) and is matched only after the first events went out still gets them
#: (at most the last 1000).  Volatile readers (:data:`EVENT_QOS`: the monitor, the view) match
#: it too and get only what is sent after they matched.  A transient-local reader gets events
#: sent before it existed as well: the recorder keeps only those sent after it started.
EVENT_WRITER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: Reliable, transient local, depth 1: a late subscriber gets the latest message.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: ``tmkit/plan``: the latest plan for late joiners (an executor started later).
PLAN_QOS = LATCHED_QOS
#: ``tmkit/world``: the latest world for late joiners.
WORLD_QOS = LATCHED_QOS
#: A reader that must see every world on ``tmkit/world`` (the planner and the monitor, which
#: pick their executor's from whatever publishes): reliable, transient local, keep all. The
#: topic has no key, so a depth-1 reader holds one sample of all its writers together: a burst
#: from another publisher replaced the executor's latched world before it was taken, and the
#: planner never followed the executor (a forger could starve it). Writers keep depth 1.
WORLD_READER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


# --------------------------------------------------------------------------- stamps
def ns_to_stamp(ns: int) -> Time:
    """Nanoseconds -> ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_ns(stamp) -> int:
    """``builtin_interfaces/Time`` (or anything with ``sec`` and ``nanosec``) -> nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


# --------------------------------------------------------------------------- reports
def check_report(
    ok: bool,
    violations: Iterable[str] = (),
    *,
    stamp_ns: int | None = None,
    stamp: Time | None = None,
    frame_id: str = "world",
    op_index: int | None = None,
    waypoint_index: int | None = None,
    time: float = 0.0,
    min_distance: float | None = None,
    states_checked: int = 0,
):
    """A ``tmkit_msgs/CheckReport``: ``None`` indices become -1, a missing or
    non-finite distance NaN.  Give the stamp as ``stamp_ns`` or ``stamp``."""
    from tmkit_msgs.msg import CheckReport

    r = CheckReport()
    if stamp is not None:
        r.header.stamp = stamp
    elif stamp_ns is not None:
        r.header.stamp = ns_to_stamp(stamp_ns)
    r.header.frame_id = frame_id
    r.ok = bool(ok)
    r.op_index = -1 if op_index is None else int(op_index)
    r.waypoint_index = -1 if waypoint_index is None else int(waypoint_index)
    r.time = float(time)
    r.violations = [str(v) for v in violations]
    r.min_distance = math.nan if min_distance is None or not math.isfinite(min_distance) else float(min_distance)
    r.states_checked = int(states_checked)
    return r
