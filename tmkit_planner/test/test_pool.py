"""Planning in worker processes: answers, progress and cancel across the process boundary."""

from __future__ import annotations

import threading

import pytest

from tmkit_planner.checker import check_plan
from tmkit_planner.scene import load_scene
from tmkit_planner.service import TaskRequest
from tmkit_planner.service.pool import PlanningPool, default_workers

pytestmark = pytest.mark.system  # every test starts worker processes (multiprocessing)

SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"


@pytest.fixture(scope="module")
def pool():
    p = PlanningPool(2, scene="panda_blocks", timeout=60.0)
    try:
        pids = p.wait_ready(timeout=120)
        assert len(set(pids)) == 2  # two processes
        yield p
    finally:
        p.close()


def test_concurrent_requests_are_planned_in_parallel_workers(pool):
    answers = {}

    def client(seed):
        answers[seed] = pool.plan(TaskRequest(goal=SUSSMAN, seed=seed, deterministic=True))

    threads = [threading.Thread(target=client, args=(s,)) for s in (1, 2, 3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    scene = load_scene("panda_blocks")
    for ans in answers.values():
        assert ans.success, ans.message
        assert len(ans.result.task_plan) == 6  # shortest
        assert ans.scene is None  # the model stays in the worker
        assert check_plan(scene, ans.result.plan).ok
        assert ans.result.trajectories  # timed motions come back too


def test_bad_request_is_an_answer_and_the_pool_keeps_serving(pool):
    bad = pool.plan(TaskRequest(goal="(on block_a block_z)"))
    assert not bad.success and bad.status == "invalid_request" and "block_z" in bad.message
    ok = pool.submit(TaskRequest(goal="(on block_a block_b)", seed=0, deterministic=True)).result(timeout=120)
    assert ok.success, ok.message


def test_progress_is_forwarded_and_cancel_stops_the_worker(pool):
    events = []
    ans = pool.plan(
        TaskRequest(goal="(on block_a block_b)", seed=0, deterministic=True), progress=lambda k, i: events.append(k)
    )
    assert ans.success
    assert "candidate" in events and "motion" in events
    # cancel as soon as the first event arrives
    seen = threading.Event()
    ans = pool.plan(
        TaskRequest(goal=SUSSMAN, seed=5, deterministic=True),
        progress=lambda k, i: seen.set(),
        cancel=seen.is_set,
    )
    assert ans.status == "canceled" and not ans.success


def test_workers_must_be_positive():
    assert default_workers() >= 1
    with pytest.raises(ValueError, match="at least 1"):
        PlanningPool(0)


def _worker_env():
    import os

    return {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}


def test_workers_run_single_threaded_math_and_leave_the_parent_alone(pool):
    import os

    before = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    env = pool.call(_worker_env, timeout=60)
    assert env == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    assert {k: os.environ.get(k) for k in before} == before


# ---------------------------------------------------------------- containment
def _wait_for(path: str, limit: float = 120.0) -> str:
    """Run in a worker: hold it until ``path`` exists (the test's event), then return."""
    import os
    import time

    end = time.monotonic() + limit
    while not os.path.exists(path) and time.monotonic() < end:
        time.sleep(0.01)
    return "released"


def _raise_in_worker() -> None:
    raise RuntimeError("a failure inside the worker")


def test_an_exception_in_a_worker_is_that_call_s_answer_only(pool):
    with pytest.raises(RuntimeError, match="RuntimeError: a failure inside the worker"):
        pool.call(_raise_in_worker, timeout=60)
    pids = pool.pids()
    ok = pool.plan(TaskRequest(goal="(on block_a block_b)", seed=0, deterministic=True))
    assert ok.success, ok.message
    assert pool.pids() == pids  # no worker was replaced


def test_a_worker_killed_by_a_signal_costs_only_its_own_request(pool):
    import os
    import signal

    pool.wait_ready(timeout=120)
    before = pool.replaced
    seen = threading.Event()
    doomed = pool.start(TaskRequest(goal=SUSSMAN, seed=7, timeout=120, deterministic=True))
    other = pool.start(TaskRequest(goal="(on block_a block_b)", seed=0, timeout=120, deterministic=True))
    assert doomed.started.wait(60) and other.started.wait(60)
    assert doomed.pid != other.pid

    def kill_on_first_event():
        ev = doomed.events.get(timeout=120)  # the worker is planning now
        seen.set()
        if ev is not None:
            os.kill(doomed.pid, signal.SIGSEGV)  # what a crash in a native library does

    t = threading.Thread(target=kill_on_first_event)
    t.start()
    ans = doomed.future.result(timeout=120)
    t.join()
    assert seen.is_set()
    assert not ans.success and ans.status == "error"
    assert "SIGSEGV" in ans.message and f"pid {doomed.pid}" in ans.message
    good = other.future.result(timeout=120)
    assert good.success, good.message  # the request next to it is not affected
    assert pool.replaced == before + 1
    pool.wait_ready(timeout=120)  # the replacement worker
    assert doomed.pid not in pool.pids()
    again = pool.plan(TaskRequest(goal="(on block_a block_b)", seed=1, deterministic=True))
    assert again.success, again.message


def test_a_request_that_waits_for_a_worker_past_its_timeout_is_answered_timeout(pool, tmp_path):
    pool.wait_ready(timeout=120)
    gate = str(tmp_path / "open")
    blockers = [pool.start_call(_wait_for, gate) for _ in range(pool.workers)]
    for b in blockers:
        assert b.started.wait(60)  # every worker is busy now
    ans = pool.plan(TaskRequest(goal="(on block_a block_b)", timeout=0.5))
    assert ans.status == "timeout" and "no worker became free" in ans.message
    open(gate, "w").close()
    assert [b.future.result(timeout=60) for b in blockers] == ["released"] * pool.workers
    ok = pool.plan(TaskRequest(goal="(on block_a block_b)", seed=0, deterministic=True))
    assert ok.success, ok.message


def test_a_call_running_past_its_deadline_is_answered_and_its_worker_replaced(pool, tmp_path):
    pool.wait_ready(timeout=120)
    before = pool.replaced
    stuck = pool.start_call(_wait_for, str(tmp_path / "never"), 600.0, timeout=0.5)
    assert stuck.started.wait(60)
    out = stuck.future.result(timeout=60)
    assert "timeout" in getattr(out, "message", "")
    pid = stuck.pid
    # it ignores the request to stop: after the grace it is killed, and a new worker takes its place
    assert pool.wait_replaced(before + 1, timeout=60)
    assert pid not in pool.pids()
    ok = pool.plan(TaskRequest(goal="(on block_a block_b)", seed=0, deterministic=True))
    assert ok.success, ok.message


def test_a_start_world_off_the_grid_is_refused_by_the_semantics(pool):
    from tmkit_planner.scene.world import WorldState

    d = WorldState.initial(load_scene("panda_blocks")).to_dict()
    pose = d["frames"]["block_a"]["pose"]
    pose[0] += 0.037  # on the table, between two of its locations
    pose[1] += 0.041
    w = WorldState.from_dict(d)
    ans = pool.plan(TaskRequest(goal="(on block_a block_b)", world=w))
    assert not ans.success and ans.status == "invalid_request"
    assert "block_a stands on table but on none of its locations" in ans.message
    ok = pool.plan(TaskRequest(goal="(on block_a block_b)", seed=0, deterministic=True))
    assert ok.success, ok.message


_HARD_EXIT_AFTER_CLOSE = """
import os
from tmkit_planner.service.pool import PlanningPool

pool = PlanningPool(1, scene="panda_blocks", timeout=60.0)
pool.wait_ready(timeout=120)
pool.close()
print("closed", flush=True)
os._exit(0)  # as a node ends when a thread is still busy: no interpreter exit, no atexit
"""


def test_a_closed_pool_leaves_no_semaphore_to_the_resource_tracker():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", _HARD_EXIT_AFTER_CLOSE], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout == "closed\n", r.stderr
    # the tracker, which outlives the process, reads its pipe to the end before this returns
    assert "leaked semaphore" not in r.stderr, r.stderr
