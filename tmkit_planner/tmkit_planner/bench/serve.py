"""Throughput benchmark: concurrent clients, planning in worker processes vs one at a time.

``clients`` threads each send ``requests`` Sussman-anomaly requests (goal
``(and (on block_a block_b) (on block_b block_c))`` on ``panda_blocks``, each
request with its own seed) as fast as their answers come back.  Served twice
in the same run:

* ``serial``: one :class:`~tmkit_planner.service.PlanningService` in this
  process behind one lock (the planner node with ``workers`` = 1);
* ``pool``: a :class:`~tmkit_planner.service.pool.PlanningPool` of ``workers``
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

With ``planners`` = N (``tmkit bench serve --planners 3``) it measures the dispatcher
instead, over DDS on loopback, in the same run: the same client load sent

* ``one_planner``: straight to one planner node process;
* ``dispatcher``: to a dispatcher node process (:mod:`tmkit_planner.ros.dispatcher_node`)
  in front of N planner node processes;

every planner with ``workers`` worker processes (default 1: one plan at a time per
planner).  The clients are rclpy service clients in this process.  ``served`` says how
many requests each planner planned (from its own log).  All processes run in
namespaces of this run's own (``/tmkit_bench_PID/...``) and are ended at the end.
"""

from __future__ import annotations

import os
import statistics
import threading
import time
from typing import Any

import numpy as np

from ..checker import check_plan
from ..planfile.plan import MotionPlan
from ..service import PlanAnswer, PlanningService, TaskRequest
from ..service.pool import PlanningPool, default_workers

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
            ans = call(TaskRequest(goal=GOAL, scene="panda_blocks", timeout=timeout, seed=seed))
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


def run(
    clients: int = 10, requests: int = 5, workers: int | None = None, timeout: float = 60.0, planners: int = 0
) -> dict[str, Any]:
    """Serve ``clients`` x ``requests`` Sussman requests serially and with a pool, or (``planners`` > 0)
    by one planner node and by a dispatcher over ``planners`` planner nodes; see the module docstring."""
    if clients < 1 or requests < 1:
        raise ValueError("clients and requests must be at least 1")
    if planners:
        return run_dispatch(clients, requests, planners, workers or 1, timeout)
    workers = default_workers() if workers is None else int(workers)
    kwargs = {"scene": "panda_blocks", "timeout": timeout}

    service = PlanningService(**kwargs)
    service.scene("")
    service.plan(TaskRequest(goal=GOAL, seed=10_000))  # warm-up: imports, compiled kernels, caches
    serial_lock = threading.Lock()

    def serial_call(req: TaskRequest) -> PlanAnswer:
        with serial_lock:
            return service.plan(req)

    wall_s, lat_s, ans_s = _serve(serial_call, clients, requests, timeout)

    available_before = cpu_parallelism(workers)
    with PlanningPool(workers, **kwargs) as pool:
        pool.wait_ready()
        for f in [pool.submit(TaskRequest(goal=GOAL, seed=10_000 + i)) for i in range(workers)]:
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


# --------------------------------------------------------------------------- the dispatcher
class _Node:
    """A node process whose output is read line by line (and counted)."""

    def __init__(self, module: str, ns: str, *params: str):
        import subprocess
        import sys

        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        cmd = [sys.executable, "-m", module, "--ros-args", "-r", f"__ns:={ns}", *params]
        self.ns = ns
        self.p = subprocess.Popen(
            cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
        )
        self.lines: list[str] = []
        self.cv = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            with self.cv:
                self.lines.append(line)
                self.cv.notify_all()
        with self.cv:
            self.cv.notify_all()

    def count(self, text: str) -> int:
        with self.cv:
            return sum(text in line for line in self.lines)

    def wait_for(self, text: str, timeout: float) -> None:
        with self.cv:
            ok = self.cv.wait_for(lambda: any(text in x for x in self.lines) or self.p.poll() is not None, timeout)
            found = any(text in x for x in self.lines)
        if not ok or not found:
            raise RuntimeError(f"{self.ns}: no {text!r} line within {timeout:g} s:\n{''.join(self.lines[-20:])}")

    def stop(self) -> None:
        import subprocess

        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()


