"""Throughput benchmark: concurrent clients, planning in worker processes vs one at a time.

``clients`` threads each send ``requests`` Sussman-anomaly requests (goal
``(and (on block_a block_b) (on block_b block_c))`` on ``panda_blocks``, each
request with its own seed) as fast as their answers come back.  Served twice
in the same run:

* ``serial``: one :class:`~tmkit_planner.service.PlanningService` in this
  process behind one lock (the planner node with ``workers`` = 1);
* ``pool``: a :class:`~tmkit_planner.pool.PlanningPool` of ``workers``
  processes (the planner node's default: one per core).

Reported per mode (``modes``: ``serial`` and ``pool``, one table row each): wall time,
throughput (answers/s), latency percentiles
(time from sending to answer, so queueing included) and answers; ``speedup``
is the serial wall time over the pool's; ``same_answers`` says whether every
request got the same outcome both ways (status and task-plan length: every
task plan is a shortest one), ``plans_valid`` counts the plans that pass the
checker on the full meshes, and ``identical_plans`` the requests whose plans
are identical to the waypoint.  (They need not be: Z3's models depend on the
solver's history in a process, and the IK and OMPL time limits on the
machine's load, so a request can get another, equally short and valid, plan.)  Worker
start-up (interpreter, imports, scene) is excluded: the pool is
warmed up before the clock starts.  ``cpu_parallelism_before``/``_after``:
how much faster ``workers`` plain CPU-bound jobs run in parallel than one
after the other, measured just before and after the pool (on a shared machine
other jobs take cores too; this bounds what the pool can gain).
"""

from __future__ import annotations

import statistics
import threading
import time
from typing import Any

import numpy as np

from ..checker import check_plan
from ..planfile.model import MotionPlan
from ..pool import PlanningPool, default_workers
from ..service import PlanAnswer, PlanningService, PlanRequest

__all__ = ["run"]

GOAL = "(and (on block_a block_b) (on block_b block_c))"


def _key(ans: PlanAnswer) -> tuple:
    """What must agree between the two modes: status and task-plan length."""
    if not ans.success or ans.result is None:
        return (ans.status,)
    return (ans.status, len(ans.result.task_plan))


def _identical(a: PlanAnswer, b: PlanAnswer) -> bool:
    """The same task plan and the same waypoints."""
    if a.result is None or b.result is None or a.result.plan is None or b.result.plan is None:
        return a.status == b.status
    if a.result.task_plan != b.result.task_plan or len(a.result.plan.ops) != len(b.result.plan.ops):
        return False
    for x, y in zip(a.result.plan.ops, b.result.plan.ops, strict=True):
        if isinstance(x, MotionPlan) != isinstance(y, MotionPlan):
            return False
        if isinstance(x, MotionPlan):
            if x.variables != y.variables or not np.array_equal(np.asarray(x.waypoints), np.asarray(y.waypoints)):
                return False
        elif x != y:
            return False
    return True


def _valid(scene, ans: PlanAnswer) -> bool:
    return bool(ans.success and ans.result is not None and check_plan(scene, ans.result.plan, clearance="none").ok)


