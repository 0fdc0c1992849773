"""Benchmark: stream a long plan at 1 kHz with every state checked, measured at both ends.

``run(duration, rate)`` builds a collision-free panda_blocks plan at least
``duration`` seconds long, runs the executor streaming in this process (an
:class:`~tmkit_executor.ros.executor_node.ExecutorNode` with the same publishers,
online checking and the 10 Hz marker timer) and a subscriber in another process
(``python -m tmkit_executor.bench.stream --subscribe ...``), and returns:

* ``rate_hz`` -- achieved publication rate (ticks over the publication span);
* ``period_jitter_p50_us`` / ``period_jitter_p99_us`` -- percentiles of
  ``|actual period - 1/rate|`` between consecutive publications;
* ``deadline_lateness_p99_us`` / ``deadline_lateness_max_us`` -- publication
  time minus the absolute deadline ``t0 + k/rate``;
* ``missed_ticks`` -- ticks published more than one period late;
* ``checks_per_s`` -- states checked per second of streaming (every state is
  checked), ``check_us_per_state`` and ``check_capacity_per_s`` (checks per
  second of checking time alone);
* ``received`` / ``lost`` and ``subscriber_period_jitter_p50_us`` /
  ``..._p99_us`` -- measured by the subscriber process from receive times.

DDS stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from typing import Any

import numpy as np

__all__ = ["bench_plan", "run"]


def bench_plan(duration: float, rate: float):
    """A panda_blocks plan of one action and motions sweeping the arm, at least ``duration`` s long."""
    from tmkit_planner.planfile import Action, MotionPlan, Plan
    from tmkit_planner.scene import load_scene

    from ..stream import build_schedule

    scene = load_scene("panda_blocks")
    names = scene.group
    ready = scene.group_values(scene.start_q)
    # a smooth sweep of joints 1, 2 and 4 around the ready pose (clear of table and floor)
    n = 24
    s = np.sin(np.linspace(0.0, 2 * np.pi, n + 1))
    c = 1 - np.cos(np.linspace(0.0, 2 * np.pi, n + 1))
    loop = np.repeat(ready[None, :], n + 1, axis=0)
    loop[:, 0] += 1.2 * s
    loop[:, 1] -= 0.15 * c
    loop[:, 3] += 0.2 * c
    ops: list = [Action("SWEEP")]
    plan = Plan([*ops, MotionPlan(names, loop)])
    one = build_schedule(scene, plan, rate=rate).duration
    reps = max(1, int(np.ceil(duration / max(one, 1e-9))))
    ops += [MotionPlan(names, loop) for _ in range(reps)]
    return scene, Plan(ops)


def _fast_executor():
    """The executor for the measuring subscriber (spin() reuses its wait set)."""
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def _subscriber(out: str, expect: int, rate: float, timeout: float) -> int:
    """The measuring subscriber (another process): receive times of every JointState."""
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from tmkit_ros.interfaces import JOINT_STATES_TOPIC, stamp_to_ns

    rclpy.init()
    node = rclpy.create_node("tmkit_bench_stream_subscriber")
    recv = np.zeros(expect + 16, dtype=np.int64)
    stamps = np.zeros(expect + 16, dtype=np.int64)
    count = [0]

    def cb(msg: JointState) -> None:
        i = count[0]
        if i < recv.shape[0]:
            recv[i] = time.monotonic_ns()
            stamps[i] = stamp_to_ns(msg.header.stamp)
        count[0] = i + 1

    # deeper than JOINT_STATE_QOS on purpose: the measuring reader must lose no sample while
    # its Python callback lags behind a 1 kHz stream (1000 samples: a second of slack)
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, JOINT_STATES_TOPIC, cb, qos)
    ex = _fast_executor()
    ex.add_node(node)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    print("ready", flush=True)
    deadline = time.monotonic() + timeout
    last_n, last_change = 0, time.monotonic()
    while time.monotonic() < deadline and count[0] < expect:
        time.sleep(0.05)
        if count[0] != last_n:
            last_n, last_change = count[0], time.monotonic()
        elif last_n and time.monotonic() - last_change > 3.0:
            break
    ex.shutdown()
    n = min(count[0], recv.shape[0])
    r, st = recv[:n], stamps[:n]
    ticks = np.unique(np.rint((st - st.min()) * rate / 1e9).astype(np.int64)) if n else np.zeros(0)
    d = np.diff(r) if n > 1 else np.zeros(0)
    dev = np.abs(d - 1e9 / rate)
    res = {
        "received": int(count[0]),
        "unique": int(ticks.size),
        "lost": int(max(expect - ticks.size, 0)),
        "period_jitter_p50_us": float(np.percentile(dev, 50) / 1e3) if d.size else 0.0,
        "period_jitter_p99_us": float(np.percentile(dev, 99) / 1e3) if d.size else 0.0,
        "rate_hz": float((n - 1) / ((r[-1] - r[0]) * 1e-9)) if n > 1 else 0.0,
    }
    with open(out, "w") as f:
        json.dump(res, f)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def run(duration: float = 20.0, rate: float = 1000.0, priority: int = 0) -> dict[str, Any]:
    """Stream a plan of at least ``duration`` s at ``rate`` Hz; see the module docstring.

    ``priority`` > 0 runs the stream thread under SCHED_FIFO (the executor's
    ``stream_priority`` parameter); 0 is normal scheduling.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ..ros.executor_node import ExecutionRequest, ExecutorNode
    from ..stream import build_schedule

    scene, plan = bench_plan(duration, rate)
    expect = len(build_schedule(scene, plan, rate=rate))
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "sub.json")
        sub = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "tmkit_executor.bench.stream",
                "--subscribe",
                out,
                str(expect),
                str(rate),
                str(duration * 2 + 60),
            ],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert sub.stdout is not None
            if sub.stdout.readline().strip() != "ready":
                raise RuntimeError("benchmark subscriber did not start")
            old_switch = sys.getswitchinterval()
            sys.setswitchinterval(0.0005)
            context = rclpy.Context()
            rclpy.init(context=context)
            node = ExecutorNode(
                "tmkit_bench_stream",
                serve=False,
                context=context,
                parameter_overrides=[
                    Parameter("scene", value="panda_blocks"),
                    Parameter("rate", value=float(rate)),
                    Parameter("idle_rate", value=0.0),
                    Parameter("marker_rate", value=10.0),
                    Parameter("stream_priority", value=int(priority)),
                ],
            )
            ex = SingleThreadedExecutor(context=context)
            ex.add_node(node)
            spin = threading.Thread(target=ex.spin, daemon=True)
            spin.start()
            t_wait = time.monotonic() + 20
            while node.joint_state_pub.get_subscription_count() < 1 and time.monotonic() < t_wait:
                time.sleep(0.05)
            time.sleep(0.5)
            job = node.start_job(ExecutionRequest(plan=plan, source="bench"))
            result = job.wait()
            node.joint_state_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
            sub.wait(timeout=30)
            with open(out) as f:
                sres = json.load(f)
        finally:
            if sub.poll() is None:
                sub.kill()
                sub.wait()
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        sys.setswitchinterval(old_switch)
    assert result is not None and result.stream is not None, "the benchmark plan did not stream"
    sr = result.stream
    period_ns = 1e9 / rate
    actual = np.arange(sr.ticks) * period_ns + sr.lateness_ns
    d = np.abs(np.diff(actual) - period_ns)
    return {
        "duration_s": round(sr.ticks / rate, 3),
        "rate_target_hz": rate,
        "rate_hz": round(float((sr.ticks - 1) / ((actual[-1] - actual[0]) * 1e-9)), 2) if sr.ticks > 1 else 0.0,
        "states": sr.ticks,
        "status": result.status,
        "period_jitter_p50_us": round(float(np.percentile(d, 50) / 1e3), 1),
        "period_jitter_p99_us": round(float(np.percentile(d, 99) / 1e3), 1),
        "deadline_lateness_p99_us": round(sr.jitter_percentile_us(99), 1),
        "deadline_lateness_max_us": round(sr.jitter_percentile_us(100), 1),
        "missed_ticks": sr.missed_ticks,
        "checks_per_s": round(sr.checks / sr.wall_s, 1),
        "states_checked": sr.checks,
        "check_us_per_state": round(sr.check_s / max(sr.checks, 1) * 1e6, 1),
        "check_capacity_per_s": round(sr.checks / sr.check_s, 0) if sr.check_s else 0.0,
        "received": sres["received"],
        "lost": sres["lost"],
        "subscriber_rate_hz": round(sres["rate_hz"], 2),
        "subscriber_period_jitter_p50_us": round(sres["period_jitter_p50_us"], 1),
        "subscriber_period_jitter_p99_us": round(sres["period_jitter_p99_us"], 1),
        "stream_priority": int(priority),
        "cpus": os.cpu_count(),
    }


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "--subscribe":
        raise SystemExit(_subscriber(sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])))
    d = float(sys.argv[1]) if len(sys.argv) > 1 else 20.0
    r = float(sys.argv[2]) if len(sys.argv) > 2 else 1000.0
    prio = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    print(json.dumps(run(d, r, prio), indent=2))
