"""Benchmark: record 1 kHz JointStates plus events with no loss, and at what cost.

:func:`run` starts the recorder node and a publisher in two separate processes (real
DDS on loopback): the publisher streams ``sensor_msgs/JointState`` (9 joints) at
``rate`` Hz for ``duration`` seconds, plus ``tmkit_msgs`` ActionEvent and Reparent
events at 2 Hz each and CheckReports at 10 Hz.  It reports what was published and
recorded per topic, the loss (must be 0), the recorder process's CPU use over the
streaming window (``utime + stime`` from ``/proc/PID/stat``, in percent of one core)
and the bag's growth rate.  A second run kills the recorder with SIGKILL in the middle
of the stream: the bag must open as it is with rosbags, and the JointStates published
before the kill but missing from it are reported (``kill9_lost``; the flush period,
0.5 s, bounds them).

``python -m tmkit_executor.bench.record --publish SECONDS RATE`` is the publisher.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["run"]


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (all its threads), from /proc."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2 :].split()
    # fields[0] is field 3 (state); utime and stime are fields 14 and 15
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _readline(proc: subprocess.Popen, timeout: float) -> str:
    """Next stdout line of ``proc``; raises on timeout or exit."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)  # type: ignore[arg-type]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if sel.select(timeout=0.1):
            line = proc.stdout.readline()  # type: ignore[union-attr]
            if line:
                return line.strip()
            break
        if proc.poll() is not None:
            break
    raise RuntimeError(f"benchmark process {proc.args!r} gave no output: {proc.stderr.read() if proc.stderr else ''}")


def _start_recorder(out: Path, storage: str, stderr) -> subprocess.Popen:
    """The recorder node in its own process, writing ``out``."""
    args = ["--ros-args", "-p", f"output:={out}", "-p", f"storage:={storage}", "--log-level", "warn"]
    return subprocess.Popen(
        [sys.executable, "-m", "tmkit_executor.ros.recorder_node", *args],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=stderr,
        text=True,
    )


