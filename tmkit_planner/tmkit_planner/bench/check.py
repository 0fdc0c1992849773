"""Benchmark of the validity checker on ``panda_blocks`` (full collision meshes).

``run()`` returns a dict (JSON-ready) with

* ``states_per_s`` -- :meth:`Checker.is_valid` (the boolean path: limits and
  covers in one compiled call, then the narrow phase of the pairs the covers cannot
  pass, stop at the first collision) on uniform random configurations;
* ``full_report_states_per_s`` -- :meth:`Checker.check` (every violation named,
  no distances) on the same configurations;
* ``trajectory_states_per_s`` -- :meth:`Checker.check_path` at 0.01 rad over
  random short motions around the start configuration;
  ``trajectory_baseline_states_per_s`` the same motions checked state by
  state with the full meshes only (the checker before its bounding-volume
  filter), measured in the same run, and ``trajectory_ratio``;
* ``exact_states`` / ``state_disagreements`` -- :meth:`Checker.is_valid` against
  the full-mesh answer (limits + ``pin.computeCollisions`` with the broad phase,
  no filter) on ``n_exact`` uniform random configurations (must be 0);
* ``exact_motions`` / ``motion_disagreements`` -- :meth:`Checker.check_path`
  against a state-by-state full-mesh walk on ``n_exact_motions`` random
  straight motions (from uniform random configurations, steps up to 0.6 rad
  per joint): validity and the first failing state must agree (must be 0);
* ``baseline_states_per_s`` -- a raw ``pin.computeCollisions(model, data,
  geometry_model, geometry_data, q, True)`` loop over the same states and the
  same collision pairs (no broad phase, no limit check), measured in the same
  process; ``ratio`` = ``states_per_s / baseline_states_per_s`` (the one-state
  :meth:`Checker.is_valid`, a call per state, as planners call it);
* ``ratio_cpu`` -- the same ratio from the thread's CPU time instead of the wall
  clock (the time the process waits for a core on a shared machine left out; on an
  idle machine the two agree);
* ``batch_states_per_s`` / ``batch_ratio`` -- :meth:`Checker.states_valid` (all
  the states in one call per block) on the same states, against the same raw loop.

``states_per_s``, ``baseline_states_per_s`` and ``batch_states_per_s`` are measured
in turns over blocks of :data:`BLOCK` states (a load that changes during the run
weighs on all three alike); the trajectory rates likewise motion by motion.

Single-threaded; numbers depend on the machine.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pinocchio as pin

from ..checker import Checker
from ..scene import load_scene

__all__ = ["BLOCK", "run"]

#: States per turn of the interleaved rate measurements.
BLOCK = 250


def _rate(n: int, seconds: float) -> float:
    return n / seconds if seconds > 0 else float("inf")


def _mesh_valid(sm, model, data, bp, q: np.ndarray) -> bool:
    if (q < sm.lower).any() or (q > sm.upper).any():
        return False
    return not pin.computeCollisions(model, data, bp, q, True)


def _reference_path(sm, checker: Checker, W: np.ndarray, resolution: float) -> tuple[bool, int]:
    """(ok, index of the first invalid interpolated state or -1), state by state on
    the full meshes, interpolating exactly like :meth:`Checker.check_path`."""
    model, data, bp = checker.model, sm.model.createData(), checker._broadphase
    k = 0
    for i in range(W.shape[0]):
        if i == 0:
            seg = W[:1]
        else:
            prev, a = W[i - 1], W[i]
            d = float(np.max(np.abs(a - prev)))
            steps = max(1, int(math.ceil(d / resolution - 1e-12)))
            ts = np.arange(1, steps + 1, dtype=np.float64) / steps
            seg = prev[None, :] + ts[:, None] * (a - prev)[None, :]
            seg[-1] = a
        for q in seg:
            if not _mesh_valid(sm, model, data, bp, np.ascontiguousarray(q)):
                return False, k
            k += 1
    return True, -1


def run(
    seed: int = 0,
    n_states: int = 5000,
    scene: str = "panda_blocks",
    resolution: float = 0.01,
    n_exact: int = 10_000,
    n_exact_motions: int = 400,
) -> dict[str, Any]:
    """Measure checking speed and exactness; see the module docstring for the keys."""
    if n_states <= 0:
        raise ValueError(f"n_states must be positive, got {n_states}")
    sm = load_scene(scene)
    checker = Checker(sm)
    rng = np.random.default_rng(seed)
    Q = sm.random_q(rng, n_states)
    states = [np.ascontiguousarray(q) for q in Q]

    model, data = sm.model, sm.model.createData()
    gmodel = sm.geometry_model
    gdata = pin.GeometryData(gmodel)
    # warm-up (first calls allocate)
    for q in states[: min(50, n_states)]:
        checker.is_valid(q)
        pin.computeCollisions(model, data, gmodel, gdata, q, True)
    checker.states_valid(Q[: min(50, n_states)])

    # is_valid, the raw loop and states_valid take turns over blocks of the same states, so
    # that a load changing during the run (a shared machine) weighs on all three alike
    valid: list[bool] = []
    t_fast = t_base = t_batch = c_fast = c_base = 0.0
    batch_bad = 0
    for a in range(0, n_states, BLOCK):
        block = states[a : a + BLOCK]
        c0, t0 = time.thread_time(), time.perf_counter()
        got = [checker.is_valid(q) for q in block]
        c1, t1 = time.thread_time(), time.perf_counter()
        for q in block:
            pin.computeCollisions(model, data, gmodel, gdata, q, True)
        c2, t2 = time.thread_time(), time.perf_counter()
        batch = checker.states_valid(Q[a : a + BLOCK])
        t3 = time.perf_counter()
        t_fast += t1 - t0
        t_base += t2 - t1
        t_batch += t3 - t2
        c_fast += c1 - c0
        c_base += c2 - c1
        valid += got
        batch_bad += int(np.count_nonzero(batch != np.asarray(got, dtype=bool)))
    if batch_bad:
        raise RuntimeError(f"is_valid and states_valid disagree on {batch_bad} of {n_states} states")

    t0 = time.perf_counter()
    full = [checker.check(q).ok for q in states]
    t_full = time.perf_counter() - t0
    if full != valid:  # both paths must agree; a mismatch is a bug worth failing loudly on
        bad = sum(a != b for a, b in zip(full, valid, strict=True))
        raise RuntimeError(f"is_valid and check disagree on {bad} of {n_states} states")

    # trajectories: random walks around the start configuration
    n_traj_states = 0
    t_traj = t_ref = 0.0
    n_motions = 0
    n_ok = 0
    while n_traj_states < n_states:
        steps = rng.uniform(-0.25, 0.25, size=(5, sm.nq))
        steps[:, [m.index for m in sm.mimics]] = 0.0
        W = np.clip(sm.start_q + np.cumsum(np.vstack([np.zeros(sm.nq), steps]), axis=0), sm.lower, sm.upper)
        sm.apply_mimics(W)
        t0 = time.perf_counter()
        mc = checker.check_path(W, resolution=resolution)
        t1 = time.perf_counter()
        # the same motion state by state on the full meshes (the checker without its filter)
        _reference_path(sm, checker, W, resolution)
        t_ref += time.perf_counter() - t1
        t_traj += t1 - t0
        n_traj_states += mc.states_checked
        n_motions += 1
        n_ok += int(mc.ok)

    # exactness: single states
    rng_e = np.random.default_rng(seed + 2)
    QE = sm.random_q(rng_e, n_exact)
    data_e = sm.model.createData()
    state_bad = 0
    fast_e = checker.states_valid(QE)
    for q, f in zip(QE, fast_e, strict=True):
        q = np.ascontiguousarray(q)
        ref = _mesh_valid(sm, model, data_e, checker._broadphase, q)
        state_bad += int(checker.is_valid(q) != ref) + int(bool(f) != ref)
    # exactness: motions (validity and the first failing state)
    motion_bad = 0
    motions_ok = 0
    for _ in range(n_exact_motions):
        a = sm.random_q(rng_e, 1)[0]
        step = rng_e.uniform(-0.6, 0.6, size=sm.nq)
        step[[m.index for m in sm.mimics]] = 0.0
        W = np.clip(np.stack([a, a + step]), sm.lower, sm.upper)
        sm.apply_mimics(W)
        mc = checker.check_path(W, resolution=resolution)
        ok, first = _reference_path(sm, checker, W, resolution)
        motions_ok += int(ok)
        if mc.ok != ok or (not ok and mc.states_checked != first + 1):
            motion_bad += 1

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
        "trajectory_baseline_states_per_s": _rate(n_traj_states, t_ref),
        "trajectory_ratio": (t_ref / t_traj) if t_traj > 0 else float("nan"),
        "exact_states": n_exact,
        "state_disagreements": state_bad,
        "exact_motions": n_exact_motions,
        "exact_motions_valid": motions_ok,
        "motion_disagreements": motion_bad,
        "baseline_states_per_s": base,
        "ratio": fast / base if base > 0 else float("nan"),
        "ratio_cpu": (c_base / c_fast) if c_fast > 0 else float("nan"),
        "batch_states_per_s": _rate(n_states, t_batch),
        "batch_ratio": (t_base / t_batch) if t_batch > 0 else float("nan"),
        "valid_fraction": float(np.mean(valid)),
        "geometries": int(sm.geometry_model.ngeoms),
        "collision_pairs": len(sm.pairs),
        "active_pairs": int(np.count_nonzero(checker._active)),
        "method": "one compiled call per state (limits, covering spheres, the pairs they cannot pass named), "
        "then coal's narrow phase (pin.computeCollision) on the full meshes for those pairs only",
        "trajectory_baseline_method": "state by state: pinocchio BroadPhaseManager + narrow phase on the full meshes",
        "baseline_method": "pin.computeCollisions over all pairs, stop at first collision",
    }


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(), indent=2))
