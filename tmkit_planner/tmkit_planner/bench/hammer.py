"""Load test: many clients hammer one planner node over DDS (loopback) with valid and bad requests.

A planner node (``tmkit node planner``, its own namespace, ``allowed_roots`` a
temporary directory) is started; ``clients`` threads, each with its own
``tmkit/plan_task`` client, then send requests back to back for ``seconds``
seconds, every client its own deterministic mix (``seed``): half of them valid
goals on ``panda_blocks`` (one block on another, or the Sussman anomaly), half
bad requests the node must refuse at once -- an unknown object, a goal that
does not parse, a FIFO named as the domain (under the allowed root), a domain
file over the size limit, a file outside the allowed roots, a timeout out of
bounds.

Every request carries a timeout (``timeout``, seconds; the node's deadline
covers waiting, loading and planning); a client waits ``timeout`` + ``grace``
seconds for its answer.  Reported:

* ``sent``, ``answered`` (within the wait), ``lost`` (no answer within it),
  ``late`` (answered, but more than 1 s after the request's own timeout);
* ``planned`` (valid and solved), ``failed`` (valid, not solved: e.g. timeout),
  ``refused`` (bad and refused), ``accepted_bad`` (bad, yet planned: must be 0);
* latency percentiles of every answer (``p50``/``p90``/``p99``, seconds, from
  sending to answer, so queueing included), and of refusals (``refusal_p50``,
  ``refusal_max``; the target is under 1 s);
* the planner's resident memory (node and worker processes) before and after.

The machine is what it is: the numbers depend on its cores and on what else runs.
"""

from __future__ import annotations

import contextlib
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

__all__ = ["run"]

VALID_GOALS = ("(on block_a block_b)", "(and (on block_a block_b) (on block_b block_c))", "(on block_c block_a)")
#: Bad requests: kind -> what it is (the request fields are built in :func:`_request`).
BAD_KINDS = ("unknown_object", "parse_error", "fifo_domain", "big_domain", "outside_roots", "bad_timeout")


def _tmkit() -> list[str]:
    exe = shutil.which("tmkit")
    return [exe] if exe else [sys.executable, "-m", "tmkit_cli"]


def _tree_rss_kb(pid: int) -> int:
    """Resident memory (kB) of ``pid`` and all its descendants."""
    children: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat", encoding="ascii", errors="replace") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        children.setdefault(ppid, []).append(int(d))
    total, todo = 0, [pid]
    while todo:
        p = todo.pop()
        todo.extend(children.get(p, []))
        try:
            with open(f"/proc/{p}/status", encoding="ascii", errors="replace") as f:
                for line in f:
                    if line.startswith("VmRSS:"):
                        total += int(line.split()[1])
        except OSError:
            pass
    return total


def _pct(xs: list[float], q: float) -> float | None:
    if not xs:
        return None
    s = sorted(xs)
    return s[min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))]


def _request(kind: str, rng: random.Random, root: Path, timeout: float):
    from tmkit_msgs.srv import PlanTask

    r = PlanTask.Request()
    r.timeout = float(timeout)
    r.seed = rng.randrange(0, 1 << 30)
    r.goal = VALID_GOALS[rng.randrange(len(VALID_GOALS))]
    if kind == "unknown_object":
        r.goal = "(on block_a block_z)"
    elif kind == "parse_error":
        r.goal = "(on block_a (block_b"
    elif kind == "fifo_domain":
        r.domain = str(root / "domain.fifo")
    elif kind == "big_domain":
        r.domain = str(root / "big.pddl")
    elif kind == "outside_roots":
        r.domain = "/etc/hostname"
    elif kind == "bad_timeout":
        r.timeout = 1e9
    return r


