"""Planning in worker processes: answers, progress and cancel across the process boundary."""

from __future__ import annotations

import threading

import pytest

from tmkit_planner.checker import check_plan
from tmkit_planner.pool import PlanningPool, default_workers
from tmkit_planner.scene import load_scene
from tmkit_planner.service import PlanRequest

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
        answers[seed] = pool.plan(PlanRequest(goal=SUSSMAN, seed=seed))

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
    bad = pool.plan(PlanRequest(goal="(on block_a block_z)"))
    assert not bad.success and bad.status == "invalid_request" and "block_z" in bad.message
    ok = pool.submit(PlanRequest(goal="(on block_a block_b)", seed=0)).result(timeout=120)
    assert ok.success, ok.message


def test_progress_is_forwarded_and_cancel_stops_the_worker(pool):
    events = []
    ans = pool.plan(PlanRequest(goal="(on block_a block_b)", seed=0), progress=lambda k, i: events.append(k))
    assert ans.success
    assert "candidate" in events and "motion" in events
    # cancel as soon as the first event arrives
    seen = threading.Event()
    ans = pool.plan(
        PlanRequest(goal=SUSSMAN, seed=5),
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
