"""Certified motion checking against fixed-resolution sampling (``tmkit bench certify``).

Motions: the timed motions of planned plans on ``panda_blocks`` (the Sussman anomaly
and the demo's other goals), random straight motions from random collision-free
states (at least 200), and sweeps past thin obstacles built around the robot's outer
vertex (a 1 mm sphere and a 0.5 mm plate, clipped by 0.1 mm between two samples of a
0.01 rad check).  Ground truth samples every motion every 1e-5 rad (joint step) along
what a controller executes.  A *miss* is a motion a method passes that ground truth
finds a collision on.  Each method is timed on the same motions in the same run.

The **near set** (:mod:`.near`): motions drawn from seeds (other seeds than any tuning)
that pass thin obstacles (small spheres, thin plates edge-on and face-on, small cubes,
rods; several scenes and joint subsets) at 0.05-5 mm, a quarter of them clipping the
obstacle by 0.02-0.2 mm instead.  ``near_ratio``: the time to certify them over the time
to sample them at 0.002 rad, both timed in this run (the smaller of three passes each);
a miss is a motion called free that ground truth finds colliding, a false alarm the
reverse.

``planning_ratio``: the median planning time of ``tmkit bench motion``'s queries with
the certified motion validator divided by the median with the 0.01 rad sampled
validator, both measured here.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..checker import Checker, MotionCertifier, check_plan
from ..checker.walk import walk
from ..motion import MotionPlanner
from ..planfile import MotionPlan
from ..planfile.interp import Interpolation
from ..scene import load_scene
from ..scene.paths import resolve_scene
from ..tamp import TampOptions, plan_tamp
from .motion import make_queries
from .near import near_cases

__all__ = ["run"]

SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"
#: The demo's other goals (the live loop chains these).
DEMO_GOALS = ("(on block_c block_b)", "(and (on block_b block_a) (on block_a block_c))")
TRUTH_STEP = 1e-5
FIXED = (0.01, 0.002, 0.0002)


class _Motion:
    """One motion to judge: its scene, state, and either an interpolation or a straight line."""

    def __init__(self, family, scene, checker, state, it=None, variables=None, base=None, line=None):
        self.family, self.scene, self.checker, self.state = family, scene, checker, state
        self.it, self.variables, self.base, self.line = it, variables, base, line

    def dense(self, step: float) -> np.ndarray:
        """Full configurations no farther apart than ``step`` (joint step) along the motion."""
        if self.line is not None:
            a, b = self.line
            n = max(1, int(math.ceil(float(np.max(np.abs(b - a))) / step)))
            t = np.linspace(0.0, 1.0, n + 1)
            Q = a[None, :] + t[:, None] * (b - a)[None, :]
            Q[-1] = b
            return Q
        parts = [q for _, _, q in self.it.iter_dense(step)]
        q = np.concatenate(parts) if parts else self.it.positions[:1]
        return self.scene.motion_states(self.variables, q, self.base)

    def certify(self, cert: MotionCertifier):
        if self.line is not None:
            return cert.certify_path(np.stack(self.line), self.state).ok
        return cert.certify_interpolation(self.it, self.variables, self.base, self.state).ok


def _plan_motions(scene, checker, goals) -> tuple[list[_Motion], Any]:
    out, sussman = [], None
    for g in goals:
        res = plan_tamp(scene, goal=g, options=TampOptions(seed=0))
        if not res.ok:
            continue
        if g == SUSSMAN:
            sussman = res
        for step in walk(scene, res.plan, res.start_q, None, checker):
            op = step.op
            if isinstance(op, MotionPlan) and op.times is not None and len(op) > 1:
                it = Interpolation(op.times - op.times[0], op.waypoints, op.velocities, op.accelerations)
                out.append(_Motion("plans", scene, checker, step.state_before, it, op.variables, step.q_before))
    return out, sussman


def _random_motions(scene, checker, n, seed) -> list[_Motion]:
    rng = np.random.default_rng(seed)
    fingers = [i for i, name in enumerate(scene.joint_names) if "finger" in name]
    out = []
    while len(out) < n:
        a = scene.random_q(rng)
        if not checker.is_valid(a):
            continue
        d = rng.normal(size=scene.nq)
        d[fingers] = 0.0
        b = np.clip(a + rng.uniform(0.05, 0.6) * d / np.max(np.abs(d)), scene.lower, scene.upper)
        out.append(_Motion("random", scene, checker, scene.initial_state, line=(a, b)))
    return out


def _thin_motions(tmp: Path) -> list[_Motion]:
    """Sweeps of panda_joint1 past a 1 mm sphere and a 0.5 mm plate the outer vertex clips by 0.1 mm."""
    base = load_scene("panda_blocks")
    ch = Checker(base)
    gm, gd = ch.geometry_model, ch.geometry_data
    pin.updateGeometryPlacements(ch.model, ch.data, gm, gd, base.start_q)
    R = z = th = 0.0
    for g in range(base.n_robot_geometries):
        geom = gm.geometryObjects[g].geometry
        if not hasattr(geom, "vertices"):
            continue
        M = gd.oMg[g]
        W = np.asarray(geom.vertices()) @ np.asarray(M.rotation).T + np.asarray(M.translation)
        r = np.hypot(W[:, 0], W[:, 1])
        i = int(np.argmax(r))
        if r[i] > R:
            R, z, th = float(r[i]), float(W[i, 2]), math.atan2(W[i, 1], W[i, 0])
    frames = {}
    ang = th + 0.1053
    c = ((R + 0.0004) * math.cos(ang), (R + 0.0004) * math.sin(ang), z)
    frames["pin"] = (
        f"  - name: pin\n    parent: world\n    pose: {{translation: [{c[0]!r}, {c[1]!r}, {c[2]!r}]}}\n"
        "    geometry: {type: sphere, radius: 0.0005}\n"
    )
    ang = th + 0.1047
    rm = R - 0.0001 + 0.01
    c = (rm * math.cos(ang), rm * math.sin(ang), z)
    frames["plate"] = (
        f"  - name: plate\n    parent: world\n    pose: {{translation: [{c[0]!r}, {c[1]!r}, {c[2]!r}], "
        f"quaternion: [0.0, 0.0, {math.sin(ang / 2)!r}, {math.cos(ang / 2)!r}]}}\n"
        "    geometry: {type: box, size: [0.02, 0.0005, 0.02]}\n"
    )
    text = resolve_scene("panda_blocks").read_text()
    out = []
    for name, frame in frames.items():
        p = tmp / f"{name}.yaml"
        p.write_text(text.replace("allowed_collisions:", frame + "allowed_collisions:"))
        sc = load_scene(p)
        chk = Checker(sc)
        a = sc.start_q.copy()
        b = a.copy()
        b[sc.joint_index("panda_joint1")] += 0.2
        out.append(_Motion("thin", sc, chk, sc.initial_state, line=(a, b)))
    return out


def _truth(m: _Motion) -> bool:
    """True when the motion is collision-free sampled every 1e-5 rad."""
    Q = m.dense(TRUTH_STEP)
    m.checker.set_state(m.state)
    return bool(m.checker.states_valid(Q).all())


def _fixed(m: _Motion, res: float) -> bool:
    Q = m.dense(res)
    return m.checker.check_path(Q, state=m.state, resolution=res).ok


def near_set(seed: int, n: int, tmp: Path) -> list[_Motion]:
    """The near-obstacle motions of ``seed`` (see the module docstring)."""
    out = []
    for sc, ch, line, info in near_cases(seed, n, tmp):
        m = _Motion("near", sc, ch, sc.initial_state, line=line)
        m.info = info
        out.append(m)
    return out


def near_report(motions: list[_Motion], passes: int = 3) -> dict[str, Any]:
    """Certified against 0.002 rad sampling on ``motions``, same run: times (the smaller of
    ``passes`` alternated passes), misses and false alarms against ground truth."""
    certs = {id(m.checker): MotionCertifier(m.checker) for m in motions}
    truth = [_truth(m) for m in motions]
    for m in motions:  # warm up
        m.certify(certs[id(m.checker)])
        _fixed(m, 0.002)
    best = {"certified": math.inf, "fixed_0.002": math.inf}
    verdicts: dict[str, list[bool]] = {}
    for _ in range(passes):
        for name, fn in (
            ("fixed_0.002", lambda m: _fixed(m, 0.002)),
            ("certified", lambda m: m.certify(certs[id(m.checker)])),
        ):
            t0 = time.perf_counter()
            verdicts[name] = [fn(m) for m in motions]
            best[name] = min(best[name], time.perf_counter() - t0)
    out: dict[str, Any] = {"motions": len(motions), "colliding": sum(1 for t in truth if not t)}
    for name, v in verdicts.items():
        out[name] = {
            "seconds": round(best[name], 4),
            "misses": sum(1 for ok, t in zip(v, truth, strict=True) if ok and not t),
            "false_alarms": sum(1 for ok, t in zip(v, truth, strict=True) if t and not ok),
        }
    out["near_ratio"] = round(best["certified"] / best["fixed_0.002"], 3) if best["fixed_0.002"] > 0 else None
    return out


def run(n_random: int = 200, seed: int = 0, queries: int = 30, n_near: int = 30) -> dict[str, Any]:
    """Measure and return the benchmark's numbers (see the module docstring)."""
    scene = load_scene("panda_blocks")
    checker = Checker(scene)
    certifier = MotionCertifier(checker)
    plans, sussman = _plan_motions(scene, checker, (SUSSMAN, *DEMO_GOALS))
    with tempfile.TemporaryDirectory() as tmp:
        thin = _thin_motions(Path(tmp))
        near = near_report(near_set(seed + 1000, n_near, Path(tmp))) if n_near > 0 else None
    motions = plans + _random_motions(scene, checker, n_random, seed) + thin
    certifiers = {id(m.checker): MotionCertifier(m.checker) for m in motions}
    certifiers[id(checker)] = certifier
    truth = [_truth(m) for m in motions]
    collisions = sum(1 for t in truth if not t)

    # warm up the compiled kernels, then time certifying the Sussman plan (best of 3)
    sussman_s = None
    if sussman is not None:
        check_plan(scene, sussman.plan, start=sussman.start_q)
        runs = []
        for _ in range(3):
            t0 = time.perf_counter()
            rep = check_plan(scene, sussman.plan, start=sussman.start_q, clearance="none")
            runs.append(time.perf_counter() - t0)
            assert rep.ok and rep.certified, rep.summary()
        sussman_s = min(runs)

    def judge(fn) -> tuple[float, int, dict[str, int]]:
        t0 = time.perf_counter()
        verdicts = [fn(m) for m in motions]
        dt = time.perf_counter() - t0
        misses = {}
        for m, ok, t in zip(motions, verdicts, truth, strict=True):
            if ok and not t:
                misses[m.family] = misses.get(m.family, 0) + 1
        return dt, sum(misses.values()), misses

    fixed = {}
    for res in FIXED:
        dt, miss, by = judge(lambda m, res=res: _fixed(m, res))
        fixed[f"{res:g}"] = {"seconds": round(dt, 4), "misses": miss, "misses_by_family": by}
    dt, cmiss, cby = judge(lambda m: m.certify(certifiers[id(m.checker)]))

    # planning with each validator, same queries, same process
    mp_cert = MotionPlanner(scene, timeout=2.0)
    mp_fixed = MotionPlanner(scene, mp_cert.checker, timeout=2.0, certified=False, resolution=0.01)
    qs = make_queries(mp_cert, seed, queries)
    times = {"certified": [], "fixed_0.01": []}
    solved = {"certified": 0, "fixed_0.01": 0}
    for i, q in enumerate(qs):
        for name, mp in (("certified", mp_cert), ("fixed_0.01", mp_fixed)):
            t0 = time.perf_counter()
            r = mp.plan_to_configuration(q.start, q.goal, seed=seed + i)
            times[name].append(time.perf_counter() - t0)
            solved[name] += int(r.ok)
    med = {k: statistics.median(v) for k, v in times.items()}
    families = {}
    for m, t in zip(motions, truth, strict=True):
        f = families.setdefault(m.family, {"motions": 0, "colliding": 0})
        f["motions"] += 1
        f["colliding"] += int(not t)
    return {
        "sussman_certify_s": None if sussman_s is None else round(sussman_s, 4),
        "motions": len(motions),
        "colliding_motions": collisions,
        "families": families,
        "fixed": fixed,
        "certified_seconds": round(dt, 4),
        "certified_misses": cmiss,
        "certified_misses_by_family": cby,
        "planning_median_s": {k: round(v, 5) for k, v in med.items()},
        "planning_solved": solved,
        "near": near,
        "near_ratio": None if near is None else near["near_ratio"],
        "planning_ratio": round(med["certified"] / med["fixed_0.01"], 3) if med["fixed_0.01"] > 0 else None,
    }
