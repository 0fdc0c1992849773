"""Test process: mimic a plan execution on the tmkit topics, for the recorder tests.

    rec_publisher.py DUMP_DIR [--rate HZ] [--segment-steps N] [--hold N] [--no-wait] [--ack-every N]

1. Publishes a ``TaskMotionPlan`` on ``/tmkit/plan`` (transient local) and prints
   ``ready``: a recorder started after that must still get it.
2. Waits until ``/joint_states``, ``/tmkit/action``, ``/tmkit/reparent`` and
   ``/tmkit/plan`` have a subscriber (skipped with ``--no-wait``).
3. Streams a fixed plan (seeded): ActionEvent STARTED, JointStates interpolating the
   motion's waypoints linearly at HZ (the waypoints themselves included), Reparent
   events, FINISHED; ``--hold`` static states around every event.  A ``/tmkit/check``
   publisher is created only once streaming started (a topic that appears late);
   CheckReports go out at 10 Hz once it is matched (and one at the end, once matched,
   when the stream ended before that).
   Every 250th JointState is announced as a line ``published N``.  With
   ``--ack-every N``, after every N JointStates the publisher waits until the
   subscribers acknowledged all of them (reliable QoS) and prints ``acked N``; the
   acknowledged counts and their times are kept (``acked.json``).
4. Waits for every sample to be acknowledged, writes ``plan.tmp`` (the executed
   plan), ``positions.npy``, ``stamps.npy``, ``counts.json`` and ``acked.json`` into DUMP_DIR and
   prints the counts as one JSON line.

With ``--depth N`` the JointStates go out keep-last (depth N) instead of keep-all.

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
from tmkit_ros import planmsg

JOINTS = (*tuple(f"panda_joint{i}" for i in range(1, 8)), "panda_finger_joint1")
ARM = JOINTS[:7]
#: a line ``published N`` goes to stdout after every this many JointStates (tests wait for them)
ANNOUNCE_EVERY = 250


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


class Streamer:
    """Publishes the plan's execution at a fixed rate and remembers what went out."""

    def __init__(self, node, opt: argparse.Namespace):
        self.node, self.opt = node, opt
        self.stop = False
        # lossless on the publisher's side: the test asserts that the recorder records every
        # message it is offered, and a KEEP_LAST writer overwrites what a reader starved of CPU
        # has not acknowledged yet (a loss the publisher chose, not the recorder)
        rel = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        self.rel = rel
        # --depth N: JointStates from a keep-last writer of depth N, which overwrites what a
        # starved reader has not acknowledged (the messages a recorder then never receives)
        js_qos = (
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=opt.depth)
            if opt.depth
            else rel
        )
        self.pub_js = node.create_publisher(JointState, "/joint_states", js_qos)
        self.pub_act = node.create_publisher(ActionEvent, "/tmkit/action", rel)
        self.pub_rep = node.create_publisher(ReparentMsg, "/tmkit/reparent", rel)
        self.pub_plan = node.create_publisher(TaskMotionPlan, "/tmkit/plan", latched)
        self.pub_check = None
        self.last_check = 0.0
        self.clock = node.get_clock()
        self.period = 1.0 / opt.rate
        self.next_t = time.monotonic()
        self.positions: list[np.ndarray] = []
        self.stamps: list[int] = []
        #: [JointStates sent, monotonic time] each time every one sent so far was acknowledged
        self.acked: list[list[float]] = []
        self.q = np.zeros(len(JOINTS))
        self.q[7] = 0.02  # the finger, constant
        self.counts = {
            "/joint_states": 0,
            "/tmkit/action": 0,
            "/tmkit/reparent": 0,
            "/tmkit/plan": 0,
            "/tmkit/check": 0,
        }

    @property
    def pubs(self) -> list:
        return [self.pub_js, self.pub_act, self.pub_rep, self.pub_plan]

    def publish_plan(self, plan: pf.Plan) -> None:
        self.pub_plan.publish(planmsg.plan_to_msg(plan, stamp=self.clock.now().to_msg()))
        self.counts["/tmkit/plan"] += 1

    def wait_for_subscribers(self, timeout: float = 30) -> bool:
        deadline = time.monotonic() + timeout
        while not all(p.get_subscription_count() > 0 for p in self.pubs):
            if time.monotonic() > deadline or self.stop:
                return False
            time.sleep(0.02)
        return True

    def tick(self, arm: np.ndarray) -> None:
        """One JointState at the next tick of the rate; every 250th is announced on stdout."""
        now = time.monotonic()
        if self.next_t > now:
            time.sleep(self.next_t - now)
        self.next_t += self.period
        self.q[:7] = arm
        msg = JointState()
        msg.header.stamp = self.clock.now().to_msg()
        msg.name = list(JOINTS)
        msg.position = self.q.tolist()
        self.pub_js.publish(msg)
        self.counts["/joint_states"] += 1
        self.positions.append(self.q.copy())
        self.stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        n = self.counts["/joint_states"]
        if n % ANNOUNCE_EVERY == 0:
            print(f"published {n}", flush=True)
        if self.opt.ack_every and n % self.opt.ack_every == 0:
            self._wait_acked(n)
        self._check(now, msg.header.stamp)

    def _wait_acked(self, n: int) -> None:
        """Wait (in short steps, so that a stop is seen) until every JointState sent was acknowledged."""
        deadline = time.monotonic() + 60
        while not self.stop and time.monotonic() < deadline:
            if self.pub_js.wait_for_all_acked(rclpy.duration.Duration(seconds=0.2)):
                self.acked.append([n, time.monotonic()])
                print(f"acked {n}", flush=True)
                break
        self.next_t = max(self.next_t, time.monotonic())  # the stream goes on from now

    def _check(self, now: float, stamp) -> None:
        if self.pub_check is None and self.counts["/joint_states"] == 50:
            self.pub_check = self.node.create_publisher(CheckReport, "/tmkit/check", self.rel)
        if self.pub_check is not None and self.pub_check.get_subscription_count() > 0 and now - self.last_check >= 0.1:
            self.last_check = now
            rep = CheckReport(ok=True, op_index=-1, waypoint_index=-1, time=float(now), min_distance=0.05)
            rep.header.stamp = stamp
            rep.states_checked = self.counts["/joint_states"]
            self.pub_check.publish(rep)
            self.counts["/tmkit/check"] += 1

    def event(self, msg: object, pub: object, topic: str) -> None:
        msg.header.stamp = self.clock.now().to_msg()  # type: ignore[attr-defined]
        pub.publish(msg)  # type: ignore[attr-defined]
        self.counts[topic] += 1

    def action(self, plan: pf.Plan, i: int, status: int) -> None:
        self.event(ActionEvent(op_index=i, action=plan[i].text, status=status), self.pub_act, "/tmkit/action")

    def motion(self, op: pf.MotionPlan) -> np.ndarray:
        w = op.waypoints
        for a, b in itertools.pairwise(w):
            for s in np.linspace(0.0, 1.0, self.opt.segment_steps, endpoint=False):
                if self.stop:
                    break
                self.tick(a + s * (b - a))
        arm = w[-1].copy()
        self.tick(arm)
        return arm

    def execute(self, plan: pf.Plan, arm: np.ndarray) -> np.ndarray:
        """Stream ``plan`` once from ``arm``; returns where the arm ends."""
        current_action = -1
        for i, op in enumerate(plan):
            if self.stop:
                break
            for _ in range(self.opt.hold):
                self.tick(arm)
            if isinstance(op, pf.Action):
                if current_action >= 0:
                    self.action(plan, current_action, ActionEvent.FINISHED)
                current_action = i
                self.action(plan, i, ActionEvent.STARTED)
            elif isinstance(op, pf.Reparent):
                self.event(
                    ReparentMsg(op_index=i, frame=op.frame, new_parent=op.new_parent), self.pub_rep, "/tmkit/reparent"
                )
            else:
                arm = self.motion(op)
        if current_action >= 0 and not self.stop:
            self.action(plan, current_action, ActionEvent.FINISHED)
        return arm

    def ensure_check_report(self, timeout: float = 60) -> None:
        """At least one CheckReport went out on the late topic, however slowly it was matched."""
        if self.pub_check is None or self.counts["/tmkit/check"] > 0 or self.stop:
            return
        deadline = time.monotonic() + timeout
        while self.pub_check.get_subscription_count() == 0 and time.monotonic() < deadline and not self.stop:
            time.sleep(0.02)
        if self.pub_check.get_subscription_count() > 0:
            self.last_check = 0.0
            self._check(time.monotonic(), self.clock.now().to_msg())

    def wait_for_acks(self) -> None:
        if self.stop:  # stopped early: the recorder may be gone, nobody will acknowledge
            return
        for p in [*self.pubs, *([self.pub_check] if self.pub_check else [])]:
            p.wait_for_all_acked(rclpy.duration.Duration(seconds=5))

    def dump(self, plan: pf.Plan, where: Path) -> None:
        pf.write_file(plan, where / "plan.tmp")
        np.save(where / "positions.npy", np.array(self.positions).reshape(-1, len(JOINTS)))
        np.save(where / "stamps.npy", np.array(self.stamps, dtype=np.int64))
        (where / "counts.json").write_text(json.dumps(self.counts))
        (where / "acked.json").write_text(json.dumps(self.acked))
        print(json.dumps(self.counts), flush=True)