def _serve_ros(node, service: str, clients: int, requests: int, timeout: float):
    """``clients`` threads, each sending ``requests`` Sussman requests to ``service`` one after another."""
    from tmkit_msgs.srv import PlanTask

    client = node.create_client(PlanTask, service)
    if not client.wait_for_service(timeout_sec=60.0):
        raise RuntimeError(f"no {service} within 60 s")

    def call(req):
        ev = threading.Event()
        fut = client.call_async(req)
        fut.add_done_callback(lambda f: ev.set())
        if not ev.wait(timeout + 300.0):
            client.remove_pending_request(fut)
            return PlanAnswer(False, "missing", "no answer")
        r = fut.result()
        return PlanAnswer(
            r.success,
            "success" if r.success else "failed",
            r.message,
            planning_time=r.planning_time,
            plan_file=r.plan_file,
        )

    def ros_call(req: TaskRequest) -> PlanAnswer:
        return call(PlanTask.Request(goal=req.goal, scene=req.scene, timeout=req.timeout, seed=req.seed))

    return _serve(ros_call, clients, requests, timeout)


def _actions(ans: PlanAnswer) -> tuple:
    if not ans.success:
        return (ans.status,)
    return (ans.status, sum(line.startswith("a ") for line in ans.plan_file.splitlines()))


def run_dispatch(clients: int, requests: int, planners: int, workers: int, timeout: float) -> dict[str, Any]:
    """One planner node vs a dispatcher over ``planners`` planner nodes, same client load, same run."""
    if planners < 1 or workers < 1:
        raise ValueError("planners and workers must be at least 1")
    import signal

    def _terminated(signum, frame):
        raise SystemExit(128 + signum)  # run the clean-up below: end the node processes

    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if in_main else None
    try:
        return _run_dispatch(clients, requests, planners, workers, timeout)
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


def _run_dispatch(clients: int, requests: int, planners: int, workers: int, timeout: float) -> dict[str, Any]:
    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    prefix = f"/tmkit_bench_{os.getpid()}"
    planner_params = ("-p", "scene:=panda_blocks", "-p", f"workers:={workers}", "-p", f"timeout:={float(timeout)}")
    module = "tmkit_planner.ros.planner_node"
    solo = _Node(module, f"{prefix}/solo", *planner_params)
    many = [_Node(module, f"{prefix}/p{i + 1}", *planner_params) for i in range(planners)]
    names = ",".join(n.ns for n in many)
    dispatcher = _Node("tmkit_planner.ros.dispatcher_node", f"{prefix}/dispatch", "-p", f"planners:={names}")
    procs = [solo, *many, dispatcher]
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("tmkit_bench_serve", context=context)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        for n in [solo, *many]:
            n.wait_for("ready:", 300.0)
        dispatcher.wait_for(f"({planners} of {planners})", 120.0)
        # warm-up: one request in every planner (imports, compiled kernels, caches)
        for n in [solo, *many]:
            _serve_ros(node, f"{n.ns}/tmkit/plan_task", 1, 1, timeout)
        before = {n.ns: n.count("planning: goal") for n in many}
        available_before = cpu_parallelism(min(planners, default_workers()))
        wall_1, lat_1, ans_1 = _serve_ros(node, f"{solo.ns}/tmkit/plan_task", clients, requests, timeout)
        wall_d, lat_d, ans_d = _serve_ros(node, f"{dispatcher.ns}/tmkit/plan_task", clients, requests, timeout)
        available_after = cpu_parallelism(min(planners, default_workers()))
        served = {n.ns.rsplit("/", 1)[1]: n.count("planning: goal") - before[n.ns] for n in many}
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for n in procs:
            n.stop()
    missing = PlanAnswer(False, "missing", "")
    same = all(_actions(ans_1[k]) == _actions(ans_d.get(k, missing)) for k in ans_1)
    return {
        "clients": clients,
        "requests_per_client": requests,
        "planners": planners,
        "workers_per_planner": workers,
        "cpus": default_workers(),
        "modes": {
            "one_planner": _stats(wall_1, lat_1, ans_1),
            f"dispatcher_{planners}_planners": _stats(wall_d, lat_d, ans_d),
        },
        "speedup": round(wall_1 / wall_d, 3) if wall_d > 0 else None,
        "served": served,
        "cpu_parallelism_before": available_before,
        "cpu_parallelism_after": available_after,
        "same_answers": same,
        "note": "one_planner = clients straight to one planner node; dispatcher = the same clients through "
        "tmkit node dispatcher over the planner nodes; same seeds per request; latency includes queueing; "
        "all processes on this machine, DDS on loopback",
    }


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(), indent=2))
