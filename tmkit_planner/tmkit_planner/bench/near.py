"""Motions that pass thin obstacles at 0.05-5 mm (``tmkit bench certify``'s near set; ROS-free).

Each motion is drawn from a seed: a scene, a random collision-free straight motion of a
random subset of 1-4 arm joints, a robot body and a moment of the motion; a thin
obstacle (a 0.5-1.5 mm sphere, a 0.3-1 mm plate edge-on or face-on, a 2 mm cube, a
1 mm rod) is put beside that body's fastest vertex there, then moved along the
closest-points direction until the motion's smallest distance to it (sampled every
2 mrad, then every 2e-5 rad around the closest sample) is the drawn clearance, between
0.05 and 5 mm (log-uniform).  One in four gets a negative clearance (a clip of
0.02-0.2 mm) instead, so that a method passing everything is caught.  Ground truth is
the benchmark's (every 1e-5 rad); the clearance drawn is only where the obstacle was
put, not a claim.
"""

from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from ..checker import Checker, MotionCertifier
from ..scene import load_scene
from ..scene.paths import resolve_scene

__all__ = ["NEAR_SCENES", "SHAPES", "near_cases"]

NEAR_SCENES = ("panda_blocks", "ur5_blocks", "panda_tower_room")
SHAPES = ("sphere", "plate_edge", "plate_face", "cube", "rod")


def _shape(kind: str, rng: np.random.Generator) -> tuple[dict, float]:
    """(geometry yaml fields, half-thickness along the placement direction)."""
    if kind == "sphere":
        r = float(rng.uniform(0.0005, 0.0015))
        return {"type": "sphere", "radius": r}, r
    if kind in ("plate_edge", "plate_face"):
        t = float(rng.uniform(0.0003, 0.001))
        w = float(rng.uniform(0.01, 0.03))
        # x along the placement direction, y along the vertex's velocity, z the third axis
        size = [w, t, w] if kind == "plate_edge" else [t, w, w]
        return {"type": "box", "size": size}, size[0] / 2
    if kind == "cube":
        return {"type": "box", "size": [0.002, 0.002, 0.002]}, 0.001
    r = 0.0005
    return {"type": "cylinder", "radius": r, "length": float(rng.uniform(0.01, 0.03))}, r


def _coal_shape(geo: dict):
    if geo["type"] == "sphere":
        return coal.Sphere(geo["radius"])
    if geo["type"] == "box":
        return coal.Box(*geo["size"])
    return coal.Cylinder(geo["radius"], geo["length"])


def _quat(Rm: np.ndarray) -> list[float]:
    q = pin.Quaternion(Rm)
    return [float(q.x), float(q.y), float(q.z), float(q.w)]


class _Base:
    def __init__(self, name: str):
        self.name = name
        self.scene = load_scene(name)
        self.checker = Checker(self.scene)
        self.certifier = MotionCertifier(self.checker)
        sc = self.scene
        self.arm = [i for i, n in enumerate(sc.joint_names) if "finger" not in n and sc.upper[i] - sc.lower[i] > 0.5][
            :7
        ]
        gm = self.checker.geometry_model
        self.robot = [g for g in range(sc.n_robot_geometries)]
        self.points = []
        for g in self.robot:
            geom = gm.geometryObjects[g].geometry
            if hasattr(geom, "vertices"):
                self.points.append(np.asarray(geom.vertices(), dtype=np.float64))
            elif isinstance(geom, coal.Box):
                h = np.asarray(geom.halfSide)
                self.points.append(np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h)
            else:
                self.points.append(np.zeros((0, 3)))

    def place(self, q: np.ndarray):
        ch = self.checker
        pin.updateGeometryPlacements(ch.model, ch.data, ch.geometry_model, ch.geometry_data, q)
        return ch.geometry_data.oMg

    def world_points(self, g: int, q: np.ndarray) -> np.ndarray:
        M = self.place(q)[g]
        return self.points[g] @ np.asarray(M.rotation).T + np.asarray(M.translation)


def _min_distance(base: _Base, shape, T: pin.SE3, a, b, geoms) -> tuple[float, float, int, np.ndarray]:
    """(distance, t, geometry, unit direction robot -> obstacle) at the motion's closest sample:
    every 2 mrad, then every 2e-5 rad around the closest one."""
    gm = base.checker.geometry_model
    tf = coal.Transform3s(T.rotation, T.translation)
    req = coal.DistanceRequest()
    span = float(np.max(np.abs(b - a)))

    def at(t: float, gs) -> tuple[float, int, np.ndarray]:
        oMg = base.place(a + t * (b - a))
        best = (math.inf, -1, np.zeros(3))
        for g in gs:
            M = oMg[g]
            res = coal.DistanceResult()
            d = coal.distance(
                gm.geometryObjects[g].geometry, coal.Transform3s(M.rotation, M.translation), shape, tf, req, res
            )
            if d < best[0]:
                u = np.asarray(res.getNearestPoint2()) - np.asarray(res.getNearestPoint1())
                nu = float(np.linalg.norm(u))
                best = (float(d), g, u / nu if nu > 1e-12 else np.zeros(3))
        return best

    n = max(2, int(math.ceil(span / 2e-3)))
    ts = np.linspace(0.0, 1.0, n + 1)
    coarse = [at(float(t), geoms) for t in ts]
    k = int(np.argmin([c[0] for c in coarse]))
    g = coarse[k][1]
    lo, hi = ts[max(k - 1, 0)], ts[min(k + 1, n)]
    m = max(2, int(math.ceil((hi - lo) * span / 2e-5)))
    best = (coarse[k][0], float(ts[k]), g, coarse[k][2])
    for t in np.linspace(lo, hi, m + 1):
        d, _, u = at(float(t), [g])
        if d < best[0]:
            best = (d, float(t), g, u)
    return best


