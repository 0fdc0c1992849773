"""Every node ends within 2 s of SIGTERM or SIGINT, whatever it is doing: idle, checking,
planning, streaming, after goals, with a peer gone (real node processes over DDS).

Each case starts the node, brings it into its state, signals it and waits on the process
with a deadline of :data:`DEADLINE` seconds (the nodes' documented bound), then asserts
it ended by itself with status 0.  Every case runs once with each signal per cycle;
``TMKIT_STOP_CYCLES`` (default 1) repeats them, and every case runs beside
``TMKIT_STOP_HOGS`` (default 2) CPU-bound processes that the module starts: ``make soak``
runs 50 cycles beside 4 (docs/testing.md).
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
from sensor_msgs.msg import JointState
from sysproc import Ros, cpu_bound, expect_line, start_planner, start_proc, start_tmkit

from tmkit_msgs.action import ExecutePlan
from tmkit_planner.scene import load_scene

pytestmark = pytest.mark.system

DATA = Path(__file__).resolve().parents[1] / "tmkit_planner" / "test" / "data"
#: Seconds from the signal to the end of the process at the latest (docs/execution.md).
DEADLINE = 2.0
CYCLES = int(os.environ.get("TMKIT_STOP_CYCLES", "1"))
#: CPU-bound processes beside every case (a busy machine is the normal case)
HOGS = int(os.environ.get("TMKIT_STOP_HOGS", "2"))
SIGNALS = [signal.SIGTERM, signal.SIGINT] * CYCLES
ARM = [f"panda_joint{i}" for i in range(1, 8)]
SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"


def _wiggle(dq: float = 0.3, times: int = 1) -> str:
    """A plan file that moves the first joint out and back ``times`` times from the scene's start."""
    q = load_scene("panda_blocks").start_q[: len(ARM)].tolist()
    b = list(q)
    b[0] += dq
    rows = [q] + [b, q] * times
    return "a wiggle\nm " + " ".join(ARM) + "\n" + "".join("p " + " ".join(map(repr, w)) + "\n" for w in rows)