def _serve(call, clients: int, requests: int, timeout: float) -> tuple[float, list[float], dict[int, PlanAnswer]]:
    answers: dict[int, PlanAnswer] = {}
    latencies: list[float] = []
    lock = threading.Lock()

    def client(c: int) -> None:
        for j in range(requests):
            seed = c * requests + j
            t0 = time.perf_counter()
            ans = call(PlanRequest(goal=GOAL, scene="panda_blocks", timeout=timeout, seed=seed))
            dt = time.perf_counter() - t0
            with lock:
                answers[seed] = ans
                latencies.append(dt)

    threads = [threading.Thread(target=client, args=(c,), daemon=True) for c in range(clients)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - t0, latencies, answers


def _stats(wall: float, lat: list[float], answers: dict[int, PlanAnswer]) -> dict[str, Any]:
    lat_sorted = sorted(lat)
    return {
        "wall_s": round(wall, 3),
        "throughput_per_s": round(len(lat) / wall, 3) if wall > 0 else None,
        "answered": len(answers),
        "succeeded": sum(a.success for a in answers.values()),
        "latency_p50_s": round(float(np.percentile(lat_sorted, 50)), 3),
        "latency_p90_s": round(float(np.percentile(lat_sorted, 90)), 3),
        "latency_p99_s": round(float(np.percentile(lat_sorted, 99)), 3),
        "latency_max_s": round(max(lat_sorted), 3),
        "mean_planning_s": round(statistics.mean(a.planning_time for a in answers.values()), 3),
    }


def _spin(n: int) -> float:
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i
    return time.perf_counter() - t0


def cpu_parallelism(workers: int, n: int = 20_000_000) -> float:
    """How many times faster ``workers`` CPU-bound jobs finish in ``workers``
    processes than one after the other, right now (other jobs on the machine
    take cores too): the most any pool can gain here."""
    import multiprocessing as mp

    one = _spin(n)
    with mp.get_context("spawn").Pool(workers) as p:
        p.map(_spin, [1000] * workers)  # processes up
        par = max(p.map(_spin, [n] * workers))
    return round(workers * one / par, 3) if par > 0 else float("nan")


def run(clients: int = 10, requests: int = 5, workers: int | None = None, timeout: float = 60.0) -> dict[str, Any]:
    """Serve ``clients`` x ``requests`` Sussman requests serially and with a pool; see the module docstring."""
    if clients < 1 or requests < 1:
        raise ValueError("clients and requests must be at least 1")
    workers = default_workers() if workers is None else int(workers)
    kwargs = {"scene": "panda_blocks", "timeout": timeout}

    service = PlanningService(**kwargs)
    service.scene("")
    service.plan(PlanRequest(goal=GOAL, seed=10_000))  # warm-up: imports, compiled kernels, caches
    serial_lock = threading.Lock()

    def serial_call(req: PlanRequest) -> PlanAnswer:
        with serial_lock:
            return service.plan(req)

    wall_s, lat_s, ans_s = _serve(serial_call, clients, requests, timeout)

    available_before = cpu_parallelism(workers)
    with PlanningPool(workers, **kwargs) as pool:
        pool.wait_ready()
        for f in [pool.submit(PlanRequest(goal=GOAL, seed=10_000 + i)) for i in range(workers)]:
            f.result()  # warm-up in every worker
        wall_p, lat_p, ans_p = _serve(pool.plan, clients, requests, timeout)
    available_after = cpu_parallelism(workers)

    missing = PlanAnswer(False, "missing", "")
    same = all(_key(ans_s[k]) == _key(ans_p.get(k, missing)) for k in ans_s)
    scene = service.scene("")
    valid = sum(_valid(scene, a) for a in ans_s.values()) + sum(_valid(scene, a) for a in ans_p.values())
    identical = sum(_identical(ans_s[k], ans_p.get(k, missing)) for k in ans_s)
    return {
        "clients": clients,
        "requests_per_client": requests,
        "workers": workers,
        "cpus": default_workers(),
        "modes": {"serial": _stats(wall_s, lat_s, ans_s), "pool": _stats(wall_p, lat_p, ans_p)},
        "speedup": round(wall_s / wall_p, 3) if wall_p > 0 else None,
        "cpu_parallelism_before": available_before,
        "cpu_parallelism_after": available_after,
        "same_answers": same,
        "plans_valid": f"{valid}/{len(ans_s) + len(ans_p)}",
        "identical_plans": f"{identical}/{len(ans_s)}",
        "note": "serial = one planning call at a time in one process (workers=1); pool = worker processes; "
        "same seeds per request in both; latency includes queueing",
    }


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(), indent=2))
