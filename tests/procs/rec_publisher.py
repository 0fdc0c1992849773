"""Test process: mimic a plan execution on the tmkit topics, for the recorder tests.

    rec_publisher.py DUMP_DIR [--rate HZ] [--segment-steps N] [--hold N] [--no-wait]

1. Publishes a ``TaskMotionPlan`` on ``/tmkit/plan`` (transient local) and prints
   ``ready``: a recorder started after that must still get it.
2. Waits until ``/joint_states``, ``/tmkit/action``, ``/tmkit/reparent`` and
   ``/tmkit/plan`` have a subscriber (skipped with ``--no-wait``).
3. Streams a fixed plan (seeded): ActionEvent STARTED, JointStates interpolating the
   motion's waypoints linearly at HZ (the waypoints themselves included), Reparent
   events, FINISHED; ``--hold`` static states around every event.  A ``/tmkit/check``
   publisher is created only once streaming started (a topic that appears late);
   CheckReports go out at 10 Hz once it is matched.
4. Waits for every sample to be acknowledged, writes ``plan.tmp`` (the executed
   plan), ``positions.npy``, ``stamps.npy`` and ``counts.json`` into DUMP_DIR and
   prints the counts as one JSON line.

SIGTERM/SIGINT end the stream early (counts are still written).
"""

from __future__ import annotations

import argparse
import itertools
import json
import signal
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from tmkit_msgs.msg import ActionEvent, CheckReport, TaskMotionPlan
from tmkit_msgs.msg import Reparent as ReparentMsg
from tmkit_planner import planfile as pf
from tmkit_planner.ros import planmsg

JOINTS = (*tuple(f"panda_joint{i}" for i in range(1, 8)), "panda_finger_joint1")
ARM = JOINTS[:7]


