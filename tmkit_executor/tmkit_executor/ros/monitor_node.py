"""The monitor node: check every received robot state against its own scene graph.

Independent of the executor: it subscribes to ``joint_states`` and
``tmkit/reparent``, keeps its own :class:`~tmkit_planner.scene.SceneState`
(applying each reparent with its own forward kinematics), checks every state
with Pinocchio and coal (:meth:`Checker.is_valid`, then :meth:`Checker.check`
to name the violation), the straight line from the previous state at
``check_resolution``, and the joint velocities implied by consecutive stamps
(URDF limits via :func:`tmkit_planner.limits.joint_limits` times
``velocity_tolerance``; non-finite values are violations too), and publishes
``tmkit_msgs/CheckReport`` on ``tmkit/check`` (all names relative):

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

Two ``joint_states`` publishers heard within a second of each other are one
conflict, reported as such (one CheckReport naming the publishers); their
interleaved states are not checked (they would read as jumps and collisions).

Run: ``tmkit node monitor --ros-args -p scene:=panda_blocks``.
"""

from __future__ import annotations

import bisect
import math
import sys
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from tmkit_msgs.msg import CheckReport, Reparent
from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.limits import joint_limits
from tmkit_planner.ros.nodeutil import PublisherSources, declare, publisher_names, spin_until_shutdown
from tmkit_planner.ros.worldmsg import WORLD_QOS, WORLD_TOPIC, WorldStateMsg, msg_to_world
from tmkit_planner.scene import ConfigurationError, ReparentError, SceneError, SceneModel, SceneState, load_scene
from tmkit_planner.trajcheck import VELOCITY_TOLERANCE, step_violations
from tmkit_planner.world import WorldError

__all__ = ["MonitorNode", "MonitorStats", "main"]

_EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
_MAX_LISTED = 20