def _start_node(ns: str, root: Path, workers: int, log: Path, wait: float) -> subprocess.Popen:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    args = [*_tmkit(), "node", "planner", "--ros-args", "-r", f"__ns:={ns}", "-p", f"allowed_roots:={root}"]
    if workers > 0:
        args += ["-p", f"workers:={workers}"]
    out = open(log, "w", encoding="utf-8")  # noqa: SIM115 - closed by the caller through the process
    p = subprocess.Popen(args, env=env, stdout=out, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    out.close()
    end = time.monotonic() + wait
    while time.monotonic() < end:
        if p.poll() is not None:
            raise RuntimeError(f"the planner node exited ({p.returncode}): {log.read_text(errors='replace')[-2000:]}")
        if "ready:" in log.read_text(errors="replace"):
            return p
        time.sleep(0.2)
    p.kill()
    raise RuntimeError(f"the planner node was not ready within {wait:g} s: {log.read_text(errors='replace')[-2000:]}")


def run(
    clients: int = 20,
    seconds: float = 120.0,
    timeout: float = 60.0,
    grace: float = 10.0,
    workers: int = 0,
    seed: int = 1,
    bad_share: float = 0.5,
) -> dict:
    """Hammer a fresh planner node; the counts, latencies and memory described in the module docstring."""
    if clients < 1 or seconds <= 0 or timeout <= 0:
        raise ValueError("clients must be >= 1, seconds and timeout > 0")
    import rclpy
    from rclpy.executors import MultiThreadedExecutor

    from tmkit_msgs.srv import PlanTask
    from tmkit_ros.interfaces import PLAN_TASK_SERVICE

    from .. import files

    ns = f"/tmkit_hammer_{os.getpid()}"
    with tempfile.TemporaryDirectory(prefix="tmkit_hammer_") as tmp:
        root = Path(tmp)
        os.mkfifo(root / "domain.fifo")
        with open(root / "big.pddl", "w", encoding="utf-8") as f:  # a valid comment, over the size limit
            f.write("; " + "x" * (files.MAX_PDDL_BYTES + 1024) + "\n")
        node_proc = _start_node(ns, root, workers, root / "planner.log", wait=180.0)
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=["--ros-args", "--log-level", "warn"])
        node = rclpy.create_node("tmkit_hammer", namespace=ns, context=ctx)
        ex = MultiThreadedExecutor(num_threads=4, context=ctx)
        ex.add_node(node)
        spinner = threading.Thread(target=ex.spin, daemon=True)
        spinner.start()
        records: list[dict] = []
        lock = threading.Lock()
        try:
            cl = [node.create_client(PlanTask, PLAN_TASK_SERVICE) for _ in range(clients)]
            for c in cl:
                if not c.wait_for_service(timeout_sec=60.0):
                    raise RuntimeError("the planner's tmkit/plan_task service did not appear")

            def call(c, req, wait: float) -> tuple[object | None, float]:
                done = threading.Event()
                t0 = time.monotonic()
                fut = c.call_async(req)
                fut.add_done_callback(lambda _f: done.set())
                ok = done.wait(wait)
                dt = time.monotonic() - t0
                if not ok:
                    with contextlib.suppress(Exception):
                        c.remove_pending_request(fut)
                    return None, dt
                return fut.result(), dt

            # one valid request first: workers warm, memory "before" measured with the scene loaded
            call(cl[0], _request("valid", random.Random(seed), root, timeout), timeout + grace)
            rss_before = _tree_rss_kb(node_proc.pid)
            end = time.monotonic() + seconds

            def client(i: int) -> None:
                rng = random.Random(seed * 1000 + i)
                while time.monotonic() < end:
                    bad = rng.random() < bad_share
                    kind = BAD_KINDS[rng.randrange(len(BAD_KINDS))] if bad else "valid"
                    req = _request(kind, rng, root, timeout)
                    res, dt = call(cl[i], req, timeout + grace)
                    rec = {"kind": kind, "latency": dt, "answered": res is not None}
                    if res is not None:
                        rec["success"] = bool(res.success)
                        rec["message"] = res.message[:200]
                    with lock:
                        records.append(rec)

            t0 = time.monotonic()
            threads = [threading.Thread(target=client, args=(i,), daemon=True) for i in range(clients)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.monotonic() - t0
            rss_after = _tree_rss_kb(node_proc.pid)
        finally:
            with contextlib.suppress(Exception):
                ex.shutdown(timeout_sec=2)
            with contextlib.suppress(Exception):
                node.destroy_node()
            with contextlib.suppress(Exception):
                rclpy.try_shutdown(context=ctx)
            if node_proc.poll() is None:
                node_proc.send_signal(signal.SIGINT)
                try:
                    node_proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(node_proc.pid, signal.SIGKILL)
                    node_proc.wait(timeout=10)
        alive = node_proc.returncode

    answered = [r for r in records if r["answered"]]
    lost = [r for r in records if not r["answered"]]
    valid = [r for r in answered if r["kind"] == "valid"]
    bad = [r for r in answered if r["kind"] != "valid"]
    refusals = [r["latency"] for r in bad if not r["success"]]
    lat = [r["latency"] for r in answered]
    by_kind = {}
    for k in ("valid", *BAD_KINDS):
        rs = [r for r in records if r["kind"] == k]
        if rs:
            ans = [r["latency"] for r in rs if r["answered"]]
            by_kind[k] = {
                "sent": len(rs),
                "answered": len(ans),
                "lost": len(rs) - len(ans),
                "success": sum(1 for r in rs if r.get("success")),
                "p50_s": _pct(ans, 50),
                "max_s": max(ans) if ans else None,
            }
    failures: dict[str, int] = {}
    for r in valid:
        if not r["success"]:
            key = r["message"][:60]
            failures[key] = failures.get(key, 0) + 1
    return {
        "clients": clients,
        "seconds": seconds,
        "wall_s": wall,
        "request_timeout_s": timeout,
        "sent": len(records),
        "answered": len(answered),
        "lost": len(lost),
        "late": sum(1 for r in answered if r["latency"] > timeout + 1.0),
        "planned": sum(1 for r in valid if r["success"]),
        "failed": sum(1 for r in valid if not r["success"]),
        "refused": len(refusals),
        "accepted_bad": sum(1 for r in bad if r["success"]),
        "p50_s": _pct(lat, 50),
        "p90_s": _pct(lat, 90),
        "p99_s": _pct(lat, 99),
        "refusal_p50_s": _pct(refusals, 50),
        "refusal_max_s": max(refusals) if refusals else None,
        "refusals_over_1s": sum(1 for x in refusals if x > 1.0),
        "rss_before_mb": rss_before / 1024,
        "rss_after_mb": rss_after / 1024,
        "planner_exit": alive,
        "kinds": by_kind,
        "valid_failures": failures,
        "cpus": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0],
    }
