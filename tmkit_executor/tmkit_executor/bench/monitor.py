"""Benchmark: does the monitor keep up with a 1 kHz stream, alone and beside a CPU-bound process?

``run(duration, rate)`` starts the monitor node (``tmkit node monitor`` on panda_blocks,
``stream_source:=*``) as a process of its own, publishes a clear sweep of the arm on
``joint_states`` from this process at ``rate`` Hz for ``duration`` seconds, stops the
monitor (SIGINT: it works through its backlog, then logs its counts) and reads the counts
it logged (``monitor counts: {JSON}``).  Once with the machine as it is, once beside a
process that keeps one core busy.  One row per run: states published, received, checked,
skipped inside certified spans, left at stop, lost before arrival, uncertified steps,
violations, the largest lag, the monitor's CPU time per state while the stream ran, and
whether every received state was checked one by one.

DDS stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``); the domain is the
caller's ``ROS_DOMAIN_ID``.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["run"]

#: Seconds the monitor may take to start and subscribe.
START_LIMIT = 90.0


def _busy(stop) -> None:
    """Keep one core busy until ``stop`` is set (the CPU-bound neighbour)."""
    x = 0
    while not stop.is_set():
        for _ in range(100_000):
            x = (x * 1103515245 + 12345) & 0x7FFFFFFF


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of a live process (Linux /proc), None elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _counts(log: Path) -> dict | None:
    for line in reversed(log.read_text(errors="replace").splitlines()):
        if line.startswith("monitor counts: "):
            return json.loads(line.removeprefix("monitor counts: "))
    return None


def _one(duration: float, rate: float, busy: bool) -> dict:
    import numpy as np
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from tmkit_planner.scene import load_scene
    from tmkit_ros.interfaces import JOINT_STATES_TOPIC, ns_to_stamp
    from tmkit_ros.planmsg import f64_array

    scene = load_scene("panda_blocks")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    with tempfile.TemporaryDirectory(prefix="tmkit-bench-monitor-") as tmp:
        log = Path(tmp) / "monitor.log"
        with open(log, "w") as f:
            mon = subprocess.Popen(
                [sys.executable, "-m", "tmkit_cli", "node", "monitor", "--ros-args", "-p", "scene:=panda_blocks",
                 "-p", "stream_source:='*'", "-p", "summary_period:=0.0"],
                env=env, stdout=f, stderr=subprocess.STDOUT,
            )  # fmt: skip
        stop = multiprocessing.Event()
        hog = multiprocessing.Process(target=_busy, args=(stop,), daemon=True) if busy else None
        rclpy.init(domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
        node = rclpy.create_node("tmkit_bench_monitor_stream")
        try:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            pub = node.create_publisher(JointState, JOINT_STATES_TOPIC, qos)
            deadline = time.monotonic() + START_LIMIT
            while pub.get_subscription_count() < 1:
                if mon.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"the monitor did not subscribe: {log.read_text()[-2000:]}")
                rclpy.spin_once(node, timeout_sec=0.05)
            time.sleep(1.0)  # the monitor learns this publisher's node (its sender lookup)
            if hog is not None:
                hog.start()
            cpu0 = _cpu_seconds(mon.pid)
            msg = JointState()
            msg.name = list(scene.joint_names)
            q0 = scene.start_q.copy()
            n = int(duration * rate)
            t0 = time.monotonic()
            stamp0 = node.get_clock().now().nanoseconds
            late = 0
            for k in range(n):
                due = t0 + k / rate
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                elif wait < -1.0 / rate:
                    late += 1
                t = k / rate
                q = q0.copy()
                q[0] += 0.5 * math.sin(2.0 * t)  # 1 rad/s at most, clear of table and floor
                q[3] += 0.2 * (1 - math.cos(2.0 * t))
                msg.header.stamp = ns_to_stamp(stamp0 + round(t * 1e9))
                msg.position = f64_array(np.asarray(q))
                pub.publish(msg)
            wall = time.monotonic() - t0
            time.sleep(0.5)
            cpu1 = _cpu_seconds(mon.pid)
            cpu = None if cpu0 is None or cpu1 is None else cpu1 - cpu0
        finally:
            stop.set()
            if hog is not None and hog.is_alive():
                hog.join(timeout=5.0)
            node.destroy_node()
            rclpy.try_shutdown()
            if mon.poll() is None:
                mon.send_signal(signal.SIGINT)
            try:
                mon.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                mon.kill()
                mon.wait()
        counts = _counts(log)
        if counts is None:
            raise RuntimeError(f"the monitor logged no counts: {log.read_text()[-2000:]}")
    return {
        "neighbour": "one busy core" if busy else "none",
        "published": n,
        "publish_rate_hz": round(n / wall, 1),
        "late_ticks": late,
        "received": counts["received"],
        "checked": counts["checked"],
        "skipped": counts["skipped"],
        "left": counts["left"],
        "lost": counts["lost"],
        "uncertified_steps": counts["uncertified_steps"],
        "violations": counts["violations"],
        "max_lag_ms": round(1e3 * counts["max_lag_s"], 1),
        "monitor_cpu_us_per_state": None if cpu is None else round(1e6 * cpu / n, 1),
        "all_checked": counts["checked"] == counts["received"],
    }


def run(duration: float = 10.0, rate: float = 1000.0) -> dict:
    """One row alone and one beside a CPU-bound process (see the module docstring)."""
    rows = [_one(duration, rate, busy=False), _one(duration, rate, busy=True)]
    return {
        "rate_hz": rate,
        "duration_s": duration,
        "cpus": os.cpu_count(),
        "runs": rows,
        "all_checked": all(r["all_checked"] for r in rows),
    }


if __name__ == "__main__":
    print(json.dumps(run()))
