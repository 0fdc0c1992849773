"""Benchmark of the timing through waypoints (:mod:`tmkit_planner.trajectory.timing`).

``run()`` times four paths on the Panda's URDF limits (default acceleration
limits) and returns a dict (JSON-ready) with one row per path:

* ``dense_sweep``: a 1 rad sweep of ``panda_joint1`` as 201 waypoints;
* ``corner_sweep``: the same sweep as its 2 corner waypoints;
* ``curved_dense``: a half circle of joints 1 and 2 (0.4 rad radius), 200 waypoints;
* ``sussman``: the planned Sussman anomaly on panda_blocks (every motion, summed);

each with ``waypoints``, ``duration_s``, ``toppra_s`` (TOPP-RA's time-optimal duration of
the same geometric path under the same limits, on a 2000-point grid, computed in the
same run: :func:`tmkit_planner.trajectory.timing.toppra_duration`), ``ratio_to_toppra``,
``peak_velocity_fraction`` and ``peak_acceleration_fraction`` (largest |qd| / limit and
|qdd| / limit over any joint, on 400 samples per segment of the interpolation a
controller executes) and ``max_deviation`` (largest distance of those samples from the
polyline through the waypoints).  ``dense_vs_corner`` is the dense sweep's duration
over its corner twin's (target <= 1.2); ``sussman_vs_toppra`` the Sussman ratio
(target <= 1.1).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..planfile.interp import Interpolation
from ..planfile.plan import MotionPlan
from ..trajectory.limits import Limits, joint_limits
from ..trajectory.timing import time_waypoints, toppra_duration

__all__ = ["measure", "run"]

SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"
_FINE = 400


def measure(motion: MotionPlan, limits: Limits) -> dict[str, float]:
    """Peaks and deviation of a timed motion on fine samples of its interpolation, and
    TOPP-RA's duration of the same path (rest at the motion's stops)."""
    it = Interpolation(motion.times, motion.waypoints, motion.velocities, motion.accelerations)
    w = motion.waypoints
    pv = pa = dev = 0.0
    for j in range(it.n_segments):
        _, q, qd, qdd = it.segment_samples(j, _FINE)
        pv = max(pv, float(np.max(np.abs(qd) / limits.velocity)))
        pa = max(pa, float(np.max(np.abs(qdd) / limits.acceleration)))
        a, d = w[j], w[j + 1] - w[j]
        dd = float(d @ d)
        u = np.clip((q - a) @ d / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(q))
        dev = max(dev, float(np.max(np.linalg.norm(q - a - u[:, None] * d, axis=1))))
    v = motion.velocities if motion.velocities is not None else np.zeros_like(w)
    stops = tuple(int(i) for i in np.flatnonzero(np.all(v == 0, axis=1)))
    return {
        "duration_s": float(motion.times[-1]),
        "toppra_s": toppra_duration(w, limits, stops),
        "peak_velocity_fraction": pv,
        "peak_acceleration_fraction": pa,
        "max_deviation": dev,
    }


def _row(name: str, motions: list[tuple[MotionPlan, Limits]], timing_s: float) -> dict[str, Any]:
    parts = [measure(m, lim) for m, lim in motions]
    d = sum(p["duration_s"] for p in parts)
    tp = sum(p["toppra_s"] for p in parts)
    return {
        "path": name,
        "waypoints": sum(len(m) for m, _ in motions),
        "duration_s": d,
        "toppra_s": tp,
        "ratio_to_toppra": d / tp if tp > 0 else float("nan"),
        "peak_velocity_fraction": max(p["peak_velocity_fraction"] for p in parts),
        "peak_acceleration_fraction": max(p["peak_acceleration_fraction"] for p in parts),
        "max_deviation": max(p["max_deviation"] for p in parts),
        "timing_ms": 1e3 * timing_s,
    }


def _timed(names, w: np.ndarray, lim: Limits) -> tuple[MotionPlan, float]:
    t0 = time.perf_counter()
    tw = time_waypoints(w, lim)
    return MotionPlan(names, w, tw.times, tw.velocities, tw.accelerations), time.perf_counter() - t0


def run(seed: int = 1, sussman: bool = True, timeout: float = 120.0) -> dict[str, Any]:
    """Time the benchmark paths; see the module docstring for the keys."""
    import toppra  # noqa: F401 - imported before anything is timed

    from ..scene import load_scene

    scene = load_scene("panda_blocks")
    names = scene.group
    lim = joint_limits(scene, names)
    ready = scene.group_values(scene.start_q)
    rows = []
    sweep = np.repeat(ready[None, :], 201, axis=0)
    sweep[:, 0] += np.linspace(0.0, 1.0, 201)
    dense, t_dense = _timed(names, sweep, lim)
    rows.append(_row("dense_sweep", [(dense, lim)], t_dense))
    corner, t_corner = _timed(names, sweep[[0, -1]], lim)
    rows.append(_row("corner_sweep", [(corner, lim)], t_corner))
    th = np.linspace(0.0, np.pi, 200)
    arc = np.repeat(ready[None, :], 200, axis=0)
    arc[:, 0] += 0.4 * (1 - np.cos(th))
    arc[:, 1] += 0.4 * np.sin(th)
    curved, t_curved = _timed(names, arc, lim)
    rows.append(_row("curved_dense", [(curved, lim)], t_curved))
    out: dict[str, Any] = {"rows": rows, "dense_vs_corner": rows[0]["duration_s"] / rows[1]["duration_s"]}
    if sussman:
        from ..tamp import TampOptions, plan_tamp

        t0 = time.perf_counter()
        res = plan_tamp(scene, goal=SUSSMAN, options=TampOptions(timeout=timeout, seed=seed))
        if not res.ok:
            raise RuntimeError(f"the Sussman plan failed: {res.message}")
        motions = [(op, joint_limits(scene, op.variables)) for op in res.plan.motion_plans if len(op) > 1]
        row = _row("sussman", motions, time.perf_counter() - t0)
        row["timing_ms"] = None  # planning and timing are one call here
        rows.append(row)
        out["sussman_vs_toppra"] = row["ratio_to_toppra"]
    return out
