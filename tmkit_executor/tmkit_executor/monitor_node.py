"""The monitor node: check every received robot state against its own scene graph.

Independent of the executor: it subscribes to ``/joint_states`` and
``/tmkit/reparent``, keeps its own :class:`~tmkit_planner.scene.SceneState`
(applying each reparent with its own forward kinematics), checks every state
with Pinocchio and coal (:meth:`Checker.is_valid`, then :meth:`Checker.check`
to name the violation), the straight line from the previous state at
``check_resolution``, and the joint velocities implied by consecutive stamps
(URDF limits via :func:`tmkit_planner.limits.joint_limits` times
``velocity_tolerance``; non-finite values are violations too), and publishes
``tmkit_msgs/CheckReport`` on ``/tmkit/check``:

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
Unknown joint names in a JointState are logged once each and ignored.

Run: ``tmkit node monitor --ros-args -p scene:=panda_blocks``.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from tmkit_msgs.msg import CheckReport, Reparent

from tmkit_planner import planfile
from tmkit_planner.checker import Checker
from tmkit_planner.limits import joint_limits
from tmkit_planner.trajcheck import VELOCITY_TOLERANCE, step_violations
from tmkit_planner.scene import ConfigurationError, ReparentError, SceneError, SceneModel, SceneState, load_scene
from tmkit_planner.nodeutil import spin_until_shutdown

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
    seen: list[str] = field(default_factory=list)  # distinct violation texts, first _MAX_LISTED

    def summary(self) -> str:
        md = "n/a" if not math.isfinite(self.min_distance) else f"{self.min_distance:.4f} m"
        pair = f" ({self.closest_pair[0]} <-> {self.closest_pair[1]})" if self.closest_pair else ""
        head = f"{self.states_checked} states checked, {self.violations} violations ({self.invalid_states} invalid states)"
        return f"{head}, {self.reparents} reparents, minimum clearance {md}{pair} over {self.clearance_queries} queries"


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class MonitorNode(Node):
    """Checks a JointState stream someone else produces; see the module docstring."""

    def __init__(self, node_name: str = "tmkit_monitor", **kwargs):
        super().__init__(node_name, **kwargs)
        d = ParameterDescriptor
        self.declare_parameter("scene", "panda_blocks", d(description="Bundled scene name or scene YAML path.", read_only=True))
        self.declare_parameter("start", "", d(description="One-waypoint plan file with the initial configuration; empty: the scene's start.", read_only=True))
        self.declare_parameter("summary_period", 1.0, d(
            description="Seconds between running-summary CheckReports; 0 disables.",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0, step=0.0)]))
        self.declare_parameter("clearance_rate", 20.0, d(
            description="Clearance (minimum distance) queries per second at most; 0 disables.",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=10000.0, step=0.0)]))
        self.declare_parameter("reliability", "reliable", d(
            description="QoS reliability of the /joint_states subscription: reliable or best_effort "
                        "(best_effort also hears best-effort publishers).", read_only=True))
        self.declare_parameter("depth", 1000, d(
            description="History depth of the /joint_states subscription.", read_only=True,
            integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)]))
        self.declare_parameter("pose_tolerance", 1e-3, d(
            description="Warn when a Reparent's pose differs from the monitor's own by more than this (m / rad)."))

        self.declare_parameter("check_resolution", 0.01, d(
            description="Largest joint step (rad or m) between checked states on the straight line between received states."))
        self.declare_parameter("velocity_tolerance", VELOCITY_TOLERANCE, d(
            description="A joint velocity implied by consecutive states may exceed the URDF limit by this factor."))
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
        self.check_pub = self.create_publisher(CheckReport, "/tmkit/check", _EVENT_QOS)
        self.create_subscription(JointState, "/joint_states", self._on_joint_state, qos)
        self.create_subscription(Reparent, "/tmkit/reparent", self._on_reparent, _EVENT_QOS)
        period = float(self.get_parameter("summary_period").value)
        if period > 0:
            self.create_timer(period, self.publish_summary)
        self.create_timer(0.25, self._flush_pending)
        self.get_logger().info(
            f"monitor ready: scene {self.scene.name}, {len(self.scene.pairs)} collision pairs, "
            f"clearance at most {rate:g}/s, /joint_states QoS {rel}"
        )

    # ------------------------------------------------------------------ reparents

    def _apply(self, msg: Reparent) -> None:
        try:
            new = self.checker.reparent(self.state, self.q, msg.frame, msg.new_parent)
        except ReparentError as e:
            self.get_logger().error(f"ignored reparent of op {msg.op_index}: {e}")
            return
        self.state = new
        self.stats.reparents += 1
        mine = new.pose(msg.frame)
        p, o = msg.pose.position, msg.pose.orientation
        theirs = pin.XYZQUATToSE3(np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w]))
        given = (p.x, p.y, p.z, o.x, o.y, o.z) != (0.0,) * 6 or o.w not in (0.0, 1.0)
        if given:  # an all-default pose means "not given"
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

    def _on_joint_state(self, msg: JointState) -> None:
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
        self.check_state(stamp)

    def check_state(self, stamp_ns: int) -> bool:
        """Check the current configuration (stamped ``stamp_ns``); report a new violation."""
        q, st, stats = self.q, self.state, self.stats
        stats.states_checked += 1
        prev, self._prev = self._prev, (stamp_ns, q.copy(), st)
        # non-finite values and velocities implied by the step from the previous state
        step = step_violations(self.scene.joint_names, None if prev is None else prev[1], q,
                               (stamp_ns - prev[0]) * 1e-9 if prev is not None else 0.0, self._vlim,
                               float(self.get_parameter("velocity_tolerance").value))
        ok = not step and self.checker.is_valid(q, st)
        resolution = float(self.get_parameter("check_resolution").value)
        if (ok and prev is not None and prev[2] is st and np.isfinite(prev[1]).all()
                and float(np.max(np.abs(q - prev[1]))) > resolution):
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
