"""Motion-planning benchmark on ``panda_blocks`` (``tmkit bench motion``).

A fixed, seeded set of feasible queries between collision-free
configurations that reach over the table and to the blocks: the start pose,
pre-grasp poses above every block and grasp poses of the clear blocks (every
yaw the gripper allows, solved with the IK of :mod:`tmkit_planner.motion.ik`), and
top-down poses at random points above the table.  Every query is planned
with each planner; per planner the benchmark reports the success rate,
median and 95th-percentile planning time, mean path length (rad), checker
calls per plan and the share solved by the direct (straight-line)
connection; over the queries the straight line does not solve (they need the
sampling planner) the success rate, median and 95th percentile
(``ompl_*``, with ``ompl_mean_path_length`` and ``lazy_refused``: those whose lazy path the
re-check refused, planned again certifying every edge); and the fraction of returned paths that a checker without the
bounding-volume filter (full meshes, state by state) accepts at the
planner's resolution (``paths_valid_full_mesh``, must be 1.0).

Run: ``python -m tmkit_planner.bench.motion [--seed N] [--queries N] [--planners A,B]
[--certified-baseline] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..checker import Checker
from ..motion import MotionPlanner, UnknownPlannerError, available_planners
from ..motion.ik import MotionPlanningError
from ..scene import SceneModel, load_scene
from ..semantics.grasps import top_down_rotation, top_grasps

__all__ = ["Query", "main", "make_queries", "run"]

SCENE = "panda_blocks"


@dataclass(frozen=True)
class Query:
    """One benchmark query: full start and goal configurations and their labels."""

    start: np.ndarray
    goal: np.ndarray
    start_label: str
    goal_label: str


def _pool(planner: MotionPlanner, seed: int, n_random: int) -> list[tuple[str, np.ndarray]]:
    """Collision-free configurations: start, (pre-)grasps of the blocks, poses above the table."""
    scene = planner.scene
    checker = planner.checker
    q0 = scene.start_q.copy()
    pool: list[tuple[str, np.ndarray]] = [("start", q0)]
    for b in ("block_a", "block_b", "block_c"):
        grasps = top_grasps(checker, b, q0, depth=0.02, standoff=0.1)
        for gi, g in enumerate(grasps):
            for what, pose in (("pregrasp", g.pregrasp), ("grasp", g.pose)):
                try:
                    sol = planner.ik.solve(pose, q0, seed=seed + gi)
                except MotionPlanningError:
                    continue  # e.g. block_a's grasp: block_c is on it
                pool.append((f"{what}:{b}:yaw{math.degrees(g.yaw):+.0f}", sol.q))
    rng = np.random.default_rng(seed)
    table = scene.frames["table"]
    tx, ty, _ = checker.frame_pose("table", q0).translation
    sx, sy, sz = table.geometry.size  # type: ignore[union-attr]
    top = checker.frame_pose("table", q0).translation[2] + sz / 2
    tries = 0
    added = 0
    while added < n_random and tries < 20 * n_random:
        tries += 1
        p = np.array(
            [
                rng.uniform(tx - sx / 2 + 0.03, tx + sx / 2 - 0.03),
                rng.uniform(ty - sy / 2 + 0.05, ty + sy / 2 - 0.05),
                top + rng.uniform(0.03, 0.3),
            ]
        )
        yaw = rng.uniform(-math.pi, math.pi)
        try:
            sol = planner.ik.solve(pin.SE3(top_down_rotation(yaw), p), q0, seed=seed + 1000 + tries)
        except MotionPlanningError:
            continue
        pool.append((f"table:({p[0]:.2f},{p[1]:.2f},{p[2]:.2f})", sol.q))
        added += 1
    return pool


def make_queries(planner: MotionPlanner, seed: int = 0, n_queries: int = 50) -> list[Query]:
    """The benchmark's fixed query set for ``seed`` (start and goal differ, both valid)."""
    pool = _pool(planner, seed, n_random=max(12, n_queries // 3))
    rng = np.random.default_rng(seed + 7)
    out: list[Query] = []
    while len(out) < n_queries:
        i, j = rng.choice(len(pool), size=2, replace=False)
        (la, qa), (lb, qb) = pool[int(i)], pool[int(j)]
        if float(np.max(np.abs(qa - qb))) < 1e-3:
            continue
        out.append(Query(qa, qb, la, lb))
    return out


def _summary(name: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if r["ok"]]
    ms = np.array([r["ms"] for r in ok]) if ok else np.array([math.nan])
    failures: dict[str, int] = {}
    for r in rows:
        if not r["ok"]:
            failures[r["reason"]] = failures.get(r["reason"], 0) + 1
    ompl = [r for r in ok if not r["direct"]]
    sampled = [r for r in rows if not r["direct"]]
    checked = [r for r in ok if r.get("full_mesh_valid") is not None]
    return {
        "planner": name,
        "available": True,
        "queries": len(rows),
        "success_rate": len(ok) / len(rows) if rows else math.nan,
        "median_ms": float(np.median(ms)),
        "p95_ms": float(np.percentile(ms, 95)),
        "mean_ms": float(np.mean(ms)),
        "mean_path_length": float(np.mean([r["path_length"] for r in ok])) if ok else math.nan,
        "checker_calls_per_plan": float(np.mean([r["checker_calls"] for r in rows])) if rows else math.nan,
        "direct_share": (len(ok) - len(ompl)) / len(rows) if rows else math.nan,
        "ompl_median_ms": float(np.median([r["ms"] for r in ompl])) if ompl else math.nan,
        "ompl_p95_ms": float(np.percentile([r["ms"] for r in ompl], 95)) if ompl else math.nan,
        "ompl_success_rate": len(ompl) / len(sampled) if sampled else math.nan,
        "ompl_mean_path_length": float(np.mean([r["path_length"] for r in ompl])) if ompl else math.nan,
        # sampled queries whose lazy path the re-check refused (planned again, every edge certified)
        "lazy_refused": sum(int(r.get("lazy_refused", 0)) for r in rows),
        "paths_valid_full_mesh": (sum(bool(r["full_mesh_valid"]) for r in checked) / len(checked))
        if checked
        else math.nan,
        "failures": failures,
    }


def _query_row(mp: MotionPlanner, reference: Checker, qi: int, q: Query, seed: int) -> dict[str, Any]:
    t1 = time.perf_counter()
    res = mp.plan_to_configuration(q.start, q.goal, seed=seed + qi)
    ms = (time.perf_counter() - t1) * 1e3
    # every returned path, re-checked state by state on the full meshes
    # (no bounding-volume filter) at the planner's resolution
    full_ok = None
    if res.ok and res.path is not None:
        full_ok = reference.check_path(res.path, resolution=mp.resolution).ok
    return {
        "query": qi,
        "start": q.start_label,
        "goal": q.goal_label,
        "ok": res.ok,
        "reason": res.reason,
        "direct": res.direct,
        "ms": ms,
        "path_length": res.path_length,
        "waypoints": 0 if res.path is None else int(res.path.shape[0]),
        "checker_calls": res.stats.checker_calls,
        "lazy_refused": res.stats.lazy_refused,
        "full_mesh_valid": full_ok,
    }


def run(
    seed: int = 0,
    n_queries: int = 50,
    planners: Sequence[str] = ("RRTConnect", "BiTRRT"),
    timeout: float = 2.0,
    verbose: bool = True,
    scene: SceneModel | None = None,
    certified_baseline: bool = False,
) -> dict[str, Any]:
    """Plan the query set with every planner; print and return the statistics.

    Returns ``{"scene", "seed", "n_queries", "setup_ms", "planners": {name:
    summary}, "rows": {name: [per-query rows]}}``.  A planner these OMPL
    bindings lack gets ``{"available": False, "error": ...}`` instead of
    numbers.  ``certified_baseline``: each planner also as ``NAME/certified``, its search
    certifying every edge (``MotionPlanner(lazy=False)``), query by query in the same run.
    """
    scene = scene if scene is not None else load_scene(SCENE)
    t0 = time.perf_counter()
    mp = MotionPlanner(scene, timeout=timeout)
    queries = make_queries(mp, seed, n_queries)
    setup_ms = (time.perf_counter() - t0) * 1e3
    reference = Checker(scene, prefilter=False)
    summaries: dict[str, Any] = {}
    all_rows: dict[str, list[dict[str, Any]]] = {}
    for name in planners:
        try:
            variants = {name: MotionPlanner(scene, mp.checker, planner=name, timeout=timeout)}
        except UnknownPlannerError as e:
            summaries[name] = {"planner": name, "available": False, "error": str(e)}
            all_rows[name] = []
            continue
        if certified_baseline:
            variants[f"{name}/certified"] = MotionPlanner(scene, mp.checker, planner=name, timeout=timeout, lazy=False)
        table: dict[str, list[dict[str, Any]]] = {v: [] for v in variants}
        for qi, q in enumerate(queries):
            for label, mp_p in variants.items():  # alternated query by query: the same load
                table[label].append(_query_row(mp_p, reference, qi, q, seed))
        for label, rows in table.items():
            summaries[label] = _summary(label, rows)
            all_rows[label] = rows
    out = {
        "scene": scene.name,
        "seed": seed,
        "n_queries": len(queries),
        "timeout_s": timeout,
        "setup_ms": setup_ms,
        "available_planners": list(available_planners()),
        "planners": summaries,
        "rows": all_rows,
    }
    if verbose:
        print(format_table(out))
    return out


def format_table(result: dict[str, Any]) -> str:
    """The per-planner summary as a text table."""
    lines = [
        f"motion benchmark: scene {result['scene']}, {result['n_queries']} queries, seed {result['seed']}, "
        f"timeout {result['timeout_s']:g} s (query set built in {result['setup_ms']:.0f} ms)",
        f"{'planner':<21} {'success_rate':>12} {'median_ms':>10} {'p95_ms':>9} {'mean_path_length':>17} "
        f"{'checker_calls_per_plan':>23} {'direct_share':>13} {'ompl_median_ms':>15} {'ompl_p95_ms':>12} "
        f"{'ompl_path_length':>17} {'lazy_refused':>13} {'full_mesh_valid':>16}",
    ]
    for name, s in result["planners"].items():
        if not s.get("available", True):
            lines.append(f"{name:<21} unavailable: {s['error']}")
            continue
        lines.append(
            f"{name:<21} {s['success_rate']:>12.3f} {s['median_ms']:>10.2f} {s['p95_ms']:>9.2f} "
            f"{s['mean_path_length']:>17.3f} {s['checker_calls_per_plan']:>23.0f} {s['direct_share']:>13.3f} "
            f"{s['ompl_median_ms']:>15.2f} {s['ompl_p95_ms']:>12.2f} {s['ompl_mean_path_length']:>17.3f} "
            f"{s['lazy_refused']:>13d} {s['paths_valid_full_mesh']:>16.3f}"
        )
        if s["failures"]:
            lines.append(f"{'':<21} failures: {s['failures']}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--queries", type=int, default=50)
    ap.add_argument("--planners", default="RRTConnect,BiTRRT", help="comma-separated OMPL planner names")
    ap.add_argument("--timeout", type=float, default=2.0)
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument(
        "--certified-baseline",
        action="store_true",
        help="also run each planner with its search certifying every edge (NAME/certified), query by query",
    )
    a = ap.parse_args(argv)
    res = run(
        a.seed,
        a.queries,
        tuple(p for p in a.planners.split(",") if p),
        a.timeout,
        verbose=not a.json,
        certified_baseline=a.certified_baseline,
    )
    if a.json:
        json.dump(res, sys.stdout, indent=2, default=float)
        print()
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
