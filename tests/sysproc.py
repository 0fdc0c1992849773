"""What the system tests share: starting and ending real processes, and an rclpy client in the test.

Processes (every one in this test run's DDS domain, on loopback):

* :func:`start` any command; :func:`start_proc` a test process ``tests/procs/NAME.py``;
  :func:`start_tmkit` the ``tmkit`` command (``tmkit node NAME`` included);
  :func:`start_exec_node` the executor node; :func:`start_planner` a planner node, ready;
* :func:`expect_line` waits for a line on a process's stdout (an event, not a sleep);
* :func:`finish` signals a process and collects its exit status and stderr;
  :func:`stop_proc` ends it whatever it does.

:class:`Ros` is one rclpy node in the test process that records the executor's topics and
holds an ExecutePlan action client.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from tmkit_executor import bag as bags
from tmkit_msgs.action import ExecutePlan
from tmkit_msgs.msg import ActionEvent, CheckReport, Reparent
from tmkit_ros.actions import ActionClient
from tmkit_ros.interfaces import stamp_to_ns
from tmkit_ros.nodeutil import destroy_node

PROCS = Path(__file__).resolve().parent / "procs"
TMKIT = shutil.which("tmkit")


# --------------------------------------------------------------------------- processes
def proc_env() -> dict[str, str]:
    """The environment of a test's child process: this process's, DDS on loopback."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@contextlib.contextmanager
def cpu_bound(n: int):
    """``n`` processes that keep a core busy each, for the block's duration."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for h in hogs:
            h.kill()
            h.wait()


def start(cmd: list[str], *, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw) -> subprocess.Popen:
    """Start ``cmd`` (text pipes unless told otherwise) in the test's environment."""
    return subprocess.Popen(
        [str(c) for c in cmd], env=kw.pop("env", None) or proc_env(), stdout=stdout, stderr=stderr, text=True, **kw
    )


def proc_cmd(name: str, *args: object) -> list[str]:
    """The command line of the test process ``tests/procs/NAME.py ARGS...``."""
    return [sys.executable, str(PROCS / f"{name}.py"), *map(str, args)]


def start_proc(name: str, *args: object, **kw) -> subprocess.Popen:
    """Start the test process ``tests/procs/NAME.py ARGS...``."""
    return start(proc_cmd(name, *args), **kw)


def tmkit_cmd(*args: object, ns: str = "") -> list[str]:
    """``tmkit [--namespace NS] ARGS...``."""
    assert TMKIT, "the tmkit command is not on PATH (source env.sh)"
    return [TMKIT, *(["--namespace", ns] if ns else []), *map(str, args)]


def start_tmkit(*args: object, ns: str = "", **kw) -> subprocess.Popen:
    """Start ``tmkit [--namespace NS] ARGS...``."""
    return start(tmkit_cmd(*args, ns=ns), **kw)


def start_exec_node(*ros_args: str) -> subprocess.Popen:
    """Start the executor node (tests/procs/exec_node.py) with ROS arguments."""
    return start_proc("exec_node", "--ros-args", *ros_args)


def start_planner(*ros_args: str, timeout: float = 60) -> subprocess.Popen:
    """Start ``tmkit node planner --ros-args ROS_ARGS...`` and wait until it says it is ready.

    It plans deterministically (bounded by work, not wall time: the same plans on any machine
    load) unless ``ROS_ARGS`` set ``deterministic`` themselves."""
    p = start_tmkit("node", "planner", "--ros-args", "-p", "deterministic:=true", *ros_args, stderr=subprocess.STDOUT)
    expect_line(p, "ready:", timeout=timeout, contains=True)
    return p


def expect_line(
    p: subprocess.Popen, text: str, timeout: float = 30, *, contains: bool = False, prefix: bool = False
) -> str:
    """Read ``p``'s stdout until a line that is ``text`` (or holds it, or begins with it); returns that line.

    Other lines are skipped: the middleware may log to stdout too (Fast DDS prints its
    transport errors there, e.g. a shared-memory port another process still holds locked).

    The process is killed and the test fails with its output when the line does not come:
    the process exits first or ``timeout`` seconds pass.
    """
    assert p.stdout is not None
    found: list[str] = []
    seen: list[str] = []

    def read() -> None:
        for line in p.stdout:
            seen.append(line)
            if (text in line) if contains else line.startswith(text) if prefix else (line.strip() == text):
                found.append(line)
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout)
    if found:
        return found[0]
    p.kill()
    err = p.stderr.read() if p.stderr is not None else ""
    raise AssertionError(f"{p.args}: no {text!r} line; output:\n{''.join(seen)}{err}")


def finish(p: subprocess.Popen, sig: int | None = signal.SIGINT, timeout: float = 30) -> tuple[int, str]:
    """Send ``sig`` (None: none, wait for the process to end by itself); returns (exit status, stderr)."""
    if sig is not None:
        p.send_signal(sig)
    try:
        _, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
        raise AssertionError(f"{p.args} did not end: {err}") from None
    return p.returncode, err or ""


def stop_proc(p: subprocess.Popen) -> str:
    """Terminate ``p`` (kill after 10 s) and return its stderr."""
    if p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    if p.stderr is None or p.stderr.closed:
        return ""
    return p.stderr.read()


# --------------------------------------------------------------------------- recordings
def published(dump: Path) -> dict[str, int]:
    """Per-topic counts of what ``tests/procs/rec_publisher.py`` published (its DUMP_DIR)."""
    return json.loads((dump / "counts.json").read_text())