def _start_publisher(duration: float, rate: float) -> subprocess.Popen:
    """This module's publisher (``--publish``) in its own process."""
    return subprocess.Popen(
        [sys.executable, "-m", "tmkit_executor.bench.record", "--publish", str(duration), str(rate)],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _kill_run(duration: float, rate: float, storage: str, tmp: str) -> dict:
    """Stream, kill the recorder with SIGKILL at 60% of the stream, read the bag as it is."""
    out = Path(tmp) / "killed_bag"
    rec = _start_recorder(out, storage, stderr=subprocess.DEVNULL)
    pub = _start_publisher(duration, rate)
    try:
        if _readline(pub, 60) != "start":
            raise RuntimeError("publisher did not start")
        t_start = time.monotonic()
        time.sleep(0.6 * duration)
        t_kill = time.monotonic()
        rec.kill()
        rec.wait(timeout=30)
        pub.wait(timeout=duration + 60)
    finally:
        for p in (pub, rec):
            if p.poll() is None:
                p.kill()
                p.wait()
    from rosbags.rosbag2 import Reader

    try:
        with Reader(out) as r:
            conns = [c for c in r.connections if c.topic == "/joint_states"]
            recorded = sum(1 for _ in r.messages(connections=conns))
        opens = True
    except Exception:
        recorded, opens = 0, False
    # message k leaves the publisher at start + k / rate (it paces itself on the monotonic clock)
    before_kill = int((t_kill - t_start) * rate)
    lost = max(0, before_kill - recorded)
    return {
        "kill9_opens_as_is": opens,
        "kill9_published_before_kill": before_kill,
        "kill9_recorded": recorded,
        "kill9_lost": lost,
        "kill9_lost_s": round(lost / rate, 3),
    }


def run(duration: float = 20.0, rate: float = 1000.0, storage: str = "mcap") -> dict:
    """Record ``rate`` Hz JointStates plus events for ``duration`` s; see the module doc."""
    if not duration > 0 or not rate > 0:
        raise ValueError("duration and rate must be positive")
    with tempfile.TemporaryDirectory(prefix="tmkit-bench-record-") as tmp:
        out = Path(tmp) / "bench_bag"
        rec = _start_recorder(out, storage, stderr=subprocess.PIPE)
        pub = _start_publisher(duration, rate)
        try:
            if _readline(pub, 60) != "start":
                raise RuntimeError("publisher did not start")
            cpu0, t0 = _cpu_seconds(rec.pid), time.monotonic()
            published = json.loads(_readline(pub, duration + 60))
            cpu1, t1 = _cpu_seconds(rec.pid), time.monotonic()
            pub.wait(timeout=30)
            time.sleep(0.5)
            rec.send_signal(signal.SIGINT)
            rc = rec.wait(timeout=60)
            if rc != 0:
                raise RuntimeError(f"recorder exited with {rc}: {rec.stderr.read() if rec.stderr else ''}")
        finally:
            for p in (pub, rec):
                if p.poll() is None:
                    p.kill()
                    p.wait()
        from ..bag.info import bag_info

        info = bag_info(out)
        recorded = info.counts()
        killed = _kill_run(min(duration, 10.0), rate, storage, tmp)
        stream_s = published.pop("_seconds")
        lost = {t: n - recorded.get(t, 0) for t, n in published.items()}
        return {
            "duration_s": round(stream_s, 3),
            "rate_hz": rate,
            "joint_states_hz": round(published["/joint_states"] / stream_s, 1),
            "storage": storage,
            "published": sum(published.values()),
            "recorded": sum(recorded.get(t, 0) for t in published),
            "lost": sum(lost.values()),
            "per_topic": {t: {"published": n, "recorded": recorded.get(t, 0)} for t, n in published.items()},
            "recorder_cpu_percent": round(100.0 * (cpu1 - cpu0) / (t1 - t0), 1),
            "bytes_per_s": round(info.size_bytes / stream_s),
            "bag_bytes": info.size_bytes,
            "sigint_lost": sum(lost.values()),
            **killed,
        }


def _publish(duration: float, rate: float) -> int:
    """The benchmark's publisher process."""
    import rclpy
    from sensor_msgs.msg import JointState

    from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent, TaskMotionPlan
    from tmkit_ros.interfaces import (
        ACTION_TOPIC,
        CHECK_TOPIC,
        EVENT_QOS,
        JOINT_STATE_QOS,
        JOINT_STATES_TOPIC,
        PLAN_QOS,
        PLAN_TOPIC,
        REPARENT_TOPIC,
    )

    rclpy.init()
    node = rclpy.create_node("tmkit_bench_record_publisher")
    # the executor's topics with the executor's QoS (in the root namespace, as the recorder sees them)
    pubs = {
        f"/{JOINT_STATES_TOPIC}": node.create_publisher(JointState, JOINT_STATES_TOPIC, JOINT_STATE_QOS),
        f"/{ACTION_TOPIC}": node.create_publisher(ActionEvent, ACTION_TOPIC, EVENT_QOS),
        f"/{REPARENT_TOPIC}": node.create_publisher(Reparent, REPARENT_TOPIC, EVENT_QOS),
        f"/{CHECK_TOPIC}": node.create_publisher(CheckReport, CHECK_TOPIC, EVENT_QOS),
        f"/{PLAN_TOPIC}": node.create_publisher(TaskMotionPlan, PLAN_TOPIC, PLAN_QOS),
    }
    counts = dict.fromkeys(pubs, 0)
    pubs["/tmkit/plan"].publish(TaskMotionPlan())
    counts["/tmkit/plan"] = 1
    deadline = time.monotonic() + 60
    while not all(p.get_subscription_count() for p in pubs.values()):
        if time.monotonic() > deadline:
            print("no recorder", file=sys.stderr)
            return 2
        time.sleep(0.02)
    print("start", flush=True)
    names = [f"panda_joint{i}" for i in range(1, 8)] + ["panda_finger_joint1", "panda_finger_joint2"]
    clock = node.get_clock()
    period = 1.0 / rate
    n_total = int(round(duration * rate))
    every_action = max(1, int(rate / 2))
    every_check = max(1, int(rate / 10))
    start = time.monotonic()
    for k in range(n_total):
        target = start + k * period
        now = time.monotonic()
        if target > now:
            time.sleep(target - now)
        stamp = clock.now().to_msg()
        msg = JointState(name=names, position=[0.001 * k + j for j in range(9)])
        msg.header.stamp = stamp
        pubs["/joint_states"].publish(msg)
        counts["/joint_states"] += 1
        if k % every_action == 0:
            ev = ActionEvent(op_index=k, action="PICK-UP block_a", status=ActionEvent.STARTED)
            ev.header.stamp = stamp
            pubs["/tmkit/action"].publish(ev)
            rp = Reparent(op_index=k, frame="block_a", new_parent="panda_hand_tcp")
            rp.header.stamp = stamp
            pubs["/tmkit/reparent"].publish(rp)
            counts["/tmkit/action"] += 1
            counts["/tmkit/reparent"] += 1
        if k % every_check == 0:
            pubs["/tmkit/check"].publish(CheckReport(ok=True, op_index=-1, states_checked=k))
            counts["/tmkit/check"] += 1
    seconds = time.monotonic() - start
    for p in pubs.values():
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    print(json.dumps({**counts, "_seconds": seconds}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--publish":
        raise SystemExit(_publish(float(sys.argv[2]), float(sys.argv[3])))
    print(json.dumps(run(*(float(a) for a in sys.argv[1:3]))))