def _grasps(ops: int) -> str:
    """A valid plan of about ``ops`` ops: panda_unstack_c.tmp up to its grasp of block_c, then the
    block released onto block_a and grasped again, over and over (each a new scene state,
    judged and checked: about a quarter of a millisecond of CPU each)."""
    lines = (DATA / "panda_unstack_c.tmp").read_text().splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if line.startswith("r "))
    return "".join(lines[: k + 1]) + "r block_c block_a\nr block_c panda_hand_tcp\n" * max(0, (ops - 3) // 2)


def _stop(p: subprocess.Popen, sig: int, what: str, output: list[str]) -> None:
    """Signal ``p`` and wait at most DEADLINE for it to end by itself with status 0."""
    p.send_signal(sig)
    try:
        p.wait(timeout=DEADLINE)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        pytest.fail(f"{what}: still running {DEADLINE:g} s after {signal.Signals(sig).name}:\n{''.join(output)}")
    assert p.returncode == 0, f"{what}: exit status {p.returncode} after {signal.Signals(sig).name}:\n{''.join(output)}"


def _drain(p: subprocess.Popen) -> list[str]:
    """Keep reading ``p``'s output (so it never blocks on a full pipe); the lines read so far."""
    lines: list[str] = []

    def read() -> None:
        for line in p.stdout:
            lines.append(line)

    threading.Thread(target=read, daemon=True).start()
    return lines


def _wait_line(ros, out: list[str], text: str, what: str, timeout: float = 60) -> None:
    """Wait until a line of ``out`` holds ``text``; the failure shows the output."""
    try:
        ros.wait_for(lambda: any(text in line for line in out), timeout, what)
    except AssertionError as e:
        raise AssertionError(f"{e}; output:\n{''.join(out)}") from None


def _use(ros, out: list[str], text: str, what: str, client, attempts: int = 3) -> list[subprocess.Popen]:
    """Start a client process (``client()``) and wait for the node's line holding ``text``; the
    clients started.  A fresh client process can send its request before the node's reader has
    discovered it (that request is never served): a client that has ended without the line
    being seen is started again, up to ``attempts`` times."""
    clients: list[subprocess.Popen] = []
    for _ in range(attempts):
        c = client()
        clients.append(c)
        ros.wait_for(lambda c=c: c.poll() is not None or any(text in line for line in out), 120, what)
        if any(text in line for line in out):
            return clients
    outputs = "".join(f"\n--- client: {c.args}: status {c.returncode}\n{c.communicate()[0]}" for c in clients)
    raise AssertionError(f"no {what} after {attempts} clients; node output:\n{''.join(out)}{outputs}")


def _node(name: str, ready: str, *ros_args: str) -> tuple[subprocess.Popen, list[str]]:
    p = start_tmkit("node", name, "--ros-args", *ros_args, stderr=subprocess.STDOUT)
    expect_line(p, ready, timeout=60, contains=True)
    return p, _drain(p)


@pytest.fixture(scope="module")
def ros():
    r = Ros("tmkit_test_stop")
    with cpu_bound(HOGS):
        yield r
    r.close()


def _goal(text: str) -> ExecutePlan.Goal:
    g = ExecutePlan.Goal()
    g.plan_file = text
    return g


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("state", ["idle", "after_goals", "streaming", "prechecking"])
def test_the_executor_stops(ros, state, sig):
    p, out = _node("executor", "executor ready", "-p", "rate:=500.0", "-p", "idle_rate:=20.0")
    try:
        assert ros.client.wait_for_server(timeout_sec=30)
        ros.wait_more_joint_states(2)  # its idle timer runs: it spins (a signal before that is startup's)
        if state == "after_goals":  # the reported case: two goals served, then the signal
            for _ in range(2):
                h = ros.send_goal(_goal(_wiggle()))
                assert h.accepted and ros.result(h).result.success
        elif state == "streaming":
            fb: list = []
            h = ros.send_goal(_goal(_wiggle(times=20)), feedback=fb)
            assert h.accepted
            ros.wait_for(lambda: len(fb) > 0, 30, "feedback of a streaming goal")
        elif state == "prechecking":
            h = ros.send_goal(_goal(_grasps(9000)))
            assert h.accepted
        _stop(p, sig, f"executor ({state})", out)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    # its action server left the graph with it
    ros.wait_for(lambda: not ros.client.server_is_ready(), 20, "the executor to be gone")


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("state", ["after_check", "checking", "planning"])
def test_the_planner_stops(ros, tmp_path, state, sig):
    p = start_planner("-p", "scene:=panda_blocks")
    out = _drain(p)
    clients: list[subprocess.Popen] = []
    try:
        if state in ("after_check", "checking"):
            plan = tmp_path / "plan.tmp"
            plan.write_text(_grasps(8 if state == "after_check" else 9000))
            clients += _use(ros, out, "checking: ", "check", lambda: start_proc("check_plan_client", plan))
            if state == "after_check":
                assert '"ok": true' in clients[-1].communicate(timeout=120)[0]
        else:
            request = ("request", "--wait", "30", "--goal", SUSSMAN, "-o", os.devnull)
            clients += _use(ros, out, "planning: goal", "planning", lambda: start_tmkit(*request))
        _stop(p, sig, f"planner ({state})", out)
    finally:
        for c in [p, *clients]:
            if c.poll() is None:
                c.kill()
                c.wait()


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("state", ["idle", "following", "peer_gone"])
def test_the_monitor_stops(ros, state, sig):
    p, out = _node("monitor", "monitor ready", "-p", "scene:=panda_blocks")
    try:
        q = load_scene("panda_blocks").start_q
        msg = JointState(name=list(load_scene("panda_blocks").joint_names), position=q.tolist())
        if state == "idle":
            ros.clear()
            ros.wait_for(lambda: len(ros.rec.checks) > 0, 30, "a running summary (it spins)")
            _stop(p, sig, "monitor (idle)", out)
        else:
            with ros.side_publisher(JointState, "/joint_states", period=0.02, msg=msg):
                ros.wait_subscribers("/joint_states", 2)  # the monitor's and the test node's own
                if state == "following":
                    _stop(p, sig, "monitor (following a stream)", out)
            if state == "peer_gone":
                _stop(p, sig, "monitor (its stream's publisher gone)", out)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("state", ["recording"])
def test_the_recorder_stops(ros, tmp_path, state, sig):
    p = start_tmkit("node", "recorder", "--ros-args", "-p", f"output:={tmp_path / 'bag'}", stderr=subprocess.STDOUT)
    out = _drain(p)
    try:
        _wait_line(ros, out, "recording", "the recorder to start")
        msg = JointState(name=["j"], position=[0.0])
        with ros.side_publisher(JointState, "/joint_states", period=0.01, msg=msg):
            _wait_line(ros, out, "recording /joint_states [", "the recorder to subscribe to joint_states")
            _stop(p, sig, f"recorder ({state})", out)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("state", ["after_request"])
def test_the_dispatcher_stops(ros, state, sig):
    p, out = _node("dispatcher", "ready: serving", "-p", "planners:=/nobody", "-p", "wait:=0.2")
    clients: list[subprocess.Popen] = []
    try:
        if state == "after_request":  # answered: no planner serves
            request = ("request", "--wait", "30", "--goal", SUSSMAN, "-o", os.devnull)
            clients += _use(ros, out, "request 1:", "request answered", lambda: start_tmkit(*request))
            assert "none of /nobody serves" in clients[-1].communicate(timeout=60)[1]
        _stop(p, sig, f"dispatcher ({state})", out)
    finally:
        for c in [p, *clients]:
            if c.poll() is None:
                c.kill()
                c.wait()


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: signal.Signals(s).name)
def test_the_sim_stops(ros, sig):
    p, out = _node("sim", "sim ready:", "-p", "scene:=panda_blocks", "-p", "controller:=arm")
    try:
        ros.wait_publishers("/joint_states")
        ros.wait_more_joint_states(2)  # the robot's states: it spins
        _stop(p, sig, "sim", out)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