def near_cases(seed: int, n: int, tmp: Path) -> list[tuple]:
    """``n`` near-obstacle motions from ``seed``: (scene, checker, (a, b), info) each, ``info``
    the scene name, shape, joints moved and the clearance drawn (m)."""
    rng = np.random.default_rng(seed)
    bases = {name: _Base(name) for name in NEAR_SCENES}
    texts = {name: resolve_scene(name).read_text() for name in NEAR_SCENES}
    out = []
    i = 0
    while len(out) < n:
        i += 1
        base = bases[NEAR_SCENES[len(out) % len(NEAR_SCENES)]]
        kind = SHAPES[(len(out) // len(NEAR_SCENES)) % len(SHAPES)]
        sc = base.scene
        a = sc.random_q(rng)
        if not base.checker.is_valid(a):
            continue
        k = int(rng.integers(1, 5))
        joints = sorted(rng.choice(base.arm, size=min(k, len(base.arm)), replace=False).tolist())
        d = np.zeros(sc.nq)
        d[joints] = rng.uniform(-1.0, 1.0, size=len(joints))
        d *= float(rng.uniform(0.1, 0.4)) / float(np.max(np.abs(d)))
        b = np.clip(a + d, sc.lower, sc.upper)
        if float(np.max(np.abs(b - a))) < 0.05:
            continue
        cert = base.certifier.certify_path(np.stack([a, b]), sc.initial_state)
        if not cert.ok or (cert.min_clearance is not None and cert.min_clearance < 0.01):
            continue
        # a moving body, its fastest vertex at a moment of the motion
        t = float(rng.uniform(0.25, 0.75))
        q = a + t * (b - a)
        h = 1e-4
        speeds = []
        for g in base.robot:
            if not base.points[g].size:
                speeds.append(0.0)
                continue
            v = (base.world_points(g, q + h * (b - a)) - base.world_points(g, q)) / h
            speeds.append(float(np.linalg.norm(v, axis=1).max()))
        if max(speeds) < 0.05:
            continue
        moving = [g for g, s in zip(base.robot, speeds, strict=True) if s > 0.3 * max(speeds)]
        g = int(rng.choice(moving))
        P = base.world_points(g, q)
        V = (base.world_points(g, q + h * (b - a)) - P) / h
        j = int(np.argmax(np.linalg.norm(V, axis=1)))
        vel = V[j] / np.linalg.norm(V[j])
        out_dir = P[j] - P.mean(axis=0)
        out_dir -= vel * float(out_dir @ vel)
        if np.linalg.norm(out_dir) < 1e-6:
            continue
        nx = out_dir / np.linalg.norm(out_dir)
        nz = np.cross(nx, vel)
        Rm = np.stack([nx, vel, nz], axis=1)  # obstacle x along the placement direction, y along the velocity
        geo, half = _shape(kind, rng)
        if kind == "rod":  # the rod's axis (z) across the motion
            Rm = np.stack([vel, nz, nx], axis=1) if rng.uniform() < 0.5 else Rm
        clip = rng.uniform() < 0.25
        want = -float(rng.uniform(2e-5, 2e-4)) if clip else float(math.exp(rng.uniform(math.log(5e-5), math.log(5e-3))))
        T = pin.SE3(Rm, P[j] + nx * (half + max(want, 1e-4)))
        shape = _coal_shape(geo)
        got, u = None, np.zeros(3)
        target = max(want, 1e-4)  # a clip: put 0.1 mm away first (coal's distance is exact there)
        for _ in range(5):
            got, _, _, u = _min_distance(base, shape, T, a, b, base.robot)
            if abs(got - target) < max(2e-6, 0.02 * target) or not np.any(u):
                break
            T = pin.SE3(Rm, T.translation + (target - got) * u)
        if got is None or abs(got - target) > 0.1 * target:
            continue
        if clip:  # then into it along the closest points' direction
            T = pin.SE3(Rm, T.translation + (want - got) * u)
        tr = [float(x) for x in T.translation]
        fields = ", ".join(f"{k_}: {v!r}" for k_, v in geo.items())
        frame = (
            "  - name: near_obstacle\n    parent: world\n"
            f"    pose: {{translation: {tr!r}, quaternion: {_quat(Rm)!r}}}\n"
            f"    geometry: {{{fields}}}\n"
        )
        path = tmp / f"near_{seed}_{len(out)}.yaml"
        path.write_text(texts[base.name].replace("allowed_collisions:", frame + "allowed_collisions:", 1))
        scn = load_scene(path)
        info = {
            "scene": base.name,
            "shape": kind,
            "joints": [sc.joint_names[x] for x in joints],
            "clearance": want,
            "placed": got,
        }
        out.append((scn, Checker(scn), (a, b), info))
    return out