def bag_joint_states(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Positions (one row a state) and stamps (ns) of the ``/joint_states`` recorded in a bag."""
    msgs = [deserialize_message(m.data, JointState) for m in bags.read_messages(path, ["/joint_states"])]
    pos = np.array([m.position for m in msgs]).reshape(len(msgs), -1)
    stamps = np.array([ns(m.header.stamp) for m in msgs], dtype=np.int64)
    return pos, stamps


# --------------------------------------------------------------------------- a client in the test
#: what the recording subscriptions of :class:`Ros` use: reliable, deep enough for a whole test
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE)


def ns(stamp) -> int:
    """A ``builtin_interfaces/Time`` in nanoseconds."""
    return stamp_to_ns(stamp)


@dataclass
class Recorded:
    joint_states: list[tuple[int, tuple[str, ...], tuple[float, ...]]] = field(default_factory=list)
    reparents: list[Reparent] = field(default_factory=list)
    actions: list[ActionEvent] = field(default_factory=list)
    checks: list[CheckReport] = field(default_factory=list)


class Ros:
    """One rclpy context and node in the test process, spun on a background thread: it records
    joint_states, tmkit/reparent, tmkit/action and tmkit/check, and holds an ExecutePlan client."""

    def __init__(self, name: str = "tmkit_test"):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.rec = Recorded()
        self.lock = threading.Lock()
        n, qos = self.node, QOS
        n.create_subscription(JointState, "/joint_states", self._js, qos)
        n.create_subscription(Reparent, "/tmkit/reparent", lambda m: self._add("reparents", m), qos)
        n.create_subscription(ActionEvent, "/tmkit/action", lambda m: self._add("actions", m), qos)
        n.create_subscription(CheckReport, "/tmkit/check", lambda m: self._add("checks", m), qos)
        self.client = ActionClient(n, ExecutePlan, "/tmkit/execute_plan")
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _js(self, m: JointState) -> None:
        with self.lock:
            self.rec.joint_states.append((ns(m.header.stamp), tuple(m.name), tuple(m.position)))

    def _add(self, what: str, m) -> None:
        with self.lock:
            getattr(self.rec, what).append(m)

    def clear(self) -> None:
        with self.lock:
            self.rec = Recorded()

    def wait_for(self, pred, timeout: float = 20.0, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred():
                return
            time.sleep(0.02)
        raise AssertionError(f"timed out waiting for {what}")

    def wait_more_joint_states(self, n: int, timeout: float = 20.0) -> None:
        """Wait until ``n`` more joint states than now have arrived."""
        have = len(self.rec.joint_states)
        self.wait_for(lambda: len(self.rec.joint_states) >= have + n, timeout, f"{n} more joint states")

    def idle_q(self, joint_names, timeout: float = 20.0) -> np.ndarray:
        """The robot's configuration now, in the order of ``joint_names``, from fresh idle states.

        Idle states repeat one configuration: two equal states in a row after the record is
        cleared, not the first to arrive (on a loaded machine that may still be one of the
        last motion's states, delivered late)."""
        self.clear()

        def idle() -> bool:
            js = self.rec.joint_states
            return len(js) >= 2 and js[-1][1:] == js[-2][1:]

        self.wait_for(idle, timeout, "two equal idle joint states")
        _, names, pos = self.rec.joint_states[-1]
        by_name = dict(zip(names, pos, strict=True))
        return np.array([by_name[n] for n in joint_names])

    def wait_publishers(self, topic: str, n: int = 1, timeout: float = 20.0) -> None:
        self.wait_for(lambda: self.node.count_publishers(topic) >= n, timeout, f"{n} publishers on {topic}")

    def wait_subscribers(self, topic: str, n: int = 1, timeout: float = 20.0) -> None:
        self.wait_for(lambda: self.node.count_subscribers(topic) >= n, timeout, f"{n} subscribers on {topic}")

    def send_goal(self, goal: ExecutePlan.Goal, feedback: list | None = None, timeout: float = 20.0):
        """Send a goal; returns the goal handle (accepted or not)."""
        assert self.client.wait_for_server(timeout_sec=timeout), "no /tmkit/execute_plan server"
        fut = self.client.send_goal_async(goal, feedback_callback=(feedback.append if feedback is not None else None))
        self.wait_for(fut.done, timeout, "goal response")
        return fut.result()

    def result(self, handle, timeout: float = 60.0):
        fut = handle.get_result_async()
        self.wait_for(fut.done, timeout, "goal result")
        return fut.result()

    @contextlib.contextmanager
    def side_publisher(self, msg_type, topic: str, depth: int = 10, period: float = 0.0, msg=None):
        """A publisher on a node of its own in this context, which no executor spins, destroyed
        with it at the end of the block (destroying an entity of the spun node races with the
        executor's wait: its thread dies of ``InvalidHandle``).  ``period`` > 0 and ``msg``:
        a thread publishes ``msg`` every ``period`` seconds meanwhile."""
        side = rclpy.create_node(f"{self.node.get_name()}_side", context=self.context)
        pub = side.create_publisher(msg_type, topic, depth)
        stop = threading.Event()
        thread = None
        if period > 0 and msg is not None:

            def loop() -> None:
                while not stop.is_set():
                    pub.publish(msg)
                    stop.wait(period)

            thread = threading.Thread(target=loop, daemon=True)
            thread.start()
        try:
            yield pub
        finally:
            stop.set()
            if thread is not None:
                thread.join(timeout=5.0)
            side.destroy_node()

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.thread.join(timeout=2.0)
        destroy_node(self.node)  # with its action client: it leaves the graph now, not when the test process ends
        rclpy.try_shutdown(context=self.context)
