"""The monitor node: check every received robot state against its own scene graph.

A thin ROS shell over :class:`tmkit_executor.monitoring.Monitor` (the checks, the
statistics, pending reparents, following the world).

Independent of the executor: it subscribes to ``joint_states`` and
``tmkit/reparent``, keeps its own :class:`~tmkit_planner.scene.SceneState`
(applying each reparent with its own forward kinematics), checks every state
with Pinocchio and coal (:meth:`Checker.is_valid`, then :meth:`Checker.check`
to name the violation), proves the step from the previous state for every motion
within the joint velocity and acceleration limits (``acceleration_tolerance``; see
:mod:`tmkit_executor.monitoring`), and checks the joint velocities implied by consecutive stamps
(URDF limits via :func:`tmkit_planner.trajectory.limits.joint_limits` times
``velocity_tolerance``; non-finite values are violations too), and publishes
``tmkit_msgs/CheckReport`` on ``tmkit/check`` (all names relative).  The subscriptions
only queue what arrives (:meth:`Monitor.receive_state`); a thread of the node's own
works through that inbox in order (:meth:`Monitor.process`: behind by
:data:`~tmkit_executor.monitoring.CATCH_UP_LAG_S` or more, it certifies the span to the
newest state in one step), so no state is dropped unseen.  Every report carries the
counts: states received, checked, skipped inside certified spans, not checked, left at
stop and lost before arrival (publication sequence gaps), uncertified steps, violations
and the largest lag.  On shutdown it works through its backlog for at most
:data:`~tmkit_executor.monitoring.DRAIN_S` s, counts what it left, logs the summary
(``monitor summary: ...`` and ``monitor counts: {JSON}``) and publishes the same numbers
as its last report (``final`` true):

* one report per violation (a run of consecutive invalid states with the same
  violations is one violation; the report carries the first such state's stamp);
* a running summary every ``summary_period`` seconds: ``ok`` (no violation so
  far), ``states_checked``, the distinct violations seen, and the minimum
  clearance (computed at ``clearance_rate``, far below the check rate, since a
  distance query costs ~100 boolean checks with full meshes).

Reparents are applied in stream-time order: a reparent stamped ``r`` takes
effect for states stamped after ``r``, at the configuration of the last state
stamped at or before ``r`` (the executor stamps a reparent with the time of
the state it happens at), however the two topics interleave on arrival.
A reparent that arrives after states later than its stamp were checked is
applied at the configuration of the last state stamped at or before it (kept in
a short history).  Unknown joint names in a JointState are logged once each and
ignored.

It follows the world: a ``tmkit_msgs/WorldState`` on ``tmkit/world`` (transient
local, so a monitor started late begins where the executor is) replaces its
scene-graph state, unless reparents stamped after that world were applied already.

It judges only what the executor it follows streams: ``world_source`` names that
node (default ``tmkit_executor`` of the monitor's namespace) and ``stream_source``
the node whose ``joint_states`` and ``tmkit/reparent`` it checks (default: the same
node; in controller mode, the node publishing the robot's ``joint_states``, while the
plan's reparents still come from the executor: those of ``world_source`` are always taken).  Every
message's publisher is looked up by its GID (:mod:`tmkit_ros.sourced`);
messages from any other publisher are ignored (each such publisher logged once),
so a second source can neither make false violations nor hide real ones.  A world
is adopted only after :func:`tmkit_planner.scene.worldgate.validate_world` accepts it,
with versions that only increase from that publisher; a refused world never
replaces the one followed, and each reason is logged once.

``stream_source:=*`` checks whatever publishes (a test stream, ``tmkit replay``):
then two ``joint_states`` publishers heard within a second of each other are one
conflict, reported as such (one CheckReport naming the publishers); their
interleaved states are not checked (they would read as jumps and collisions).

Run: ``tmkit node monitor --ros-args -p scene:=panda_blocks``.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from tmkit_msgs.msg import CheckReport, Reparent
from tmkit_planner import defaults
from tmkit_planner.scene import ConfigurationError, SceneError, SceneModel, SceneState, load_scene
from tmkit_planner.scene.world import WorldError
from tmkit_planner.scene.worldgate import WorldGate
from tmkit_planner.trajectory.trajcheck import VELOCITY_TOLERANCE
from tmkit_ros.interfaces import (
    CHECK_TOPIC,
    EVENT_QOS,
    JOINT_STATES_TOPIC,
    REPARENT_TOPIC,
    WORLD_READER_QOS,
    WORLD_TOPIC,
    stamp_to_ns,
)
from tmkit_ros.nodeutil import PublisherSources, init_rclpy, node_main, spin_until_shutdown, start_parameter
from tmkit_ros.params import AT_START, SAFETY, SCENE, Param, declare
from tmkit_ros.sourced import Sender, SourcedReader, expected_node
from tmkit_ros.worldmsg import WorldFollower, WorldStateMsg, msg_to_world

from ..monitoring import ACCELERATION_TOLERANCE, DRAIN_S, Monitor, MonitorStats, ReparentNote
from .output import MonitorTopics, report_msg

__all__ = ["MonitorNode", "MonitorStats", "main"]

#: The monitor's parameters.
PARAMETERS: tuple[Param, ...] = (
    SCENE,
    Param(
        "start",
        "",
        "One-waypoint plan file with the initial configuration; empty: the scene's start "
        "(a world on tmkit/world replaces it).",
        AT_START,
    ),
    Param(
        "summary_period", 1.0, "Seconds between running-summary CheckReports; 0 disables.", AT_START, fp=(0.0, 3600.0)
    ),
    Param(
        "clearance_rate",
        20.0,
        "Clearance (minimum distance) queries per second at most; 0 disables.",
        AT_START,
        fp=(0.0, 10000.0),
    ),
    Param(
        "reliability",
        "reliable",
        "QoS reliability of the joint_states subscription: reliable or best_effort "
        "(best_effort also hears best-effort publishers).",
        AT_START,
    ),
    Param(
        "world_source",
        "",
        "Node whose worlds on tmkit/world are followed (fully qualified, or relative to this node's "
        "namespace); empty = tmkit_executor of this namespace.",
        SAFETY,
    ),
    Param(
        "stream_source",
        "",
        "Node whose joint_states and tmkit/reparent are checked (reparents from world_source are taken too: "
        "the executor's, when the robot streams); others' are ignored. Empty = world_source; "
        "'*' (quoted: -p \"stream_source:='*'\") = any publisher (two at once are reported as a conflict).",
        SAFETY,
    ),
    Param("depth", 1000, "History depth of the joint_states subscription.", AT_START, ir=(1, 100000)),
    Param(
        "pose_tolerance",
        1e-3,
        "Warn when a Reparent's pose differs from the monitor's own by more than this (m / rad).",
        "a safety tolerance, fixed for the node's life",
    ),
    Param(
        "check_resolution",
        defaults.CHECK_RESOLUTION,
        "Largest joint step (rad or m) between checked states on the straight line between received states.",
        SAFETY,
        fp=(defaults.MIN_CHECK_RESOLUTION, 1.0),
    ),
    Param(
        "limit_tolerance",
        0.0,
        "A measured position at most this far (rad or m) beyond a joint limit is taken at the limit "
        "(a robot's stream: a servo settling on a limit overshoots it a little; 0: exact, for streamed plans).",
        SAFETY,
        fp=(0.0, 0.01),
    ),
    Param(
        "velocity_tolerance",
        VELOCITY_TOLERANCE,
        "A joint velocity implied by consecutive states may exceed the URDF limit by this factor.",
        SAFETY,
        fp=(1.0, 10.0),
    ),
    Param(
        "acceleration_tolerance",
        ACCELERATION_TOLERANCE,
        "Factor on the scene's acceleration limits that bound the motion between two received states "
        "(where three states imply more, that step is bounded by the velocity limits alone).",
        SAFETY,
        fp=(1.0, 100.0),
    ),
)


class MonitorNode(Node):
    """Checks a JointState stream someone else produces; see the module docstring."""

    def __init__(self, node_name: str = "tmkit_monitor", **kwargs):
        super().__init__(node_name, **kwargs)
        self.params = declare(self, PARAMETERS)
        v = self.params
        self.scene: SceneModel = load_scene(v.scene)
        rate = v.clearance_rate
        rel = v.reliability
        if rel not in ("reliable", "best_effort"):
            raise ValueError(f"parameter reliability must be reliable or best_effort, got {rel!r}")
        self.monitor = Monitor(
            self.scene,
            MonitorTopics(self),
            start_parameter(self.scene, v.start),
            check_resolution=v.check_resolution,
            velocity_tolerance=v.velocity_tolerance,
            pose_tolerance=v.pose_tolerance,
            clearance_period=1.0 / rate if rate > 0 else math.inf,
            limit_tolerance=v.limit_tolerance,
            acceleration_tolerance=v.acceleration_tolerance,
        )
        self._sources = PublisherSources(window=1.0)
        self._js_topic = self.resolve_topic_name(JOINT_STATES_TOPIC)
        self._in_conflict = False
        self._sender_names: dict[str, str] = {}  # publisher GID -> its node, as the graph names it

        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=v.depth,
            reliability=ReliabilityPolicy.RELIABLE if rel == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        )
        self.world_source = expected_node(self, v.world_source)
        stream = v.stream_source.strip()
        self.stream_source = "*" if stream == "*" else expected_node(self, stream) if stream else self.world_source
        self._worlds = WorldFollower(WorldGate(self.scene), self.world_source, self.get_logger())
        self._ignored: set[tuple[str, str]] = set()  # (topic, publisher) logged as ignored
        self.check_pub = self.create_publisher(CheckReport, CHECK_TOPIC, EVENT_QOS)
        # quick, thread-safe callbacks (they queue into the monitor's inbox) on the reader's
        # thread: at 1 kHz an executor wake-up per state would cost more than its check
        self._reader = SourcedReader(self, on_reader_thread=True)
        self._reader.subscribe(JointState, JOINT_STATES_TOPIC, qos, self._on_sourced_joint_state)
        self._reader.subscribe(Reparent, REPARENT_TOPIC, EVENT_QOS, self._on_sourced_reparent)
        self._reader.subscribe(WorldStateMsg, WORLD_TOPIC, WORLD_READER_QOS, self._on_sourced_world)
        self._reader.start()
        period = v.summary_period
        if period > 0:
            self.create_timer(period, self.publish_summary)
        # the checks run on a thread of their own: the subscriptions only queue what arrives
        self._stop_checks = threading.Event()
        self._checks = threading.Thread(target=self._check_loop, name="tmkit-monitor-checks", daemon=True)
        self._checks.start()
        self.get_logger().info(
            f"monitor ready: scene {self.scene.name}, {len(self.scene.pairs)} collision pairs, "
            f"clearance at most {rate:g}/s, {self._js_topic} QoS {rel}, "
            f"stream from {'any publisher' if self.stream_source == '*' else self.stream_source}, "
            f"worlds from {self.world_source}"
        )

    def destroy_node(self) -> None:
        self.stop_checks()
        self._reader.close()
        super().destroy_node()

    def _check_loop(self) -> None:
        """Work through the monitor's inbox in order (see :meth:`Monitor.process`)."""
        mon = self.monitor
        while not self._stop_checks.is_set():
            if mon.wait(0.25):
                try:
                    mon.process(limit=32)
                except Exception as e:  # a bug in one check must not stop the referee silently
                    self.get_logger().error(f"check failed: {type(e).__name__}: {e}")
            else:
                mon.flush_pending()

    def stop_checks(self) -> None:
        """Stop the checking thread (what it has not processed stays in the inbox)."""
        self._stop_checks.set()
        if self._checks.is_alive() and self._checks is not threading.current_thread():
            self._checks.join(timeout=0.25)  # at most one item more (a drain after it waits its turn)

    def finish(self, budget: float = DRAIN_S):
        """Stop checking in the background, work through the backlog within ``budget`` s
        (counting what is left) and return the final summary report."""
        self.stop_checks()
        self.monitor.drain(budget)
        return self.monitor.summary_report(final=True)

    @property
    def state(self) -> SceneState:
        """The monitor's scene-graph state."""
        return self.monitor.state

    @property
    def stats(self) -> MonitorStats:
        return self.monitor.stats

    # ------------------------------------------------------------------ who sent it
    def _from_stream(self, topic: str, sender: Sender) -> bool:
        """True for a message of the stream judged; others are ignored (each publisher logged once)."""
        if self.stream_source == "*" or sender.node == self.stream_source:
            return True
        key = (topic, sender.key)
        if key not in self._ignored and len(self._ignored) < 1024:
            self._ignored.add(key)
            self.get_logger().warning(
                f"ignoring {topic} from {sender}: this monitor checks only {self.stream_source} (stream_source)"
            )
        return False

    def _on_sourced_joint_state(self, msg: JointState, sender: Sender) -> None:
        if self._from_stream(JOINT_STATES_TOPIC, sender):
            if len(self._sender_names) > 64:
                self._sender_names = {k: v for k, v in self._sender_names.items() if k in self._sources.heard}
            self._sender_names[sender.key] = str(sender)
            self._on_joint_state(msg, {"publication_sequence_number": sender.sequence}, sender.key)

    def _on_sourced_reparent(self, msg: Reparent, sender: Sender) -> None:
        # the plan's reparents come from the executor also in controller mode, where the
        # joint_states come from the robot (stream_source) and the robot announces no reparents
        if sender.node == self.world_source or self._from_stream(REPARENT_TOPIC, sender):
            self._on_reparent(msg)

    def _on_sourced_world(self, msg: WorldStateMsg, sender: Sender) -> None:
        v = self._worlds.offer(msg, sender)
        if v is not None and not v.repeat:
            self._on_world(msg)

    def _on_world(self, msg: WorldStateMsg) -> None:
        try:
            w = msg_to_world(msg)
        except WorldError as e:
            self.get_logger().error(f"ignored world version {msg.version}: {e}")
            return
        self.monitor.on_world(w)

    def _on_reparent(self, msg: Reparent) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        self.monitor.on_reparent(
            ReparentNote(
                msg.frame,
                msg.new_parent,
                stamp_to_ns(msg.header.stamp),
                msg.op_index,
                (p.x, p.y, p.z, o.x, o.y, o.z, o.w),
            )
        )

    def _publishing(self, key: str) -> bool:
        """Whether the graph still has the joint_states publisher of GID ``key`` (hex)."""
        return any(bytes(i.endpoint_gid)[:16].hex() == key for i in self.get_publishers_info_by_topic(self._js_topic))

    def _conflict(self, source: str) -> bool:
        """True while two joint_states publishers interleave (the first time: reported); only
        with ``stream_source:=*`` (a named source's stream has one publisher)."""
        if self.stream_source != "*":
            return False
        if not self._sources.see(source, time.monotonic(), alive=self._publishing):
            if self._in_conflict:
                self._in_conflict = False
                self.get_logger().info("one joint_states publisher again: checking resumed")
            return False
        return True

    def _on_joint_state(self, msg: JointState, info, source: str = "") -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        if self._conflict(source):
            text = None
            if not self._in_conflict:
                self._in_conflict = True
                who = sorted(self._sender_names.get(k, k) for k in self._sources.heard)
                text = (
                    f"{len(self._sources.heard)} publishers on {self._js_topic} "
                    f"({', '.join(who) or 'unknown nodes'}): their states interleave and are not checked; "
                    "stop all but one source"
                )
                self.get_logger().error(text)
            self.monitor.receive_unchecked(text, stamp)
            return
        self.monitor.receive_state(
            msg.name, msg.position, stamp, source, int((info or {}).get("publication_sequence_number", 0) or 0)
        )

    def publish_summary(self) -> None:
        """The running summary: ok when no violation so far; violations lists what was seen."""
        self.check_pub.publish(report_msg(self.monitor.summary_report()))


def main(args: list[str] | None = None) -> int:
    """Run the monitor until shutdown; logs a summary at the end."""
    return node_main("tmkit_monitor", lambda: _main(args))


def _main(args: list[str] | None) -> int:
    init_rclpy(args)
    try:
        node = MonitorNode()
    except (SceneError, ConfigurationError, ValueError, FileNotFoundError) as e:
        print(f"tmkit monitor: error: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2

    def on_exit() -> None:
        final = node.finish()
        print(f"monitor summary: {node.stats.summary()}", file=sys.stderr, flush=True)
        print(f"monitor counts: {json.dumps(final.monitor)}", file=sys.stderr, flush=True)
        with contextlib.suppress(Exception):  # the context may already be shut down
            node.check_pub.publish(report_msg(final))

    spin_until_shutdown(node, SingleThreadedExecutor(), on_exit)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
