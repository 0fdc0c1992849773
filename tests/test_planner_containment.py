"""System test: over real DDS, a bad file or a crashing worker costs only its own request;
the planner node answers it and keeps serving everyone else."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time

import pytest
from sysproc import proc_env, start_planner, stop_proc

pytestmark = pytest.mark.system

TMKIT = shutil.which("tmkit")
GOAL = "(on block_c block_b)"
SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"


@pytest.fixture(scope="module")
def planner(tmp_path_factory):
    root = tmp_path_factory.mktemp("allowed")
    os.mkfifo(root / "domain.fifo")
    (root / "big.pddl").write_text("; " + "x" * (2 * 1024 * 1024) + "\n")  # 2 MB+: over the 1 MiB limit
    proc = start_planner("-p", "scene:=panda_blocks", "-p", f"allowed_roots:={root}", "-p", "workers:=2")
    yield proc, root
    stop_proc(proc)


def request(*args, ns: str = ""):
    cmd = [TMKIT, *(["--namespace", ns] if ns else []), "request", "--wait", "60", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=proc_env())


def test_a_fifo_named_as_domain_is_answered_and_the_planner_serves_the_next_request(planner):
    _, root = planner
    for _ in range(3):  # more FIFOs than workers: none of them holds one
        r = request("--goal", GOAL, "--domain", str(root / "domain.fifo"))
        assert r.returncode == 1
        assert "not a regular file" in r.stderr and "Traceback" not in r.stderr
    r = request("--goal", GOAL)
    assert r.returncode == 0, r.stderr


def test_a_domain_file_over_the_limit_is_refused(planner):
    _, root = planner
    r = request("--goal", GOAL, "--domain", str(root / "big.pddl"))
    assert r.returncode == 1 and "larger than the maximum of 1048576 bytes" in r.stderr


def _workers(pid: int) -> list[int]:
    """The planning worker processes of the node ``pid`` (its spawned children)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{d}/cmdline", "rb") as f:
                cmd = f.read()
        except (OSError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmd and b"resource_tracker" not in cmd:
            out.append(int(d))
    return sorted(out)


def _cpu_ticks(pid: int) -> int:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # utime + stime


def test_a_worker_killed_by_a_signal_costs_only_its_own_request(planner):
    proc, _ = planner
    r = request("--goal", GOAL)  # both workers up and warm
    assert r.returncode == 0, r.stderr
    workers = _workers(proc.pid)
    assert len(workers) == 2, workers
    idle = {w: _cpu_ticks(w) for w in workers}
    doomed = subprocess.Popen(
        [TMKIT, "request", "--wait", "60", "--goal", SUSSMAN, "--timeout", "120"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=proc_env(),
    )
    try:
        busy = None
        end = time.monotonic() + 120
        while busy is None and time.monotonic() < end and doomed.poll() is None:
            for w in workers:  # the worker planning it uses CPU; the idle one waits on its pipe
                if _cpu_ticks(w) - idle[w] >= 10:
                    busy = w
            time.sleep(0.05)
        assert busy is not None, "no worker started planning"
        os.kill(busy, signal.SIGSEGV)  # a crash in a native library
        _, err = doomed.communicate(timeout=120)
    finally:
        if doomed.poll() is None:
            doomed.kill()
    assert doomed.returncode == 1
    assert "SIGSEGV" in err and "the other requests are not affected" in err and "Traceback" not in err
    r = request("--goal", GOAL)  # the node serves on, a new worker took the dead one's place
    assert r.returncode == 0, r.stderr
    now = _workers(proc.pid)
    assert busy not in now and len(now) == 2


def test_with_one_worker_in_the_node_a_fifo_is_refused_and_planning_goes_on(tmp_path):
    os.mkfifo(tmp_path / "domain.fifo")
    # a namespace of its own: the module's planner serves the default one
    proc = start_planner(
        "-r", "__ns:=/one", "-p", "scene:=panda_blocks", "-p", f"allowed_roots:={tmp_path}", "-p", "workers:=1"
    )
    try:
        r = request("--goal", GOAL, "--domain", str(tmp_path / "domain.fifo"), ns="/one")
        assert r.returncode == 1 and "not a regular file" in r.stderr, r.stderr
        r = request("--goal", GOAL, ns="/one")
        assert r.returncode == 0, r.stderr
    finally:
        stop_proc(proc)
