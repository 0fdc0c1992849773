"""Benchmark of the validity checker on ``panda_blocks`` (full collision meshes).

``run()`` returns a dict (JSON-ready) with

* ``states_per_s`` -- :meth:`Checker.is_valid` (the boolean path: limits, then
  broad phase + narrow phase, stop at the first collision) on uniform random
  configurations;
* ``full_report_states_per_s`` -- :meth:`Checker.check` (every violation named,
  no distances) on the same configurations;
* ``trajectory_states_per_s`` -- :meth:`Checker.check_path` at 0.01 rad over
  random short motions around the start configuration;
* ``baseline_states_per_s`` -- a raw ``pin.computeCollisions(model, data,
  geometry_model, geometry_data, q, True)`` loop over the same states and the
  same collision pairs (no broad phase, no limit check), measured in the same
  process; ``ratio`` = ``states_per_s / baseline_states_per_s``.

Single-threaded; numbers depend on the machine.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pinocchio as pin

from .checker import Checker
from .scene import load_scene

__all__ = ["run"]


def _rate(n: int, seconds: float) -> float:
    return n / seconds if seconds > 0 else float("inf")


def run(seed: int = 0, n_states: int = 5000, scene: str = "panda_blocks", resolution: float = 0.01) -> dict[str, Any]:
    """Measure checking speed; see the module docstring for the keys."""
    if n_states <= 0:
        raise ValueError(f"n_states must be positive, got {n_states}")
    sm = load_scene(scene)
    checker = Checker(sm)
    rng = np.random.default_rng(seed)
    Q = sm.random_q(rng, n_states)
    states = [np.ascontiguousarray(q) for q in Q]

    # warm-up (first calls allocate)
    for q in states[: min(50, n_states)]:
        checker.is_valid(q)

    t0 = time.perf_counter()
    valid = [checker.is_valid(q) for q in states]
    t_fast = time.perf_counter() - t0

    t0 = time.perf_counter()
    full = [checker.check(q).ok for q in states]
    t_full = time.perf_counter() - t0
    if full != valid:  # both paths must agree; a mismatch is a bug worth failing loudly on
        bad = sum(a != b for a, b in zip(full, valid))
        raise RuntimeError(f"is_valid and check disagree on {bad} of {n_states} states")

    model, data = sm.model, sm.model.createData()
    gmodel = sm.geometry_model
    gdata = pin.GeometryData(gmodel)
    t0 = time.perf_counter()
    for q in states:
        pin.computeCollisions(model, data, gmodel, gdata, q, True)
    t_base = time.perf_counter() - t0

    # trajectories: random walks around the start configuration
    n_traj_states = 0
    t_traj = 0.0
    n_motions = 0
    n_ok = 0
    while n_traj_states < n_states:
        steps = rng.uniform(-0.25, 0.25, size=(5, sm.nq))
        steps[:, [m.index for m in sm.mimics]] = 0.0
        W = np.clip(sm.start_q + np.cumsum(np.vstack([np.zeros(sm.nq), steps]), axis=0), sm.lower, sm.upper)
        sm.apply_mimics(W)
        t0 = time.perf_counter()
        mc = checker.check_path(W, resolution=resolution)
        t_traj += time.perf_counter() - t0
        n_traj_states += mc.states_checked
        n_motions += 1
        n_ok += int(mc.ok)

    fast = _rate(n_states, t_fast)
    base = _rate(n_states, t_base)
    return {
        "scene": sm.name,
        "seed": seed,
        "n_states": n_states,
        "states_per_s": fast,
        "full_report_states_per_s": _rate(n_states, t_full),
        "trajectory_states_per_s": _rate(n_traj_states, t_traj),
        "trajectory_states": n_traj_states,
        "trajectory_motions": n_motions,
        "trajectory_motions_valid": n_ok,
        "resolution": resolution,
        "baseline_states_per_s": base,
        "ratio": fast / base if base > 0 else float("nan"),
        "valid_fraction": float(np.mean(valid)),
        "geometries": int(sm.geometry_model.ngeoms),
        "collision_pairs": len(sm.pairs),
        "active_pairs": int(np.count_nonzero(checker._active)),
        "method": "pinocchio BroadPhaseManager (coal DynamicAABBTree) + narrow phase, stop at first collision",
        "baseline_method": "pin.computeCollisions over all pairs, stop at first collision",
    }


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(), indent=2))
