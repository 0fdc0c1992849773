"""Test process: a stream produced by someone else than the executor.

``mon_stream_publisher.py PLAN RATE [SUBSCRIBERS [STEP [REPARENT_NODE]]]`` waits for
SUBSCRIBERS (default 1) matched subscribers on both topics, then publishes the plan's
motions as JointStates, linearly interpolated with at most STEP rad per state, at RATE
Hz, and each reparent as a Reparent stamped with the state it happens at (no pose: the
monitor computes its own). The node is ``test_stream_publisher``; with REPARENT_NODE the
reparents come from a second node of that name (as a robot streams and an executor
announces the plan's reparents).  A first JointState names an unknown joint (twice).  Prints ``base STAMP_NS``
(the stamp of state 0) and ``done N`` on stdout.  Importable: :func:`states`.
"""

from __future__ import annotations

import itertools
import sys
import time

import numpy as np

STEP = 0.004


def states(scene, plan, step: float = STEP) -> tuple[np.ndarray, dict[int, tuple[str, str]]]:
    """Full configurations of the stream, and {index of the state a reparent follows: (frame, parent)}."""
    from tmkit_planner.planfile import MotionPlan, Reparent

    q = scene.start_q.copy()
    out: list[np.ndarray] = []
    reparents: dict[int, tuple[str, str]] = {}
    for op in plan.ops:
        if isinstance(op, Reparent):
            reparents[len(out) - 1] = (op.frame, op.new_parent)
        elif isinstance(op, MotionPlan):
            full = scene.motion_states(op.variables, op.waypoints, q)
            out.append(full[0])
            for a, b in itertools.pairwise(full):
                n = max(1, int(np.ceil(np.abs(b - a).max() / step)))
                for t in np.arange(1, n + 1) / n:
                    out.append(a + t * (b - a))
            q = full[-1]
    return np.array(out), reparents


def main() -> int:
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from tmkit_msgs.msg import Reparent
    from tmkit_planner import planfile
    from tmkit_planner.scene import load_scene

    path, rate = sys.argv[1], float(sys.argv[2])
    want = int(sys.argv[3]) if len(sys.argv) > 3 else 1
    step = float(sys.argv[4]) if len(sys.argv) > 4 else STEP
    reparent_node = sys.argv[5] if len(sys.argv) > 5 else ""
    scene = load_scene("panda_blocks")
    qs, reparents = states(scene, planfile.parse_file(path), step)
    rclpy.init()
    node = rclpy.create_node("test_stream_publisher")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    js_pub = node.create_publisher(JointState, "/joint_states", qos)
    rp_node = rclpy.create_node(reparent_node) if reparent_node else node
    rp_pub = rp_node.create_publisher(Reparent, "/tmkit/reparent", qos)
    deadline = time.monotonic() + 20
    while (
        js_pub.get_subscription_count() < want or rp_pub.get_subscription_count() < want
    ) and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.3)
    bogus = JointState()
    bogus.name = ["bogus_joint", "panda_joint1"]
    bogus.position = [1.0, float(scene.start_q[0])]
    for _ in range(2):
        js_pub.publish(bogus)  # stamp 0: before the stream
    dt = int(1e9 / rate)
    base = node.get_clock().now().nanoseconds + 50_000_000
    print(f"base {base}", flush=True)
    m = JointState()
    m.name = list(scene.joint_names)
    t0 = time.monotonic()
    for k, q in enumerate(qs):
        s = base + k * dt
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(s, 1_000_000_000)
        m.position = q.tolist()
        js_pub.publish(m)
        if k in reparents:
            r = Reparent()
            r.header.stamp.sec, r.header.stamp.nanosec = divmod(s, 1_000_000_000)
            r.frame, r.new_parent = reparents[k]
            r.header.frame_id = r.new_parent
            rp_pub.publish(r)
        wait = t0 + (k + 1) / rate - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    js_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
    rp_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
    print(f"done {len(qs)}", flush=True)
    if rp_node is not node:
        rp_node.destroy_node()
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