@dataclass
class MonitorStats:
    """Running counts of a monitor."""

    states_checked: int = 0
    violations: int = 0  # violation episodes reported
    invalid_states: int = 0
    min_distance: float = math.inf
    closest_pair: tuple[str, str] | None = None
    clearance_queries: int = 0
    reparents: int = 0
    worlds: int = 0  # worlds applied from tmkit/world
    source_conflicts: int = 0  # episodes of two joint_states publishers
    unchecked_states: int = 0  # states not checked because of a source conflict
    seen: list[str] = field(default_factory=list)  # distinct violation texts, first _MAX_LISTED

    def summary(self) -> str:
        md = "n/a" if not math.isfinite(self.min_distance) else f"{self.min_distance:.4f} m"
        pair = f" ({self.closest_pair[0]} <-> {self.closest_pair[1]})" if self.closest_pair else ""
        head = (
            f"{self.states_checked} states checked, {self.violations} violations ({self.invalid_states} invalid states)"
        )
        conflict = (
            f", {self.source_conflicts} times two joint_states publishers ({self.unchecked_states} states not checked)"
            if self.source_conflicts
            else ""
        )
        return (
            f"{head}, {self.reparents} reparents, {self.worlds} worlds{conflict}, "
            f"minimum clearance {md}{pair} over {self.clearance_queries} queries"
        )


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class MonitorNode(Node):
    """Checks a JointState stream someone else produces; see the module docstring."""

    def __init__(self, node_name: str = "tmkit_monitor", **kwargs):
        super().__init__(node_name, **kwargs)
        at_start = "read at start"
        p = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        p("scene", "panda_blocks", "Bundled scene name or scene YAML path.", read_only=at_start)
        p(
            "start",
            "",
            "One-waypoint plan file with the initial configuration; empty: the scene's start "
            "(a world on tmkit/world replaces it).",
            read_only=at_start,
        )
        p(
            "summary_period",
            1.0,
            "Seconds between running-summary CheckReports; 0 disables.",
            read_only=at_start,
            fp=(0.0, 3600.0),
        )
        p(
            "clearance_rate",
            20.0,
            "Clearance (minimum distance) queries per second at most; 0 disables.",
            read_only=at_start,
            fp=(0.0, 10000.0),
        )
        p(
            "reliability",
            "reliable",
            "QoS reliability of the joint_states subscription: reliable or best_effort "
            "(best_effort also hears best-effort publishers).",
            read_only=at_start,
        )
        p("depth", 1000, "History depth of the joint_states subscription.", read_only=at_start, ir=(1, 100000))
        p(
            "pose_tolerance",
            1e-3,
            "Warn when a Reparent's pose differs from the monitor's own by more than this (m / rad).",
            read_only="a safety tolerance, fixed for the node's life",
        )

        safety = "a safety setting, fixed for the node's life"
        p(
            "check_resolution",
            0.01,
            "Largest joint step (rad or m) between checked states on the straight line between received states.",
            read_only=safety,
            fp=(0.001, 1.0),
        )
        p(
            "velocity_tolerance",
            VELOCITY_TOLERANCE,
            "A joint velocity implied by consecutive states may exceed the URDF limit by this factor.",
            read_only=safety,
            fp=(1.0, 10.0),
        )
        self.scene: SceneModel = load_scene(self.get_parameter("scene").value)
        self.checker = Checker(self.scene)
        self._vlim = joint_limits(self.scene, self.scene.joint_names).velocity  # the one source of limits
        self._prev: tuple[int, np.ndarray, SceneState] | None = None  # last checked (stamp, q, state)
        self._last_state_wall = 0.0  # monotonic time the last joint state was processed
        start = self.get_parameter("start").value
        if start:
            try:
                self.q = self.scene.q_from_dict(planfile.parse_file(start).configuration())
            except (OSError, ValueError) as e:
                raise ConfigurationError(f"parameter start: {start}: {e}") from None
        else:
            self.q = self.scene.start_q.copy()
        self.state: SceneState = self.scene.initial_state
        self.stats = MonitorStats()
        self._names: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._unknown_reported: set[str] = set()
        self._shape_reported = False
        self._in_violation: frozenset[str] | None = None
        self._first_ns: int | None = None
        self._last_ns = 0
        self._pending: list[tuple[int, float, Reparent]] = []  # (stamp, wall time, msg)
        self._history: deque[tuple[int, np.ndarray]] = deque(maxlen=5000)  # (stamp, q) of recent states
        self._last_reparent_ns = 0
        self._world_version = 0
        self._sources = PublisherSources(window=1.0)
        self._js_topic = self.resolve_topic_name("joint_states")
        self._n_pubs = 1
        self._pubs_checked_at = -math.inf
        self._in_conflict = False
        self._clearance_period = 0.0
        rate = float(self.get_parameter("clearance_rate").value)
        self._clearance_period = 1.0 / rate if rate > 0 else math.inf
        self._next_clearance = 0.0

        rel = str(self.get_parameter("reliability").value)
        if rel not in ("reliable", "best_effort"):
            raise ValueError(f"parameter reliability must be reliable or best_effort, got {rel!r}")
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=int(self.get_parameter("depth").value),
            reliability=ReliabilityPolicy.RELIABLE if rel == "reliable" else ReliabilityPolicy.BEST_EFFORT,
        )
        self.check_pub = self.create_publisher(CheckReport, "tmkit/check", _EVENT_QOS)
        self.create_subscription(JointState, "joint_states", self._on_joint_state, qos)
        self.create_subscription(Reparent, "tmkit/reparent", self._on_reparent, _EVENT_QOS)
        self.create_subscription(WorldStateMsg, WORLD_TOPIC, self._on_world, WORLD_QOS)
        period = float(self.get_parameter("summary_period").value)
        if period > 0:
            self.create_timer(period, self.publish_summary)
        self.create_timer(0.25, self._flush_pending)
        self.get_logger().info(
            f"monitor ready: scene {self.scene.name}, {len(self.scene.pairs)} collision pairs, "
            f"clearance at most {rate:g}/s, {self.resolve_topic_name('joint_states')} QoS {rel}"
        )

    # ------------------------------------------------------------------ reparents

    def _q_at(self, stamp_ns: int) -> np.ndarray:
        """The configuration of the last state stamped at or before ``stamp_ns`` (else the current one)."""
        h = self._history
        if not h or stamp_ns <= 0 or stamp_ns >= h[-1][0]:
            return self.q
        i = bisect.bisect_right([t for t, _ in h], stamp_ns) - 1
        return h[i][1] if i >= 0 else h[0][1]

    def _on_world(self, msg: WorldStateMsg) -> None:
        try:
            w = msg_to_world(msg)
            if w.scene and w.scene != self.scene.name:
                raise WorldError(f"it is a world of scene '{w.scene}', the monitor checks scene '{self.scene.name}'")
            q, st = w.check(self.scene)
        except WorldError as e:
            self.get_logger().error(f"ignored world version {msg.version}: {e}")
            return
        if w.version == self._world_version:
            return  # seen (a lower version: the executor restarted)
        self._world_version = w.version
        if w.stamp_ns and w.stamp_ns < self._last_reparent_ns:
            return  # reparents after this world were applied already; they are newer
        self.state = st
        if not self._history:
            self.q = q.copy()  # no state received yet: start where the world says the robot is
        self.stats.worlds += 1
        self._pending = [x for x in self._pending if not (w.stamp_ns and x[0] <= w.stamp_ns)]

    def _apply(self, msg: Reparent) -> None:
        stamp = _ns(msg.header.stamp)
        try:
            new = self.checker.reparent(self.state, self._q_at(stamp), msg.frame, msg.new_parent)
        except ReparentError as e:
            self.get_logger().error(f"ignored reparent of op {msg.op_index}: {e}")
            return
        self.state = new
        self._last_reparent_ns = max(self._last_reparent_ns, stamp)
        self.stats.reparents += 1
        mine = new.pose(msg.frame)
        p, o = msg.pose.position, msg.pose.orientation
        norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
        if not 0.9 < norm < 1.1:
            self.get_logger().warning(
                f"reparent {msg.frame} -> {msg.new_parent}: the message's orientation quaternion has norm {norm:.4g}, not 1"
            )
        else:  # every pose is a pose: the identity (the message default) is compared like any other
            theirs = pin.XYZQUATToSE3(np.array([p.x, p.y, p.z, o.x / norm, o.y / norm, o.z / norm, o.w / norm]))
            err = pin.log6(mine.inverse() * theirs).vector
            tol = float(self.get_parameter("pose_tolerance").value)
            if np.abs(err).max() > tol:
                self.get_logger().warning(
                    f"reparent {msg.frame} -> {msg.new_parent}: the message's pose differs from the monitor's "
                    f"scene graph by {np.abs(err[:3]).max():.4g} m / {np.abs(err[3:]).max():.4g} rad"
                )
        self.get_logger().info(f"reparent: {msg.frame} now under {msg.new_parent}")

    def _on_reparent(self, msg: Reparent) -> None:
        stamp = _ns(msg.header.stamp)
        if stamp == 0 or stamp < self._last_ns:
            self._apply(msg)  # unstamped, or the states after it were already checked
        else:
            self._pending.append((stamp, time.monotonic(), msg))
            self._pending.sort(key=lambda x: x[0])

    def _apply_pending_before(self, stamp_ns: int) -> None:
        while self._pending and self._pending[0][0] < stamp_ns:
            self._apply(self._pending.pop(0)[2])

    def _flush_pending(self) -> None:
        """Apply reparents no later state has arrived for within 0.5 s (e.g. at the end of a plan).

        Only once the stream has been quiet for 0.5 s: a monitor still working through a
        backlog of states must not apply a reparent at an earlier configuration."""
        now = time.monotonic()
        while self._pending and now - max(self._pending[0][1], self._last_state_wall) > 0.5:
            self._apply(self._pending.pop(0)[2])

    # ------------------------------------------------------------------ states

    def _indices(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        got = self._names.get(names)
        if got is not None:
            return got
        known = [i for i, n in enumerate(names) if n in self.scene.joint_names]
        unknown = [n for n in names if n not in self.scene.joint_names and n not in self._unknown_reported]
        if unknown:
            self._unknown_reported.update(unknown)
            self.get_logger().warning(
                f"JointState names joints not in the robot of scene {self.scene.name}: {', '.join(unknown)} "
                "(ignored; reported once)"
            )
        idx = self.scene.variable_indices([names[i] for i in known]) if known else np.zeros(0, dtype=np.intp)
        got = (np.array(known, dtype=np.intp), idx)
        self._names[names] = got
        return got

    def _on_joint_state(self, msg: JointState, info) -> None:
        now = time.monotonic()
        if now >= self._pubs_checked_at + 0.25:  # the graph, at most 4 times a second
            self._pubs_checked_at = now
            self._n_pubs = self.count_publishers(self._js_topic)
        seq = info.get("publication_sequence_number") if isinstance(info, dict) else None
        if self._sources.see(seq, self._n_pubs, now):
            self.stats.unchecked_states += 1
            if not self._in_conflict:
                self._in_conflict = True
                self.stats.source_conflicts += 1
                who = publisher_names(self, "joint_states")
                text = (
                    f"{self._n_pubs} publishers on {self._js_topic} "
                    f"({', '.join(who) or 'unknown nodes'}): their states interleave and are not checked; "
                    "stop all but one source"
                )
                self.get_logger().error(text)
                if text not in self.stats.seen and len(self.stats.seen) < _MAX_LISTED:
                    self.stats.seen.append(text)
                self.check_pub.publish(self._report(False, [text], _ns(msg.header.stamp)))
            return
        if self._in_conflict:
            self._in_conflict = False
            self.get_logger().info("one joint_states publisher again: checking resumed")
        names = tuple(msg.name)
        pos = msg.position
        if len(pos) != len(names):
            if not self._shape_reported:
                self._shape_reported = True
                self.get_logger().warning(
                    f"ignored JointState with {len(names)} names but {len(pos)} positions (reported once)"
                )
            return
        stamp = _ns(msg.header.stamp)
        if self._first_ns is None and stamp > 0:
            self._first_ns = stamp  # time 0 of reports: the first stamped state
        if self._pending:
            self._apply_pending_before(stamp)
        cols, idx = self._indices(names)
        if idx.size:
            values = np.asarray(pos, dtype=np.float64)
            self.q[idx] = values[cols]
            self.scene.apply_mimics(self.q, idx)
        self._last_ns = max(self._last_ns, stamp)
        self._last_state_wall = time.monotonic()
        self._history.append((stamp, self.q.copy()))
        self.check_state(stamp)

    def check_state(self, stamp_ns: int) -> bool:
        """Check the current configuration (stamped ``stamp_ns``); report a new violation."""
        q, st, stats = self.q, self.state, self.stats
        stats.states_checked += 1
        prev, self._prev = self._prev, (stamp_ns, q.copy(), st)
        # non-finite values and velocities implied by the step from the previous state
        step = step_violations(
            self.scene.joint_names,
            None if prev is None else prev[1],
            q,
            (stamp_ns - prev[0]) * 1e-9 if prev is not None else 0.0,
            self._vlim,
            float(self.get_parameter("velocity_tolerance").value),
        )
        ok = not step and self.checker.is_valid(q, st)
        resolution = float(self.get_parameter("check_resolution").value)
        if (
            ok
            and prev is not None
            and prev[2] is st
            and np.isfinite(prev[1]).all()
            and float(np.max(np.abs(q - prev[1]))) > resolution
        ):
            # the straight line from the previous state, not only the states themselves
            # (a step within the resolution has no states to check between its ends)
            ok = self.checker.check_path(np.stack([prev[1], q]), resolution=resolution).ok
        if ok:
            self._in_violation = None
        else:
            stats.invalid_states += 1
            if step:
                viol = step
            else:
                sc = self.checker.check(q, st)
                if sc.ok and prev is not None:
                    sc = self.checker.check_path(np.stack([prev[1], q]), resolution=resolution)
                    sc.violations = [f"between states: {v}" for v in sc.violations]
                viol = sc.violations or ["invalid state (no violation named on re-check)"]
            key = frozenset(viol)
            if key != self._in_violation:
                self._in_violation = key
                stats.violations += 1
                for v in viol:
                    if v not in stats.seen and len(stats.seen) < _MAX_LISTED:
                        stats.seen.append(v)
                self.check_pub.publish(self._report(False, viol, stamp_ns))
                self.get_logger().error(
                    f"violation at t = {self._t(stamp_ns):.4f} s (state {stats.states_checked}): {'; '.join(viol)}"
                )
        now = time.monotonic()
        if now >= self._next_clearance:
            self._next_clearance = now + self._clearance_period
            c = self.checker.clearance(q, st)
            stats.clearance_queries += 1
            if c.pair is not None and c.distance < stats.min_distance:
                stats.min_distance, stats.closest_pair = c.distance, c.pair
        return ok

    # ------------------------------------------------------------------ reports

    def _t(self, stamp_ns: int) -> float:
        return 0.0 if self._first_ns is None else (stamp_ns - self._first_ns) * 1e-9

    def _report(self, ok: bool, violations: list[str], stamp_ns: int) -> CheckReport:
        r = CheckReport()
        r.header.stamp.sec, r.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        r.header.frame_id = "world"
        r.ok = ok
        r.op_index = -1
        r.waypoint_index = -1
        r.time = self._t(stamp_ns)
        r.violations = list(violations)
        r.min_distance = self.stats.min_distance if math.isfinite(self.stats.min_distance) else math.nan
        r.states_checked = self.stats.states_checked
        return r

    def publish_summary(self) -> None:
        """The running summary: ok when no violation so far; violations lists what was seen."""
        s = self.stats
        self.check_pub.publish(self._report(s.violations == 0, list(s.seen), self._last_ns))


def main(args: list[str] | None = None) -> int:
    """Run the monitor until shutdown; logs a summary at the end."""
    rclpy.init(args=args)
    try:
        node = MonitorNode()
    except (SceneError, ConfigurationError, ValueError, FileNotFoundError) as e:
        print(f"tmkit monitor: error: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2

    def on_exit() -> None:
        print(f"monitor summary: {node.stats.summary()}", file=sys.stderr, flush=True)
        try:
            node.publish_summary()
        except Exception:  # the context may already be shut down
            pass

    spin_until_shutdown(node, SingleThreadedExecutor(), on_exit)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