def _options() -> argparse.Namespace:
    ap = argparse.ArgumentParser()
    ap.add_argument("dump", type=Path)
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--segment-steps", type=int, default=120, help="states per waypoint-to-waypoint segment")
    ap.add_argument("--hold", type=int, default=25, help="static states around each event")
    ap.add_argument("--no-wait", action="store_true", help="do not wait for subscribers")
    ap.add_argument("--repeat", type=int, default=1, help="execute the plan this many times")
    ap.add_argument("--ack-every", type=int, default=0, help="wait for acknowledgements every N JointStates")
    ap.add_argument("--depth", type=int, default=0, help="JointStates keep-last with this depth (0: keep all)")
    return ap.parse_args()


def main() -> int:
    opt = _options()
    opt.dump.mkdir(parents=True, exist_ok=True)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("rec_test_publisher")
    st = Streamer(node, opt)

    def on_signal(*_: object) -> None:
        st.stop = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    plan = make_plan()
    st.publish_plan(plan)
    print("ready", flush=True)
    if not opt.no_wait:
        if not st.wait_for_subscribers():
            print("no subscriber appeared", file=sys.stderr)
            return 2
        print("subscribed", flush=True)

    arm = np.zeros(7)
    for _ in range(opt.repeat):
        arm = st.execute(plan, arm)
    for _ in range(opt.hold):
        if st.stop:
            break
        st.tick(arm)
    st.ensure_check_report()
    st.wait_for_acks()
    st.dump(plan, opt.dump)
    # stay until the recorder is gone or a short while passed, so the latched plan stays available
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline and not st.stop:
        time.sleep(0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