def make_plan(seed: int = 3) -> pf.Plan:
    """A pick-and-place-like plan; the finger joint never moves."""
    rng = np.random.default_rng(seed)
    q = np.zeros(7)

    def motion(n: int) -> pf.MotionPlan:
        nonlocal q
        pts = [q.copy()]
        for _ in range(n - 1):
            q = q + rng.uniform(-0.4, 0.4, size=7)
            pts.append(q.copy())
        return pf.MotionPlan(ARM, np.array(pts))

    return pf.Plan(
        [
            pf.Action("PICK-UP block_a"),
            motion(4),
            pf.Reparent("block_a", "panda_hand_tcp"),
            motion(3),
            pf.Action("STACK block_a block_b"),
            motion(5),
            pf.Reparent("block_a", "block_b"),
            motion(2),
        ]
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("dump", type=Path)
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--segment-steps", type=int, default=120, help="states per waypoint-to-waypoint segment")
    ap.add_argument("--hold", type=int, default=25, help="static states around each event")
    ap.add_argument("--no-wait", action="store_true", help="do not wait for subscribers")
    ap.add_argument("--repeat", type=int, default=1, help="execute the plan this many times")
    opt = ap.parse_args()
    opt.dump.mkdir(parents=True, exist_ok=True)

    stop = False

    def on_signal(*_: object) -> None:
        nonlocal stop
        stop = True

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node = rclpy.create_node("rec_test_publisher")
    rel = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub_js = node.create_publisher(JointState, "/joint_states", rel)
    pub_act = node.create_publisher(ActionEvent, "/tmkit/action", rel)
    pub_rep = node.create_publisher(ReparentMsg, "/tmkit/reparent", rel)
    pub_plan = node.create_publisher(TaskMotionPlan, "/tmkit/plan", latched)
    plan = make_plan()
    pub_plan.publish(planmsg.plan_to_msg(plan, stamp=node.get_clock().now().to_msg()))
    counts = {"/joint_states": 0, "/tmkit/action": 0, "/tmkit/reparent": 0, "/tmkit/plan": 1, "/tmkit/check": 0}
    print("ready", flush=True)

    pubs = [pub_js, pub_act, pub_rep, pub_plan]
    if not opt.no_wait:
        deadline = time.monotonic() + 30
        while not all(p.get_subscription_count() > 0 for p in pubs):
            if time.monotonic() > deadline or stop:
                print("no subscriber appeared", file=sys.stderr)
                return 2
            time.sleep(0.02)
        print("subscribed", flush=True)

    clock = node.get_clock()
    period = 1.0 / opt.rate
    next_t = time.monotonic()
    positions: list[np.ndarray] = []
    stamps: list[int] = []
    pub_check = None
    last_check = 0.0
    q = np.zeros(len(JOINTS))
    q[7] = 0.02  # the finger, constant

    def tick(arm: np.ndarray) -> None:
        nonlocal next_t, pub_check, last_check
        now = time.monotonic()
        if next_t > now:
            time.sleep(next_t - now)
        next_t += period
        q[:7] = arm
        msg = JointState()
        msg.header.stamp = clock.now().to_msg()
        msg.name = list(JOINTS)
        msg.position = q.tolist()
        pub_js.publish(msg)
        counts["/joint_states"] += 1
        positions.append(q.copy())
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        if pub_check is None and counts["/joint_states"] == 50:
            pub_check = node.create_publisher(CheckReport, "/tmkit/check", rel)
        if pub_check is not None and pub_check.get_subscription_count() > 0 and now - last_check >= 0.1:
            last_check = now
            rep = CheckReport(ok=True, op_index=-1, waypoint_index=-1, time=float(now), min_distance=0.05)
            rep.header.stamp = msg.header.stamp
            rep.states_checked = counts["/joint_states"]
            pub_check.publish(rep)
            counts["/tmkit/check"] += 1

    def event(msg: object, pub: object, topic: str) -> None:
        msg.header.stamp = clock.now().to_msg()  # type: ignore[attr-defined]
        pub.publish(msg)  # type: ignore[attr-defined]
        counts[topic] += 1

    arm = np.zeros(7)
    for _ in range(opt.repeat):
        current_action = -1
        for i, op in enumerate(plan):
            if stop:
                break
            for _ in range(opt.hold):
                tick(arm)
            if isinstance(op, pf.Action):
                if current_action >= 0:
                    event(
                        ActionEvent(
                            op_index=current_action, action=plan[current_action].text, status=ActionEvent.FINISHED
                        ),
                        pub_act,
                        "/tmkit/action",
                    )
                current_action = i
                event(ActionEvent(op_index=i, action=op.text, status=ActionEvent.STARTED), pub_act, "/tmkit/action")
            elif isinstance(op, pf.Reparent):
                event(ReparentMsg(op_index=i, frame=op.frame, new_parent=op.new_parent), pub_rep, "/tmkit/reparent")
            else:
                w = op.waypoints
                for a, b in itertools.pairwise(w):
                    for s in np.linspace(0.0, 1.0, opt.segment_steps, endpoint=False):
                        if stop:
                            break
                        tick(a + s * (b - a))
                arm = w[-1].copy()
                tick(arm)
        if current_action >= 0 and not stop:
            event(
                ActionEvent(op_index=current_action, action=plan[current_action].text, status=ActionEvent.FINISHED),
                pub_act,
                "/tmkit/action",
            )
    for _ in range(opt.hold):
        if stop:
            break
        tick(arm)

    if not stop:  # stopped early: the recorder may be gone, nobody will acknowledge
        for p in [*pubs, *([pub_check] if pub_check else [])]:
            p.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
    pf.write_file(plan, opt.dump / "plan.tmp")
    np.save(opt.dump / "positions.npy", np.array(positions).reshape(-1, len(JOINTS)))
    np.save(opt.dump / "stamps.npy", np.array(stamps, dtype=np.int64))
    (opt.dump / "counts.json").write_text(json.dumps(counts))
    print(json.dumps(counts), flush=True)
    # stay until the recorder is gone or a short while passed, so the latched plan stays available
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline and not stop:
        time.sleep(0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
