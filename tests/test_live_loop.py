"""A live system: one planner + executor + monitor, goals planned and executed one
after another, each from the world the last one left; two namespaced stacks."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sysproc import proc_env, start_tmkit, stop_proc

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[1]
TMKIT = shutil.which("tmkit")
SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"
REVERSED = "(and (on block_c block_b) (on block_b block_a))"
THIRD = "(on block_a block_c)"


def _tmkit(*args, ns: str = "", timeout: float = 240, **kw) -> subprocess.CompletedProcess:
    pre = ["--namespace", ns] if ns else []
    return subprocess.run([TMKIT, *pre, *args], capture_output=True, text=True, timeout=timeout, env=proc_env(), **kw)


def _start(name: str, *ros_args: str, ns: str = "") -> subprocess.Popen:
    return start_tmkit("node", name, "--ros-args", *ros_args, ns=ns, stdout=subprocess.DEVNULL)


def _world(ns: str = "") -> dict:
    r = _tmkit("world", "--json", "--wait", "20", ns=ns, timeout=60)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _on(world: dict) -> dict[str, str]:
    return {f: v["parent"] for f, v in world["frames"].items() if f.startswith("block_")}


@pytest.fixture
def stack():
    procs: list[subprocess.Popen] = []

    def start(ns: str = "") -> None:
        procs.append(_start("planner", "-p", "timeout:=90", "-p", "deterministic:=true", ns=ns))
        procs.append(_start("executor", "-p", "rate:=500", "-p", "marker_rate:=0.0", ns=ns))
        procs.append(_start("monitor", "-p", "summary_period:=0.5", ns=ns))

    yield start
    for p in procs:
        p.terminate()
    codes = []
    for p in procs:  # every node stops cleanly on the first SIGTERM (stop_proc would kill it after 10 s)
        try:
            codes.append(p.wait(timeout=10))
        except subprocess.TimeoutExpired:
            codes.append("hung")
        stop_proc(p)
    assert codes == [0] * len(procs), codes


def test_plan_execute_three_goals_each_from_where_the_last_left(stack, tmp_path):
    stack()
    w0 = _world()
    assert w0["version"] == 1 and _on(w0) == {"block_a": "table", "block_b": "table", "block_c": "block_a"}
    # 1. tmkit request --execute, twice, no start given
    r = _tmkit("request", "--wait", "60", "--goal", SUSSMAN, "--execute", "-o", str(tmp_path / "1.tmp"))
    assert r.returncode == 0, r.stderr
    # world 1 is the scene file's start: a planner that has not heard the executor yet plans from the same place
    assert (
        "from world version 1" in r.stderr or "from the scene file's start" in r.stderr
    ) and "execution succeeded" in r.stderr
    # the monitor's own counts, from its own report (not the executor's)
    assert "monitor (/tmkit_monitor, since it started): " in r.stderr and " 0 violations" in r.stderr, r.stderr
    # progress counts ops as every count does (Plan.summary: the start header is none of them)
    from tmkit_planner import planfile

    n_ops = planfile.parse_file(tmp_path / "1.tmp").summary().ops
    progress = [(int(a), int(b)) for a, b in re.findall(r"  op (\d+)/(\d+) ", r.stderr)]
    assert progress and {b for _, b in progress} == {n_ops} and max(a for a, _ in progress) <= n_ops
    w1 = _world()
    assert w1["version"] > 1 and _on(w1) == {"block_a": "block_b", "block_b": "block_c", "block_c": "table"}
    assert w1["robot"] != w0["robot"] and not w1["held"]
    r = _tmkit("request", "--wait", "30", "--goal", REVERSED, "--execute", "-o", str(tmp_path / "2.tmp"))
    assert r.returncode == 0, r.stderr
    assert f"from world version {w1['version']}" in r.stderr and "execution succeeded" in r.stderr
    w2 = _world()
    assert w2["version"] > w1["version"] and _on(w2) == {"block_a": "table", "block_b": "block_a", "block_c": "block_b"}
    # the second plan starts by unstacking block_a from the tower the first one built
    assert (tmp_path / "2.tmp").read_text().count("\na UNSTACK block_a block_b") == 1
    # 2. the example client runs the next goal the same way (plan + execute from the current world)
    ex = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "plan_client_node.py"), "--execute", THIRD],
        capture_output=True,
        text=True,
        timeout=240,
        env=proc_env(),
    )
    assert ex.returncode == 0, ex.stderr
    assert f"from world version {w2['version']}" in ex.stderr and "execution SUCCEEDED" in ex.stderr
    w3 = _world()
    assert w3["version"] > w2["version"]
    assert _on(w3)["block_a"] == "block_c"
    # an explicit start world: the scene file's start again, whatever the executor's world is now
    (tmp_path / "w0.json").write_text(json.dumps(w0))
    r = _tmkit("request", "--goal", SUSSMAN, "--start-world", str(tmp_path / "w0.json"), "-o", str(tmp_path / "4.tmp"))
    assert r.returncode == 0, r.stderr
    assert "from world version 1" in r.stderr
    assert (tmp_path / "4.tmp").read_text().split("\na ")[1].startswith("UNSTACK block_c block_a")
    bad = dict(w0, frames={**w0["frames"], "block_z": {"parent": "table", "pose": [0, 0, 0, 0, 0, 0, 1]}})
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    r = _tmkit("request", "--goal", SUSSMAN, "--start-world", str(tmp_path / "bad.json"))
    assert r.returncode == 1 and "bad start world: world: frames not in scene panda_blocks: block_z" in r.stderr
    assert _world()["version"] == w3["version"]  # planning changes no world


def test_two_namespaced_stacks_plan_and_execute_without_cross_talk(stack):
    stack("/r1")
    stack("/r2")
    r1 = _tmkit("request", "--wait", "60", "--goal", "(on block_c block_b)", "--execute", "-o", os.devnull, ns="/r1")
    assert r1.returncode == 0, r1.stderr
    # /r1 moved; /r2 did not
    assert _on(_world("/r1"))["block_c"] == "block_b"
    w2 = _world("/r2")
    assert w2["version"] == 1 and _on(w2)["block_c"] == "block_a"
    r2 = _tmkit("request", "--wait", "60", "--goal", "(holding block_b)", "--execute", "-o", os.devnull, ns="/r2")
    assert r2.returncode == 0, r2.stderr
    assert "from world version 1" in r2.stderr
    assert _world("/r2")["held"] == {"block_b": "table"}
    assert "block_b" not in _world("/r1")["held"]
    # nothing in the root namespace
    r = _tmkit("world", "--wait", "2", timeout=30)
    assert r.returncode == 2 and "no world from /tmkit_executor on /tmkit/world" in r.stderr


def test_a_request_whose_planner_dies_ends_at_once_and_ctrl_c_exits_130():
    import signal

    planner = start_tmkit("node", "planner", stdout=subprocess.DEVNULL)
    try:
        impossible = "(and (on block_a block_b) (on block_b block_c) (on block_c block_a))"
        req = start_tmkit("request", "--wait", "60", "--goal", impossible, "--timeout", "300", "-o", os.devnull)
        for line in planner.stderr:  # the request is being planned (an impossible goal: it takes the time limit)
            if "planning:" in line:
                break
        planner.terminate()  # the planner stops mid-planning on the first SIGTERM and leaves the graph
        planner.wait(timeout=10)
        _, err = req.communicate(timeout=15)  # long before the 300 s planning limit
        # either the planner answers on its way out, or the client sees it leave the graph
        assert (req.returncode == 2 and "left the ROS graph" in err) or (
            req.returncode == 1 and "the planner is shutting down" in err
        ), err
    finally:
        stop_proc(planner)
    # nothing serves: Ctrl-C while the client waits exits 130 without a traceback
    req = start_tmkit("request", "--wait", "60", "--goal", SUSSMAN, start_new_session=True)
    for line in req.stderr:  # the client is up and says it waits for a planner
        if "waiting up to 60 s until a planner serves" in line:
            break
    req.send_signal(signal.SIGINT)
    _, err = req.communicate(timeout=20)
    assert req.returncode == 130 and "Traceback" not in err and "interrupted" in err, err


def test_the_demo_ends_at_once_naming_a_node_that_dies_while_executing(tmp_path):
    import signal

    demo = start_tmkit("demo", "--out-dir", tmp_path / "demo", "--no-pictures", "--rate", "250")
    try:
        for line in demo.stdout:
            if "[3/6]" in line:  # executing the Sussman plan (about 14 s of motion)
                break
        log = tmp_path / "demo" / "executor.log"
        deadline = time.monotonic() + 60
        while "executing plan from goal" not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.05)  # poll the node's log until it streams
        kids = subprocess.run(["pgrep", "-P", str(demo.pid), "-f", "node executor"], capture_output=True, text=True)
        pid = int(kids.stdout.split()[0])
        os.kill(pid, signal.SIGKILL)
        _, err = demo.communicate(timeout=60)  # long before the 600 s execution limit
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait()
    assert demo.returncode == 1
    assert "the executor node exited (code -9) while executing" in err, err
    assert "executing plan from goal" in err  # the tail of its log