#: node -> (the line it prints when it is ready, its ROS arguments); {tmp} is the test's folder
STARTING = {
    "executor": ("executor ready", ("-p", "rate:=500.0")),
    "monitor": ("monitor ready", ("-p", "scene:=panda_blocks")),
    "planner": ("ready: scene", ("-p", "scene:=panda_blocks")),
    "sim": ("sim ready:", ("-p", "scene:=panda_blocks", "-p", "controller:=arm")),
    "recorder": ("recording", ("-p", "output:={tmp}/bag{k}")),
    "dispatcher": ("ready: serving", ("-p", "planners:=/nobody")),
}
#: when the signal is sent, as fractions of the node's time from process start to ready
#: (measured first in the same test, so on the same machine load): import, scene, node, spin
FRACTIONS = (0.3, 0.55, 0.8, 1.05)


@pytest.mark.parametrize("name", sorted(STARTING))
def test_a_starting_node_stops(ros, tmp_path, name):
    """A signal while the node starts (importing, loading its scene, making its node, about to
    spin) stops it like one while it runs: within the deadline, status 0, no traceback."""
    ready, ros_args = STARTING[name]

    def start(k: int) -> subprocess.Popen:
        args = [a.format(tmp=tmp_path, k=k) for a in ros_args]
        return start_tmkit("node", name, "--ros-args", *args, stderr=subprocess.STDOUT)

    t0 = time.monotonic()
    p = start(0)
    expect_line(p, ready, timeout=120, contains=True)
    startup = time.monotonic() - t0
    _stop(p, signal.SIGTERM, f"{name} (ready)", _drain(p))
    during = 0
    for k, fraction in enumerate(FRACTIONS * 2, start=1):
        sig = signal.SIGTERM if k % 2 else signal.SIGINT
        p = start(k)
        out = _drain(p)
        try:
            # the one wait on the clock: where in its start-up the signal lands is the variable
            # (every landing must pass), not what the test waits for
            time.sleep(fraction * startup)
            _stop(p, sig, f"{name} ({fraction:.0%} into its start-up)", out)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        text = "".join(out)
        assert "Traceback" not in text and "unexpected" not in text, f"{name}: {text}"
        during += "during start-up" in text
    assert during, f"{name}: no signal landed in its start-up ({startup:.2f} s to ready)"
